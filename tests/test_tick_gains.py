"""The joint gains the control tick carries (hyon/model/checks/gains.py): the
law against the sampled joint it is derived from, the note exactly for the
gains over the limit on the shipped robot and the G1, the cap bringing them
under it, and the G1 that hopped with a fast servo standing its push."""

from __future__ import annotations

import numpy as np
import pytest

from hyon.model.checks.gains import (
    TICK_DAMPING,
    damping_limit,
    exact_damping,
    joint_inertias,
    stiffness_limit,
)
from hyon.sim.run import run
from tests.conftest import NEEDS_ROBOTS, SCENARIOS, scenario
from tests.robot_models import build, collected_notes

DT = 0.001


def sampled_joint(inertia: float, damping: float, stiffness: float, ticks: int = 400,
                  substeps: int = 1) -> np.ndarray:
    """Velocity of a joint under tau = -D v - K q computed once per tick and
    held, the plant stepping semi-implicitly ``substeps`` times per tick."""
    q, v, out = 0.01, 1.0, []
    h = DT / substeps
    for _ in range(ticks):
        tau = -damping * v - stiffness * q
        for _ in range(substeps):
            v += h * tau / inertia
            q += h * v
        out.append(v)
    return np.array(out)


@pytest.mark.parametrize("inertia", [3.9e-4, 0.05])
def test_at_the_limit_the_velocity_decays_without_reversing(inertia):
    D = float(damping_limit(np.array([inertia]), DT, np.zeros(1))[0])
    v = sampled_joint(inertia, D, 0.0)
    assert np.all(v >= -1e-12) and abs(v[-1]) < 1e-9
    # Over it, the velocity reverses every tick; over twice it, it grows.
    v = sampled_joint(inertia, 1.5 * D, 0.0)
    assert np.all(v[:20:2] < 0) and np.all(v[1:20:2] > 0) and abs(v[-1]) < 1.0
    assert abs(sampled_joint(inertia, 2.1 * D, 0.0)[-1]) > 1e3


def test_stiffness_limit_is_where_the_spring_mode_stops_flipping_sign_each_tick():
    inertia, D = 3.9e-4, 0.1
    K = float(stiffness_limit(np.array([inertia]), DT, np.array([D]), np.zeros(1))[0])
    assert (D * DT + K * DT ** 2) / inertia == pytest.approx(2.0)
    # The update's eigenvalues: no negative real part at the limit, unstable
    # where 2 D dt + K dt^2 > 4 I.
    a, b = D * DT / inertia, K * DT ** 2 / inertia
    for scale, stable in ((1.0, True), (1.999 * (4 - 2 * a) / b / 2, True),
                          (1.001 * (4 - 2 * a) / b, False)):
        A = np.array([[1 - scale * b, 1 - a], [-scale * b, 1 - a]])
        eig = np.linalg.eigvals(A)
        assert (np.abs(eig).max() < 1.0) == stable
        if scale == 1.0:
            assert eig.real.min() >= -1e-12


def test_exact_damping_is_the_continuous_decay_per_tick():
    inertia = np.array([3.9e-4, 3.9e-4, 1.0])
    D = np.array([1.0, 0.0, 1.0])
    exact = exact_damping(D, inertia, DT)
    assert exact[1] == 0.0 and exact[2] == pytest.approx(1.0, rel=1e-3)
    assert exact[0] < damping_limit(inertia[:1], DT, np.zeros(1))[0]
    v = sampled_joint(inertia[0], exact[0], 0.0, ticks=3)
    assert v[:2] == pytest.approx(np.exp(-D[0] * DT / inertia[0] * np.arange(1, 3)))


# The G1's legs all at 1 N m s/rad, as before its ankle rolls had a group.
G1_LEGS = ("{robot: {joint_groups: {legs_light: {joints: []}, legs: {damping: 1.0, "
           "posture_stiffness: 30.0, joints: [left_hip_pitch_joint, left_hip_roll_joint, "
           "left_hip_yaw_joint, left_knee_joint, left_ankle_pitch_joint, "
           "left_ankle_roll_joint, right_hip_pitch_joint, right_hip_roll_joint, "
           "right_hip_yaw_joint, right_knee_joint, right_ankle_pitch_joint, "
           "right_ankle_roll_joint]}}}}")


