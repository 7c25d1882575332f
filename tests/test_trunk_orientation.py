"""The trunk-orientation term: its law, its wiring, and the torso held
upright by it instead of the torso joints' posture springs."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.systems.analysis import Simulator

from hyon.scenario.errors import ScenarioError
from hyon.sim.build import make_assembly
from systems.allocation.allocator import Allocator
from systems.allocation.yaw import yaw_moment
from systems.cop_clamp import centroidal_moment_pivot, cop_for_moment, desired_gaf_and_cop
from systems.trunk_orientation import rotation_error, trunk_joint_torques, trunk_moment
from tests.conftest import SCENARIOS, scenario

TRUNK_ON = ("{robot: {joint_groups: {torso: {posture_stiffness: 0.0}}}, "
            "controller: {trunk: {enabled: true, body: torso, kp: 100.0, kd: 20.0}}}")


def test_rotation_error_is_the_rotation_vector():
    R0 = RotationMatrix(RollPitchYaw(0.1, -0.2, 0.3)).matrix()
    step = RotationMatrix(RollPitchYaw(0.0, 0.05, 0.0)).matrix()
    np.testing.assert_allclose(rotation_error(step @ R0, R0), [0.0, 0.05, 0.0], atol=1e-12)
    np.testing.assert_allclose(rotation_error(R0, R0), np.zeros(3), atol=1e-12)


def test_moment_turns_the_body_back():
    """Pitched forward (about +y), the ground-applied moment is +y: its
    reaction -N on the robot pitches it back; a rate adds damping."""
    R = RotationMatrix(RollPitchYaw(0.0, 0.1, 0.0)).matrix()
    I_W = np.diag([2.0, 3.0, 1.0])
    N = trunk_moment(R, np.eye(3), np.zeros(3), I_W, 100.0, 20.0)
    np.testing.assert_allclose(N, [0.0, 3.0 * 100.0 * 0.1, 0.0], atol=1e-12)
    N = trunk_moment(np.eye(3), np.eye(3), np.array([0.5, 0.0, 0.0]), I_W, 100.0, 20.0)
    np.testing.assert_allclose(N, [2.0 * 20.0 * 0.5, 0.0, 0.0], atol=1e-12)
    J_w = np.array([[0.0, 1.0], [1.0, 0.0], [0.0, 0.0]])
    np.testing.assert_allclose(trunk_joint_torques(J_w, np.array([1.0, 2.0, 3.0])), [-2.0, -1.0])


def test_cop_moves_to_carry_roll_and_pitch():
    feet = np.array([[0.15, 0.15, 0.0], [0.15, -0.15, 0.0], [-0.07, 0.15, 0.0],
                     [-0.07, -0.15, 0.0]])
    f_P = np.array([10.0, -5.0, -900.0])
    r_P = np.array([0.02, 0.01, 0.0])
    N = np.array([9.0, -18.0, 4.0])
    r = cop_for_moment(f_P, r_P, N, feet, 0.01)
    np.testing.assert_allclose(np.cross(r - r_P, f_P)[:2], N[:2], atol=1e-12)
    # too large: cut at the shrunk support's edge, the force kept
    r = cop_for_moment(f_P, r_P, 100.0 * N, feet, 0.01)
    assert r[0] == pytest.approx(-0.06, abs=1e-12)  # the back edge, 0.01 inside
    shift = np.array([18.0, 9.0]) / -900.0  # (-N_y, N_x) / f_z
    dx, dy = r[:2] - r_P[:2]
    assert dx * shift[1] - dy * shift[0] == pytest.approx(0.0, abs=1e-12)
    # no vertical push: no shift
    np.testing.assert_array_equal(cop_for_moment(np.zeros(3), r_P, N, feet, 0.01), r_P)


def test_cmp_is_the_desired_cop_without_a_moment():
    feet = np.array([[0.15, 0.15, 0.01], [0.15, -0.15, 0.01], [-0.07, 0.15, 0.01],
                     [-0.07, -0.15, 0.01]])
    p_WCm = np.array([0.03, -0.02, 0.85])
    gravity = np.array([0.0, 0.0, -9.81])
    for f_u in ([20.0, -15.0, 30.0], [400.0, 300.0, 0.0]):  # inside; clamped by D.9
        f_P, r_P, _ = desired_gaf_and_cop(np.array(f_u), p_WCm, feet, 90.0, gravity, 0.01)
        np.testing.assert_allclose(centroidal_moment_pivot(f_P, p_WCm, 0.01), r_P, atol=1e-12)
    # a moment moves the CoP, not the CMP: about the CoM f_P at the CMP has no
    # roll or pitch moment, at the moved CoP it has N's
    N = np.array([9.0, -18.0, 4.0])
    r = cop_for_moment(f_P, r_P, N, feet, 0.01)
    cmp = centroidal_moment_pivot(f_P, p_WCm, 0.01)
    np.testing.assert_allclose(np.cross(cmp - p_WCm, f_P)[:2], 0.0, atol=1e-9)
    np.testing.assert_allclose(np.cross(r - p_WCm, f_P)[:2], N[:2], atol=1e-9)
    assert np.linalg.norm(r[:2] - cmp[:2]) > 0.01
    assert np.isnan(centroidal_moment_pivot(np.zeros(3), p_WCm, 0.01)[:2]).all()


def test_off_adds_no_system(stand_station):
    controller = stand_station.controller
    assert not controller.HasSubsystemNamed("trunk_orientation")
    assert not controller.stage("cop_clamp").HasInputPort("desired_moment")
    assert not controller.stage("allocator").HasInputPort("desired_moment")


def test_unknown_body_is_refused():
    sc = scenario("stand.yaml", "{controller: {trunk: {enabled: true, body: chest}}}")
    with pytest.raises(ScenarioError, match="controller.trunk.body"):
        make_assembly(sc, SCENARIOS, "stand.yaml")


def test_on_the_base_only_the_contact_wrench_acts():
    """The base's angular velocity has no joint columns: no trunk torque,
    the moment goes all through the contact wrench; its composite inertia is
    the whole robot's."""
    sc = scenario("stand.yaml", "{controller: {trunk: {enabled: true, body: pelvis}}}")
    station = make_assembly(sc, SCENARIOS, "stand.yaml")
    context = station.diagram.CreateDefaultContext()
    stage = station.controller.GetSubsystemByName("trunk_orientation")
    plant = station.controller_plant
    stage_context = stage.GetMyContextFromRoot(context)
    np.testing.assert_allclose(stage.get_trunk_torque_output_port().Eval(stage_context), 0.0,
                               atol=1e-12)
    I_W = stage.I_W
    assert np.allclose(I_W, I_W.T) and np.all(np.linalg.eigvalsh(I_W) > 0.0)
    plant_context = plant.CreateDefaultContext()
    M = plant.CalcSpatialInertia(plant_context, plant.world_frame(),
                                 list(plant.GetBodyIndices(station.robot.instance)))
    assert M.get_mass() == pytest.approx(station.mass)
    assert stage.get_gains(stage_context) == pytest.approx([100.0, 20.0])


