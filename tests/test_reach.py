"""Tests of the reach (systems.contacts.reach): the spring-damper and its
saturation, the kinematic arrival with its dwell and latch, the load share's
ramps (the support schedule's own), the fault; and a 3-joint arm in a
MultibodyPlant driven by the stage alone onto a table top, from above."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    JacobianWrtVariable,
    RevoluteJoint,
    SpatialInertia,
)
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import VectorLogSink

from systems.contacts.reach import (
    Reach,
    ReachSettings,
    ReachState,
    initial_reach_state,
    load_share,
    reach_force,
    reach_target,
    reach_torque,
    reach_update,
)
from systems.support_schedule import SupportPhase, phase_values

FACE = np.array([0.5, 0.2, -0.1])
UP = np.array([0.0, 0.0, 1.0])


def test_spring_saturates_along_its_own_direction_and_the_damper_does_not():
    p_WH, v_WH = np.array([0.1, -0.3, 0.2]), np.array([0.2, 0.1, -0.4])
    far = np.array([1.1, 0.4, -0.5])
    f = reach_force(far, p_WH, np.zeros(3), 400.0, 40.0, 30.0)
    assert np.linalg.norm(f) == pytest.approx(30.0, rel=1e-12)
    e = (far - p_WH) / np.linalg.norm(far - p_WH)
    assert np.allclose(f / 30.0, e, atol=1e-12)
    near = p_WH + np.array([0.01, 0.02, -0.03])
    f = reach_force(near, p_WH, v_WH, 400.0, 40.0, 30.0)
    assert np.allclose(f, 400.0 * (near - p_WH) - 40.0 * v_WH, atol=1e-12)
    f_far = reach_force(far, p_WH, v_WH, 400.0, 40.0, 30.0)
    assert np.allclose(f_far + 40.0 * v_WH, 30.0 * e, atol=1e-12)
    J = np.arange(12.0).reshape(3, 4) / 10.0
    tau = reach_torque(J, near, p_WH, v_WH, 400.0, 40.0, 30.0)
    # The torque does the spring-damper's virtual work on any joint motion.
    qdot = np.array([0.3, -0.2, 0.5, 0.1])
    assert tau @ qdot == pytest.approx(reach_force(near, p_WH, v_WH, 400.0, 40.0, 30.0)
                                       @ (J @ qdot), rel=1e-12)


def test_load_share_is_the_support_schedules_linear_ramp_in_and_out():
    share, ramp, t_a, t_r = 0.3, 0.5, 1.2, 3.0
    phases = [SupportPhase(0.0, np.ones(2), np.array([1.0, 0.0]), np.zeros(1), np.zeros(1)),
              SupportPhase(t_a, np.ones(2), np.array([0.0, 1.0]), np.zeros(1), np.zeros(1),
                           ramp)]
    for t in np.linspace(0.0, 2.5, 251):
        assert load_share(t, t_a, share, ramp) == pytest.approx(
            share * phase_values(t, phases)[1][1], abs=1e-15)
    ts = np.linspace(0.0, 4.0, 40001)
    s = np.array([load_share(t, t_a, share, ramp, t_r) for t in ts])
    # Continuous: no step larger than the ramp's slope allows, 0 / share / 0.
    assert np.abs(np.diff(s)).max() <= share / ramp * (ts[1] - ts[0]) * (1 + 1e-9)
    assert s[ts < t_a].max() == 0.0
    assert np.all(s[(ts >= t_a + ramp) & (ts <= t_r)] == pytest.approx(share, abs=1e-15))
    assert s[ts >= t_r + ramp].max() == 0.0
    assert load_share(2.0, math.nan, share, ramp) == 0.0  # not arrived


def _settings(**kw) -> ReachSettings:
    return ReachSettings(p_WF=FACE, n_W=UP, **kw)


def test_the_target_is_the_via_point_then_the_face_point_then_the_via_point_again():
    s = _settings(clearance=0.05, start=0.5, release=4.0, ramp=0.5)
    state = initial_reach_state(s)
    assert reach_target(state, 0.4, s) is None
    assert np.allclose(reach_target(state, 0.6, s), FACE + 0.05 * UP)
    # Within via_tolerance of the via point: passed; then aimed at the face.
    state = reach_update(state, 0.6, FACE + [0.01, 0.0, 0.05], np.full(3, 0.3), s)
    assert ReachState(state).approached == 1.0
    assert np.allclose(reach_target(state, 0.7, s), FACE)
    arrived = state.copy()
    ReachState(arrived).arrival_time = 1.0
    assert np.allclose(reach_target(arrived, 4.4, s), FACE)  # still carrying load
    assert np.allclose(reach_target(arrived, 4.5, s), FACE + 0.05 * UP)  # lifts off
    assert np.allclose(reach_target(state, 4.0, s), FACE + 0.05 * UP)  # given up


def test_arrival_needs_the_dwell_at_rest_and_then_latches():
    s = _settings(clearance=0.0, tolerance=0.01, speed_tolerance=0.02, dwell=0.05, start=0.1)
    dt = 0.01
    state = initial_reach_state(s)
    at, still, moving = FACE + [0.004, -0.004, 0.003], np.zeros(3), np.array([0.0, 0.0, 0.05])
    assert reach_update(state, 0.05, at, still, s) is state  # before the start
    times = np.round(np.arange(0.1, 0.5, dt), 10)
    for k, t in enumerate(times):
        # At rest except one tick of motion at 0.13: the dwell restarts at 0.14.
        state = reach_update(state, t, at, moving if k == 3 else still, s)
        st = ReachState(state)
        if t < 0.14 + s.dwell - 1e-9:
            assert math.isnan(st.arrival_time), t
    st = ReachState(state)
    assert st.arrival_time == pytest.approx(0.14 + s.dwell, abs=dt + 1e-9)
    # Latched: away from the face, moving, it stays arrived at the same time.
    latched = reach_update(state, 0.6, FACE + [0.3, 0.0, 0.2], np.ones(3), s)
    assert latched is state
    far = reach_update(initial_reach_state(s), 0.2, FACE + [0.0, 0.0, 0.02], still, s)
    assert math.isnan(ReachState(far).settle_start)  # 2 cm away: not at rest
    late = _settings(clearance=0.0, dwell=0.0, release=0.3)
    assert not math.isnan(ReachState(reach_update(initial_reach_state(late), 0.29, FACE,
                                                  still, late)).arrival_time)
    assert math.isnan(ReachState(reach_update(initial_reach_state(late), 0.3, FACE, still,
                                              late)).arrival_time)  # released: never


def _fixed_stage(settings: ReachSettings, n: int = 3, period: float = 0.01):
    stage = Reach(n, settings, stiffness=400.0, damping=40.0, period=period)
    context = stage.CreateDefaultContext()
    stage.get_hand_position_input_port().FixValue(context, FACE)
    stage.get_hand_velocity_input_port().FixValue(context, np.zeros(3))
    stage.get_hand_jacobian_input_port().FixValue(context, np.eye(3, n).reshape(-1))
    return stage, context


def test_stage_latches_arrival_in_its_context_and_ramps_the_load_share():
    s = _settings(clearance=0.0, dwell=0.1, start=0.2, share=0.25, ramp=0.4)
    stage, context = _fixed_stage(s)
    simulator = Simulator(stage, context)
    simulator.AdvanceTo(0.25)
    assert stage.get_arrived_output_port().Eval(context)[0] == 0.0
    simulator.AdvanceTo(0.6)
    t_a = stage.get_arrival_time_output_port().Eval(context)[0]
    assert stage.get_arrived_output_port().Eval(context)[0] == 1.0
    assert s.start + s.dwell - 1e-9 <= t_a <= s.start + s.dwell + 0.01 + 1e-9
    assert stage.get_load_share_output_port().Eval(context)[0] == pytest.approx(
        0.25 * (0.6 - t_a) / 0.4, rel=1e-9)
    simulator.AdvanceTo(1.5)
    assert stage.get_load_share_output_port().Eval(context)[0] == 0.25
    # The state is the Context's: a fresh context of the same stage has not arrived.
    other = stage.CreateDefaultContext()
    stage.get_hand_position_input_port().FixValue(other, FACE)
    stage.get_hand_velocity_input_port().FixValue(other, np.zeros(3))
    stage.get_hand_jacobian_input_port().FixValue(other, np.eye(3).reshape(-1))
    assert stage.get_arrived_output_port().Eval(other)[0] == 0.0
    assert stage.get_fault_output_port().Eval(context)[0] == 0.0


def test_stage_fault_on_a_non_finite_input_gives_no_torque():
    stage, context = _fixed_stage(_settings(clearance=0.05))
    tau = stage.get_reach_torque_output_port().Eval(context)
    assert np.allclose(tau, 400.0 * 0.05 * UP, atol=1e-12)  # J = I: the spring to the via point
    stage.get_hand_velocity_input_port().FixValue(context, [0.0, math.nan, 0.0])
    assert np.all(stage.get_reach_torque_output_port().Eval(context) == 0.0)
    assert stage.get_fault_output_port().Eval(context)[0] == 1.0
    stage.get_hand_velocity_input_port().FixValue(context, np.zeros(3))
    stage.set_gains(context, 800.0, 40.0)  # the gains are the Context's
    assert np.allclose(stage.get_reach_torque_output_port().Eval(context), 2.0 * tau)


def _arm() -> tuple[MultibodyPlant, object]:
    """A yaw-pitch-pitch arm, links of 0.4 m, no gravity (gravity is the
    whole-body law's job, not the reach's); the hand at the forearm's tip."""
    plant = MultibodyPlant(1e-3)
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    base = plant.AddRigidBody("base", SpatialInertia.SolidSphereWithMass(1.0, 0.05))
    upper = plant.AddRigidBody("upper", SpatialInertia.SolidBoxWithMass(
        1.0, 0.4, 0.05, 0.05).Shift([-0.2, 0.0, 0.0]))
    fore = plant.AddRigidBody("fore", SpatialInertia.SolidBoxWithMass(
        0.6, 0.4, 0.05, 0.05).Shift([-0.2, 0.0, 0.0]))
    elbow = plant.AddFrame(FixedOffsetFrame("elbow", upper.body_frame(),
                                            RigidTransform([0.4, 0.0, 0.0])))
    joints = [plant.AddJoint(RevoluteJoint("yaw", plant.world_frame(), base.body_frame(),
                                           [0.0, 0.0, 1.0], 0.1)),
              plant.AddJoint(RevoluteJoint("pitch", base.body_frame(), upper.body_frame(),
                                           [0.0, 1.0, 0.0], 0.1)),
              plant.AddJoint(RevoluteJoint("elbow", elbow, fore.body_frame(),
                                           [0.0, 1.0, 0.0], 0.1))]
    for joint in joints:
        plant.AddJointActuator(joint.name(), joint)
    plant.Finalize()
    return plant, fore


