"""Contacts of odd shape on the shipped robot: a support of no area is one
line before the run; the shapes that can stand do (docs/allocation.md,
"Degenerate contacts")."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from hyon.cli import main
from hyon.model.loader import add_robot, finalize_robot
from hyon.scenario.contacts import affine_dimension, check_support_spans
from hyon.scenario.errors import ScenarioError
from hyon.scenario.loading import read_scenario
from hyon.sim.support import check_initial_support, contacts_span
from systems.allocation.closed_form import pseudo_inverse_allocation
from systems.allocation.feasible import AllocationKind, feasible_allocation
from systems.cop_clamp import desired_gaf_and_cop
from tests.conftest import SCENARIOS

STAND = str(SCENARIOS / "stand.yaml")
HIP_PUSH = str(SCENARIOS / "hip_push.yaml")
Z = -0.08
CORNERS = [(0.15, 0.05, Z), (0.15, -0.05, Z), (-0.07, 0.05, Z), (-0.07, -0.05, Z)]
HEEL_TOE = [(0.15, 0.0, Z), (-0.07, 0.0, Z)]
ACROSS = [(0.04, 0.05, Z), (0.04, -0.05, Z)]  # a line across the foot
MG = 93.7 * 9.81


def foot(name: str, body: str, points) -> dict:
    return {"name": name, "body": body,
            "points": [{"name": f"p{i}", "p_BS": list(p)} for i, p in enumerate(points)]}


def contacts_text(*feet: dict, **more) -> str:
    return json.dumps({"robot": {"contacts": list(feet)}, **more})


def error_line(capsys, text: str) -> str:
    assert main(["run", STAND, "--quiet", "--scenario-text", text]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    return err


NO_AREA = ("so no CoP can be held inside them and the robot cannot balance; give a foot "
           "at least three points not on one line (its sole's corners), or two feet a "
           "line each")


@pytest.mark.parametrize("feet, key, shapes", [
    # (a) one point per foot, (f) those points at one place
    ([foot("left_foot", "l_foot", [(0.04, 0, Z)]), foot("right_foot", "r_foot", [(0.04, 0, Z)])],
     "robot.contacts", "left_foot is one point, right_foot is one point"),
    ([foot("left_foot", "l_foot", [(0.04, -0.1, Z)]),
      foot("right_foot", "r_foot", [(0.04, 0.1, Z)])],
     "robot.contacts", "left_foot is one point, right_foot is one point"),
    # (d) one foot only, its sole a line
    ([foot("left_foot", "l_foot", HEEL_TOE)], "robot.contacts[0].points", "left_foot is a line"),
])
def test_a_support_of_no_area_is_one_line(capsys, feet, key, shapes):
    assert error_line(capsys, contacts_text(*feet)) == (
        f"hyon: error: --scenario-text: key '{key}': the contact points span no area "
        f"({shapes}), {NO_AREA}")


def test_a_support_phase_of_no_area_is_one_line(capsys):
    text = contacts_text(foot("left_foot", "l_foot", HEEL_TOE),
                         foot("right_foot", "r_foot", HEEL_TOE),
                         controller={"support_schedule": [
                             {"start": 1.0, "active_contacts": ["left_foot"]}]})
    assert error_line(capsys, text) == (
        "hyon: error: --scenario-text: key 'controller.support_schedule[0].active_contacts': "
        f"the active contacts span no area (left_foot is a line), {NO_AREA}")


def test_two_identical_points_are_one_line(capsys):
    # (b): one contact counted twice would carry twice the load
    text = contacts_text(foot("left_foot", "l_foot", [*CORNERS, CORNERS[0]]),
                         foot("right_foot", "r_foot", CORNERS))
    assert error_line(capsys, text) == (
        "hyon: error: --scenario-text: key 'robot.contacts[0].points': points 0 and 4 are "
        "both at [0.15, 0.05, -0.08] on body 'l_foot'; give each point once (a point's "
        "weight sets its share of the load)")


def posture_check(text: str) -> None:
    """The posture checks on the controller's plant, built as the run builds it."""
    loaded = read_scenario(STAND, text)
    plant, _ = AddMultibodyPlantSceneGraph(DiagramBuilder(), 0.0)
    instance = add_robot(plant, loaded.scenario.robot, Path(STAND).parent, loaded.where,
                         notes=False)
    plant.Finalize()
    robot = finalize_robot(plant, loaded.scenario.robot, instance, loaded.where)
    check_support_spans([contacts_span(robot)], loaded.where)
    check_initial_support(plant, instance, robot.contact_sets, loaded.where)


def test_the_initial_posture_must_stand_on_the_contacts():
    posture_check("{}")  # the shipped feet
    # (c) lines across both feet: each spans a line, together one line in this posture
    with pytest.raises(ScenarioError, match=r"^--scenario-text: key 'robot.contacts': in the "
                       r"initial posture the contact points lie on one line on the ground"):
        posture_check(contacts_text(foot("left_foot", "l_foot", ACROSS),
                                    foot("right_foot", "r_foot", ACROSS)))
    # (d) one foot listed: the CoM is between the feet, 50 mm from the left one
    with pytest.raises(ScenarioError, match=r"^--scenario-text: key 'robot.contacts': in the "
                       r"initial posture the CoM's ground projection \(7, 0\) mm is 50 mm "
                       r"outside the support polygon"):
        posture_check(contacts_text(foot("left_foot", "l_foot", CORNERS)))