def _orientations(station, context) -> tuple[np.ndarray, np.ndarray]:
    plant = station.plant
    plant_context = plant.GetMyContextFromRoot(context)
    return tuple(plant.GetBodyByName(name).EvalPoseInWorld(plant_context).rotation().matrix()
                 for name in ("pelvis", "torso"))


def _angle(R: np.ndarray, R0: np.ndarray) -> float:
    return float(np.degrees(np.linalg.norm(rotation_error(R, R0))))


def test_paper_session_pushes_leave_base_and_torso_upright():
    """paper_session.yaml's two pushes moved early, the torso's posture
    stiffness zero, the trunk term on the torso: 2 s after each push the base
    and the torso are back within 0.2 deg of their initial orientation."""
    pushes = ("pushes: [{body: pelvis, p_BQ: [0, 0, 0], force: [0, 60, 0], start: 0.5, "
              "duration: 0.5}, {body: torso, p_BQ: [0, 0, 0.2], force: [0, 40, 0], "
              "start: 3.0, duration: 0.5}]")
    sc = scenario("paper_session.yaml", TRUNK_ON[:-1] + ", duration: 5.5, " + pushes + "}")
    station = make_assembly(sc, SCENARIOS, "paper_session.yaml")
    simulator = Simulator(station.diagram)
    simulator.Initialize()
    context = simulator.get_context()
    base0, torso0 = _orientations(station, context)
    peaks = []
    for t_push, t_check in ((0.75, 3.0), (3.25, 5.5)):
        simulator.AdvanceTo(t_push)
        peaks.append(max(_angle(R, R0) for R, R0 in zip(_orientations(station, context),
                                                      (base0, torso0), strict=True)))
        simulator.AdvanceTo(t_check)
        base, torso = _orientations(station, context)
        assert _angle(base, base0) < 0.2
        assert _angle(torso, torso0) < 0.2
    assert max(peaks) > 0.2  # the pushes really turned them