class _HandKinematics(LeafSystem):
    """p_WH, v_WH and J_WH (row-major) of the forearm's tip from the arm's state."""

    def __init__(self, plant: MultibodyPlant, body) -> None:
        super().__init__()
        self._plant, self._frame = plant, body.body_frame()
        self._context = plant.CreateDefaultContext()
        self._p_BH = np.array([0.4, 0.0, 0.0])
        n = plant.num_positions()
        self._state = self.DeclareVectorInputPort("state", 2 * n)
        self.DeclareVectorOutputPort("p", 3, lambda c, o: o.SetFromVector(self._calc(c)[0]))
        self.DeclareVectorOutputPort("v", 3, lambda c, o: o.SetFromVector(self._calc(c)[1]))
        self.DeclareVectorOutputPort("J", 3 * n,
                                     lambda c, o: o.SetFromVector(self._calc(c)[2].ravel()))

    def _calc(self, context):
        x = self._state.Eval(context)
        n = self._plant.num_positions()
        self._plant.SetPositionsAndVelocities(self._context, x)
        world = self._plant.world_frame()
        p = self._plant.CalcPointsPositions(self._context, self._frame, self._p_BH, world)[:, 0]
        J = self._plant.CalcJacobianTranslationalVelocity(
            self._context, JacobianWrtVariable.kV, self._frame, self._p_BH, world, world)
        return p, J @ x[n:], J