def run_report(tmp_path, scenario: str, text: str) -> dict:
    report = tmp_path / "r.json"
    assert main(["run", scenario, "--quiet", "--report", str(report),
                 "--scenario-text", text]) == 0
    return json.loads(report.read_text())


def test_line_soles_heel_to_toe_stand_and_recover(tmp_path):
    # (c) two lines: a rectangle of support; the hip push of hip_push.yaml is recovered
    text = contacts_text(foot("left_foot", "l_foot", HEEL_TOE),
                         foot("right_foot", "r_foot", HEEL_TOE), duration=3.0)
    r = run_report(tmp_path, HIP_PUSH, text)
    assert not r["fell"]
    assert r["final_com_horizontal_error_m"] < 2e-3
    assert r["allocation"]["min_commanded_ground_reaction_N"] >= 0.0
    assert sum(f["mean_measured_N"] for f in r["foot_force_z"].values()) == pytest.approx(
        MG, rel=0.01)


def test_a_point_far_out_is_a_rigid_outrigger(tmp_path):
    # (g) a fifth point 1 m ahead of the left foot, on the sole's plane: it
    # widens the support, moves the CoM target (the points' centroid) about
    # 0.11 m forward, and the robot stands over it
    text = contacts_text(foot("left_foot", "l_foot", [*CORNERS, (1.0, 0.0, Z)]),
                         foot("right_foot", "r_foot", CORNERS), duration=2.0)
    r = run_report(tmp_path, STAND, text)
    assert not r["fell"]
    assert r["max_com_horizontal_error_m"] == pytest.approx(0.107, abs=0.005)
    assert r["final_com_horizontal_error_m"] < 0.01
    assert r["faults"]["stage_fault_samples"] == dict.fromkeys(
        ("kinematics", "balancer", "cop_clamp", "allocator", "torque_mapping"), 0)


def test_points_from_geometry_when_a_contact_lists_none(tmp_path, capsys):
    # (e) an empty list: the box sole's corners, which are the shipped points
    text = json.dumps({"duration": 0.3, "robot": {"contacts": [
        {"name": "left_foot", "body": "l_foot", "points": []},
        foot("right_foot", "r_foot", CORNERS)]}})
    r = run_report(tmp_path, STAND, text)
    assert not r["fell"]
    assert ("left_foot: contact points from its collision geometry: [[0.15, 0.05, -0.08], "
            "[0.15, -0.05, -0.08], [-0.07, 0.05, -0.08], [-0.07, -0.05, -0.08]]"
            in capsys.readouterr().err)


DEGENERATE = {
    "one point": [(0.04, 0.0)],
    "identical": [(0.04, 0.0), (0.04, 0.0)],
    "heel-toe line": [(0.15, 0.1), (-0.07, 0.1)],
    "two points at one place": [(0.04, 0.0), (0.04, 0.0), (0.1, 0.0)],
    "diagonal line": [(0.0, 0.0), (0.1, 0.1), (0.2, 0.2)],
}


@pytest.mark.parametrize("name", DEGENERATE)
def test_the_laws_stay_finite_and_keep_the_cop_on_the_support(name):
    """The clamp and both allocations on supports of no area (what a run would
    meet if a schedule or a step left one): finite, the force sums kept, and
    the CoP on the points' segment (or at the point)."""
    p = np.array(DEGENERATE[name])
    p_WS = np.column_stack([p, np.zeros(len(p))])
    gravity = np.array([0.0, 0.0, -9.81])
    for com in ([0.04, 0.0, 0.9], [0.3, -0.2, 0.9]):
        f_P, r_P, s = desired_gaf_and_cop(np.array([20.0, -10.0, 5.0]), np.array(com), p_WS,
                                          93.7, gravity, 0.01)
        assert np.all(np.isfinite(f_P)) and np.all(np.isfinite(r_P))
        assert s == 0.0 and f_P[:2].tolist() == [0.0, 0.0]  # no region: no horizontal GAF
        lo, hi = p.min(axis=0) - 1e-12, p.max(axis=0) + 1e-12
        assert np.all(lo <= r_P[:2]) and np.all(r_P[:2] <= hi)
        result = feasible_allocation(p, f_P, r_P[:2], 0.8)
        paper = pseudo_inverse_allocation(p, f_P, r_P[:2])
        for f_S in (result.f_S, paper):
            assert np.all(np.isfinite(f_S))
            assert f_S.sum(axis=0) == pytest.approx(f_P, abs=1e-9 * MG)
            cop = (f_S[:, 2] @ p) / f_S[:, 2].sum()
            assert cop == pytest.approx(r_P[:2], abs=1e-9)
        assert result.kind != AllocationKind.CLAMPED_COP
        assert result.f_S[:, 2].max() <= 1e-9 * MG  # pushing only


def test_affine_dimension():
    assert affine_dimension(np.array([[0.1, 0.2, -0.08]] * 3)) == 0
    assert affine_dimension(np.array(HEEL_TOE)) == 1
    assert affine_dimension(np.array([*HEEL_TOE, (0.04, 0.0, Z)])) == 1
    assert affine_dimension(np.array(CORNERS)) == 2