def test_allocator_carries_the_moments_yaw():
    """With ``desired_moment`` wired, the feasible allocation's forces have
    the moment's yaw about the vertical through the CoP."""
    p_WS = np.array([[0.15, 0.15, 0.0], [0.15, -0.15, 0.0], [-0.07, 0.15, 0.0],
                     [-0.07, -0.15, 0.0]])
    allocator = Allocator(4, "feasible", 0.8, with_moment=True)
    context = allocator.CreateDefaultContext()
    r_P = np.array([0.01, 0.02, 0.0])
    allocator.get_desired_gaf_input_port().FixValue(context, [20.0, -10.0, -900.0])
    allocator.get_desired_cop_input_port().FixValue(context, r_P)
    allocator.get_contact_positions_input_port().FixValue(context, p_WS.reshape(-1))
    allocator.get_active_contacts_input_port().FixValue(context, np.ones(4))
    allocator.GetInputPort("desired_moment").FixValue(context, [3.0, -2.0, 7.5])
    f_S = allocator.get_contact_forces_output_port().Eval(context).reshape(4, 3)
    np.testing.assert_allclose(f_S.sum(axis=0), [20.0, -10.0, -900.0], atol=1e-9)
    assert yaw_moment(p_WS[:, :2], f_S, r_P[:2]) == pytest.approx(7.5, abs=1e-9)


def test_controller_exports_the_total_desired_moment():
    """``desired_moment``: the trunk term's N plus the upper-body strategy's N_u."""
    sc = scenario("stand.yaml", "{controller: {trunk: {enabled: true, body: torso}, "
                                "upper_body: {enabled: true}}}")
    station = make_assembly(sc, SCENARIOS, "stand.yaml")
    controller = station.controller
    context = station.diagram.CreateDefaultContext()
    plant = station.plant
    plant_context = plant.GetMyMutableContextFromRoot(context)
    v = np.random.default_rng(2).normal(scale=0.2, size=plant.num_velocities())
    plant.SetVelocities(plant_context, v)
    stage = controller.GetSubsystemByName("trunk_orientation")
    strategy = controller.stage("upper_body_strategy")
    N = stage.get_desired_moment_output_port().Eval(stage.GetMyContextFromRoot(context))
    N_u = strategy.get_strategy_moment_output_port().Eval(
        strategy.GetMyContextFromRoot(context))
    out = controller.get_desired_moment_output_port().Eval(
        controller.GetMyContextFromRoot(context))
    assert np.linalg.norm(N) > 1.0  # the trunk turns: the case is not trivial
    np.testing.assert_allclose(out, N + N_u, rtol=1e-12, atol=1e-12)