def _reach_on_arm(settings: ReachSettings, duration: float):
    builder = DiagramBuilder()
    plant, fore = _arm()
    builder.AddSystem(plant)
    kin = builder.AddSystem(_HandKinematics(plant, fore))
    reach = builder.AddSystem(Reach(3, settings, stiffness=400.0, damping=40.0, period=1e-3))
    builder.Connect(plant.get_state_output_port(), kin.get_input_port())
    builder.Connect(kin.GetOutputPort("p"), reach.get_hand_position_input_port())
    builder.Connect(kin.GetOutputPort("v"), reach.get_hand_velocity_input_port())
    builder.Connect(kin.GetOutputPort("J"), reach.get_hand_jacobian_input_port())
    builder.Connect(reach.get_reach_torque_output_port(), plant.get_actuation_input_port())
    log = builder.AddSystem(VectorLogSink(3, 5e-3))
    builder.Connect(kin.GetOutputPort("p"), log.get_input_port())
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(context), [-0.418, 0.911, -1.823])
    start_tau = reach.get_reach_torque_output_port().Eval(
        reach.GetMyContextFromRoot(context))
    start_J = kin.GetOutputPort("J").Eval(kin.GetMyContextFromRoot(context)).reshape(3, 3)
    Simulator(diagram, context).AdvanceTo(duration)
    data = log.FindLog(context).data().T
    return reach, reach.GetMyContextFromRoot(context), data, start_tau, start_J