def _ratios(assembly, damping) -> np.ndarray:
    plant, robot = assembly.controller_plant, assembly.robot
    instance = plant.GetModelInstanceByName(assembly.station.robot_name)
    return damping * DT / joint_inertias(plant, instance, robot.joint_names)


def _applied_damping(assembly) -> np.ndarray:
    law = assembly.controller.stage("torque_mapping").law
    context = law.CreateDefaultContext()
    return context.get_numeric_parameter(law.damping_index).value().copy()


def test_shipped_robot_gains_pass_without_a_note():
    with collected_notes() as notes:
        assembly = build(str(SCENARIOS / "stand.yaml"))
    assert not [n for n in notes if "control tick carries" in n]
    assert _ratios(assembly, assembly.robot.damping).max() <= TICK_DAMPING


@NEEDS_ROBOTS
@pytest.mark.parametrize("mode", ["note", "cap", "exact"])
def test_g1_note_names_exactly_the_gains_over_the_limit_and_cap_lowers_them(mode):
    text = G1_LEGS[:-1] + f", controller: {{tick_gains: {mode}}}}}"
    with collected_notes() as notes:
        assembly = build(str(SCENARIOS / "robots" / "g1.yaml"), text)
    ratios = _ratios(assembly, assembly.robot.damping)
    over = {n for n, r in zip(assembly.robot.joint_names, ratios, strict=True)
            if r > TICK_DAMPING}
    assert over == {"left_ankle_roll_joint", "right_ankle_roll_joint"}
    lines = [n for n in notes if "control tick carries" in n]
    assert len(lines) == 2 and all("robot.joint_groups.legs.damping: 1 N m s/rad" in n
                                   for n in lines)
    assert {n.split(" on ")[1].split(" ")[0] for n in lines} == over
    applied = _ratios(assembly, _applied_damping(assembly))
    if mode == "note":
        assert applied == pytest.approx(ratios)
    else:
        assert applied.max() <= TICK_DAMPING * (1 + 1e-9)
        heavy = ratios < 0.05  # far under the limit: the paper's D, to 2.5 %
        assert applied[heavy] == pytest.approx(ratios[heavy], rel=0.025)


@NEEDS_ROBOTS
@pytest.mark.parametrize("name", ["g1.yaml", "romeo.yaml"])
def test_third_party_robots_ship_gains_that_pass(name):
    with collected_notes() as notes:
        build(str(SCENARIOS / "robots" / name))
    assert not [n for n in notes if "control tick carries" in n]


@NEEDS_ROBOTS
@pytest.mark.parametrize("bandwidth", [".inf", "50.0"], ids=["ideal_servo", "50_hz_servo"])
def test_g1_stands_a_10_ns_sideways_push_with_its_feet_flat(bandwidth):
    s = scenario("robots/g1_push.yaml", f"{{controller: {{torque_servo: {{bandwidth_hz: "
                 f"{bandwidth}}}}}, pushes: [{{body: pelvis, p_BQ: [0, 0, 0], force: "
                 f"[0, 100, 0], start: 0.5, duration: 0.1}}]}}")
    report = run(scenario=s, base_dir=SCENARIOS / "robots", where="g1_push.yaml",
                 progress=False).report
    assert not report["fell"]
    assert report["max_com_horizontal_error_m"] < 0.035
    for foot, body in report["contact_bodies"].items():
        assert body["max_tilt_deg"] < 6.0, foot
        assert body["max_lift_m"] < 0.02, foot


@NEEDS_ROBOTS
def test_g1_starter_writes_gains_that_pass(tmp_path, capsys):
    from hyon.cli import main

    starter = tmp_path / "g1.yaml"
    model = ("dist://example-robot-data/cmeel.prefix/share/example-robot-data/robots/"
             "g1_description/urdf/g1_29dof_rev_1_0.urdf")
    assert main(["robot", model, "-o", str(starter)]) == 0
    out = capsys.readouterr().out
    assert ("group legs_light: 2 joints (left_ankle_roll_joint, right_ankle_roll_joint: "
            "the 1 ms control tick carries at most 0.387 N m s/rad") in out
    with collected_notes() as notes:
        build(str(starter))
    assert not [n for n in notes if "control tick carries" in n]