def test_arm_comes_onto_the_table_top_from_above_and_arrives():
    """The hand starts 0.4 m beside the face point, 0.1 m above the table's
    plane. Through the via point it comes down the normal: 2.5 cm above the
    plane it is within 2 cm of the face point sideways (7 mm seen); aimed
    straight at the face point it is more than 7 cm off (10 cm seen). The
    start's spring force is the cap."""
    s = _settings(clearance=0.05, max_force=20.0, tolerance=0.01, speed_tolerance=0.02,
                  dwell=0.1, share=0.2, ramp=0.3)
    reach, context, path, tau0, J0 = _reach_on_arm(s, 2.0)
    assert np.linalg.norm(np.linalg.solve(J0.T, tau0)) == pytest.approx(20.0, rel=1e-9)
    assert np.linalg.norm(path[0] - FACE) > 0.35 and path[0][2] - FACE[2] > 0.09

    def sideways_when_low(points: np.ndarray) -> float:
        low = np.flatnonzero(points[:, 2] - FACE[2] < 0.025)[0]
        return float(np.linalg.norm(points[low, :2] - FACE[:2]))

    assert sideways_when_low(path) < 0.02
    assert np.min(path[:, 2] - FACE[2]) > -s.tolerance  # never through the face
    assert reach.get_arrived_output_port().Eval(context)[0] == 1.0
    t_a = reach.get_arrival_time_output_port().Eval(context)[0]
    assert 0.1 < t_a < 2.0 - s.ramp
    assert np.linalg.norm(path[-1] - FACE) < s.tolerance
    assert reach.get_load_share_output_port().Eval(context)[0] == 0.2
    _, _, direct, _, _ = _reach_on_arm(_settings(clearance=0.0, max_force=20.0), 1.0)
    assert sideways_when_low(direct) > 0.07
