"""The state estimator alone, on constructed states of the shipped robot: a
perfect IMU synthesised from the true state, the joints read exactly, the
stance given. Each test ticks the stage by hand (its one periodic update)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable

from hyon.model.loader import add_robot, finalize_robot
from systems.estimation.estimator import StateEstimator
from systems.estimation.leg_odometry import consensus, leg_odometry
from tests.conftest import SCENARIOS, scenario

PERIOD = 1e-3  # [s]
THRESHOLD = 0.01  # [m]
# Rounding only: the law is closed-form, a few products of unit rotations.
EXACT = 1e-9


@pytest.fixture(scope="module")
def robot():
    sc = scenario("stand.yaml")
    plant = MultibodyPlant(0.0)
    instance = add_robot(plant, sc.robot, SCENARIOS, "stand.yaml")
    plant.Finalize()
    info = finalize_robot(plant, sc.robot, instance, "stand.yaml")
    # The tests read the state as this robot lays it out: the base first.
    base = plant.GetBodyByName("pelvis", instance)
    assert (base.floating_positions_start(), base.floating_velocities_start_in_v()) == (0, 0)
    return plant, instance, info


def make(robot, imu_body: str = "pelvis", R_MI: RotationMatrix | None = None,
         gyro_bias=None) -> StateEstimator:
    plant, instance, info = robot
    return StateEstimator(plant, instance, "pelvis", imu_body,
                          RigidTransform(R_MI or RotationMatrix(), [0.05, 0.0, 0.1]),
                          info.contact_sets, PERIOD, THRESHOLD, gyro_bias)


ZERO = np.zeros(3)


def imu_inputs(robot, x: np.ndarray, imu_body: str, R_MI: RotationMatrix,
               bias: np.ndarray = ZERO, a_WI: np.ndarray = ZERO) -> dict[str, np.ndarray]:
    """What a perfect IMU on ``imu_body`` (its frame I turned R_MI) reads in
    the true state ``x`` with I accelerating at ``a_WI``, and the encoders."""
    plant, instance, info = robot
    ctx = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(ctx, instance, x)
    body = plant.GetBodyByName(imu_body, instance)
    R_WI = body.EvalPoseInWorld(ctx).rotation().multiply(R_MI)
    w_WI = body.EvalSpatialVelocityInWorld(ctx).rotational()
    R_IW = R_WI.inverse().matrix()
    joints = [plant.GetJointByName(name, instance) for name in info.joint_names]
    q, v = plant.GetPositions(ctx), plant.GetVelocities(ctx)
    return {"imu_attitude": R_WI.ToQuaternion().wxyz(),
            "imu_angular_velocity": R_IW @ w_WI + bias,
            "imu_linear_acceleration": R_IW @ (a_WI - plant.gravity_field().gravity_vector()),
            "joint_positions": np.array([q[j.position_start()] for j in joints]),
            "joint_velocities": np.array([v[j.velocity_start()] for j in joints])}


def tick(est: StateEstimator, context, t: float, inputs: dict, stance) -> dict:
    """Fix the inputs, read every output at t, then apply the tick's update."""
    context.SetTime(t)
    for name, value in {**inputs, "stance_weights": np.asarray(stance, float)}.items():
        est.GetInputPort(name).FixValue(context, value)
    out = {name: est.GetOutputPort(name).Eval(context).copy()
           for name in ("state", "stance_residuals", "dropped_feet", "fault")}
    context.SetDiscreteState(est.EvalUniquePeriodicDiscreteUpdate(context))
    return out


def stance(robot, left: float, right: float) -> np.ndarray:
    sets = robot[2].contact_sets
    return np.concatenate([np.full(len(sets[0].p_BS), left), np.full(len(sets[1].p_BS), right)])


def contact_points(robot, x: np.ndarray) -> np.ndarray:
    plant, instance, info = robot
    ctx = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(ctx, instance, x)
    return np.concatenate([plant.CalcPointsPositions(
        ctx, plant.GetBodyByName(c.body, instance).body_frame(), c.p_BS.T,
        plant.world_frame()).T for c in info.contact_sets])


def pinned_states(robot, rng, count: int) -> list[np.ndarray]:
    """States with both feet where they stand by default (full pose), random
    joint angles (the right leg's solved for its foot) and velocities in the
    null space of the feet's stacked spatial Jacobians."""
    plant, instance, info = robot
    ctx = plant.CreateDefaultContext()
    W, kV = plant.world_frame(), JacobianWrtVariable.kV
    base = plant.GetBodyByName("pelvis", instance)
    left, right = (plant.GetBodyByName(c.body, instance) for c in info.contact_sets)
    X_WL, X_WR = left.EvalPoseInWorld(ctx), right.EvalPoseInWorld(ctx)
    right_leg = np.flatnonzero(np.abs(plant.CalcJacobianSpatialVelocity(
        ctx, kV, right.body_frame(), np.zeros(3), base.body_frame(), W)).sum(axis=0) > 0)
    nq = plant.num_positions()
    states = []
    while len(states) < count:
        q = plant.GetPositions(ctx).copy()
        q[7:] += rng.uniform(-0.2, 0.2, nq - 7)
        for _ in range(30):  # the base from the left foot, the right leg to its foot
            plant.SetPositions(ctx, q)
            X_BL = plant.CalcRelativeTransform(ctx, base.body_frame(), left.body_frame())
            plant.SetFreeBodyPose(ctx, base, X_WL.multiply(X_BL.inverse()))
            X = right.EvalPoseInWorld(ctx)
            aa = X_WR.rotation().multiply(X.rotation().inverse()).ToAngleAxis()
            e = np.concatenate([aa.axis() * aa.angle(), X_WR.translation() - X.translation()])
            if np.abs(e).max() < 1e-15:
                break
            J = plant.CalcJacobianSpatialVelocity(ctx, kV, right.body_frame(), np.zeros(3),
                                                  W, W)[:, right_leg]
            q = plant.GetPositions(ctx).copy()
            q[right_leg + 1] += np.linalg.lstsq(J, e, rcond=None)[0]  # v_j = qdot_j here
        else:
            continue
        J = np.vstack([plant.CalcJacobianSpatialVelocity(ctx, kV, foot.body_frame(),
                                                         np.zeros(3), W, W)
                       for foot in (left, right)])
        _, s, Vt = np.linalg.svd(J)
        null = Vt[np.sum(s > 1e-10):].T
        states.append(np.concatenate([plant.GetPositions(ctx),
                                      null @ rng.normal(scale=0.3, size=null.shape[1])]))
    return states


def base_error(robot, x_est: np.ndarray, x: np.ndarray) -> dict[str, float]:
    """The estimate's errors: attitude (largest entry of R_WB's difference),
    base position and velocity, joints."""
    R = [_rotation(y[:4]) for y in (x_est, x)]
    nq = robot[0].num_positions()
    return {"attitude": np.abs(R[0] - R[1]).max(),
            "position": np.abs(x_est[4:7] - x[4:7]).max(),
            "angular_velocity": np.abs(x_est[nq:nq + 3] - x[nq:nq + 3]).max(),
            "velocity": np.abs(x_est[nq + 3:nq + 6] - x[nq + 3:nq + 6]).max(),
            "joints": np.abs(np.delete(x_est - x, [0, 1, 2, 3, 4, 5, 6, nq, nq + 1, nq + 2,
                                                   nq + 3, nq + 4, nq + 5])).max()}


def _rotation(wxyz: np.ndarray) -> np.ndarray:
    return RotationMatrix(Quaternion(wxyz / np.linalg.norm(wxyz))).matrix()


MOUNTS = {"pelvis": RotationMatrix(RollPitchYaw(0.1, -0.2, 0.3)),
          "torso": RotationMatrix(RollPitchYaw(-0.3, 0.2, 2.0))}


@pytest.mark.parametrize("imu_body", list(MOUNTS))
def test_pinned_feet_give_the_true_state(robot, imu_body):
    """The first tick anchors the feet at the default estimate, which is the
    true standing state; every later state keeps them there while the
    joints, the base and all velocities move."""
    R_MI = MOUNTS[imu_body]
    est = make(robot, imu_body, R_MI)
    context = est.CreateDefaultContext()
    x0 = est.law.default_state
    out = tick(est, context, 0.0, imu_inputs(robot, x0, imu_body, R_MI), stance(robot, 1, 1))
    latched, anchors = est.anchors(context)
    assert latched.all() and np.abs(anchors - contact_points(robot, x0)).max() < 1e-15
    states = pinned_states(robot, np.random.default_rng(7), 4)
    nq = robot[0].num_positions()
    worst = dict.fromkeys(base_error(robot, x0, x0), 0.0)
    for k, x in enumerate(states, start=1):
        assert np.abs(contact_points(robot, x) - anchors).max() < 1e-13  # truly pinned
        assert np.abs(x[nq + 6:]).max() > 0.05  # the joints move
        out = tick(est, context, k * PERIOD, imu_inputs(robot, x, imu_body, R_MI),
                   stance(robot, 1, 1))
        errors = base_error(robot, out["state"], x)
        worst = {name: max(worst[name], value) for name, value in errors.items()}
        assert out["fault"][0] == 0.0 and not out["dropped_feet"].any()
        assert out["stance_residuals"].max() < 1e-12
    assert worst["attitude"] < 2e-15 and worst["angular_velocity"] < 1e-14
    assert worst["position"] < EXACT and worst["velocity"] < EXACT
    assert worst["joints"] == 0.0  # passed through


def test_a_known_gyro_bias_is_subtracted(robot):
    bias = np.array([0.01, -0.02, 0.005])  # [rad/s]
    x = pinned_states(robot, np.random.default_rng(3), 1)[0]
    inputs = imu_inputs(robot, x, "pelvis", MOUNTS["pelvis"], bias=bias)
    R_WI = _rotation(inputs["imu_attitude"])
    nq = robot[0].num_positions()
    for given, error in ((bias, 0.0), (None, np.abs(R_WI @ bias).max())):
        est = make(robot, "pelvis", MOUNTS["pelvis"], gyro_bias=given)
        context = est.CreateDefaultContext()
        w_WB = tick(est, context, 0.0, inputs, stance(robot, 1, 1))["state"][nq:nq + 3]
        assert np.abs(w_WB - x[nq:nq + 3]).max() == pytest.approx(error, abs=1e-15)


def moved_right_foot(robot, x0: np.ndarray, knee: float) -> np.ndarray:
    """x0 with the right knee bent by ``knee`` and moving: the left foot and
    the base stay, the right foot leaves its anchor."""
    plant, instance, _ = robot
    joint = plant.GetJointByName("r_knee", instance)
    x = x0.copy()
    x[joint.position_start()] += knee
    x[plant.num_positions() + joint.velocity_start()] = 1.0
    return x


def anchored(robot, est: StateEstimator):
    """A context whose first tick, in the default (true) state, anchored both
    feet; the default state."""
    context = est.CreateDefaultContext()
    x0 = est.law.default_state
    tick(est, context, 0.0, imu_inputs(robot, x0, "pelvis", RotationMatrix()),
         stance(robot, 1, 1))
    return context, x0


@pytest.mark.parametrize("knee", [0.005, 0.1])  # [rad]: the foot moves 2.2 mm, 45 mm
def test_a_foot_that_moves_is_dropped_and_the_other_followed(robot, knee):
    est = make(robot)
    context, x0 = anchored(robot, est)
    _, anchors = est.anchors(context)
    x = moved_right_foot(robot, x0, knee)
    moved = np.linalg.norm((contact_points(robot, x) - anchors)[4:].mean(axis=0))
    out = tick(est, context, PERIOD, imu_inputs(robot, x, "pelvis", RotationMatrix()),
               stance(robot, 1, 1))
    residual_left, residual_right = out["stance_residuals"]
    assert residual_right == pytest.approx(moved, rel=1e-9)
    error = np.linalg.norm(out["state"][4:7] - x[4:7])
    if knee < 0.01:  # under the threshold: both kept, the estimate their mean
        assert moved < THRESHOLD and residual_left == pytest.approx(moved, rel=1e-9)
        assert not out["dropped_feet"].any()
        assert error == pytest.approx(moved / 2, rel=1e-9)
    else:  # dropped; the left foot, alone, agrees with the propagated estimate
        assert moved > 3 * THRESHOLD and residual_left < 1e-12
        np.testing.assert_array_equal(out["dropped_feet"], [0.0, 1.0])
        errors = base_error(robot, out["state"], x)
        assert error < EXACT and errors["velocity"] < EXACT  # the right leg moves, not v_WB
        assert out["fault"][0] == 0.0


def test_a_contact_that_may_not_anchor_never_votes(robot):
    """As a hand on a scene face: in stance, it moves 45 mm, yet it is neither
    anchored nor dropped, and the estimate is the other foot's, exact."""
    plant, instance, info = robot
    est = StateEstimator(plant, instance, "pelvis", "pelvis", RigidTransform(),
                         info.contact_sets, PERIOD, THRESHOLD, anchoring=[True, False])
    context, x0 = anchored(robot, est)
    latched, _ = est.anchors(context)
    np.testing.assert_array_equal(latched, np.arange(latched.size) < 4)
    x = moved_right_foot(robot, x0, 0.1)
    out = tick(est, context, PERIOD, imu_inputs(robot, x, "pelvis", RotationMatrix()),
               stance(robot, 1, 1))
    np.testing.assert_array_equal(out["dropped_feet"], [0.0, 0.0])
    assert out["fault"][0] == 0.0
    assert base_error(robot, out["state"], x)["position"] < EXACT


def test_every_foot_dropped_is_a_fault_and_the_estimate_is_propagated(robot):
    est = make(robot)
    context, x0 = anchored(robot, est)
    x = moved_right_foot(robot, x0, 0.1)
    before = tick(est, context, PERIOD, imu_inputs(robot, x, "pelvis", RotationMatrix()),
                  stance(robot, 1, 1))["state"]
    left_knee = robot[0].GetJointByName("l_knee", robot[1])
    x[left_knee.position_start()] -= 0.15  # now the left foot leaves its anchor too
    a_WI = np.array([0.2, -0.1, 0.3])  # [m/s^2]
    out = tick(est, context, 2 * PERIOD, imu_inputs(robot, x, "pelvis", RotationMatrix(),
                                                    a_WI=a_WI), stance(robot, 1, 1))
    assert out["fault"][0] == 1.0 and out["dropped_feet"].all()
    assert out["stance_residuals"].min() > THRESHOLD
    nq, dt = robot[0].num_positions(), PERIOD
    np.testing.assert_allclose(out["state"][4:7], before[4:7] + dt * before[nq + 3:nq + 6]
                               + 0.5 * dt * dt * a_WI, rtol=0, atol=1e-15)
    np.testing.assert_allclose(out["state"][nq + 3:nq + 6], before[nq + 3:nq + 6] + dt * a_WI,
                               rtol=0, atol=1e-15)


def discrete(context) -> np.ndarray:
    state = context.get_discrete_state()
    return np.concatenate([state.get_vector(i).value() for i in range(state.num_groups())])


@pytest.mark.parametrize("where", ["joint_velocities", "imu_attitude"])
def test_a_nan_input_raises_the_fault_and_holds_the_last_state(robot, where):
    est = make(robot)
    context = est.CreateDefaultContext()
    states = pinned_states(robot, np.random.default_rng(5), 2)
    inputs = [imu_inputs(robot, x, "pelvis", RotationMatrix())
              for x in (est.law.default_state, *states)]
    tick(est, context, 0.0, inputs[0], stance(robot, 1, 1))
    last = tick(est, context, PERIOD, inputs[1], stance(robot, 1, 1))["state"]
    held = discrete(context)
    bad = {**inputs[2], where: inputs[2][where].copy()}
    bad[where][0] = math.nan
    out = tick(est, context, 2 * PERIOD, bad, stance(robot, 1, 1))
    assert out["fault"][0] == 1.0
    np.testing.assert_array_equal(out["state"], last)
    np.testing.assert_array_equal(discrete(context), held)  # the update did nothing
    out = tick(est, context, 3 * PERIOD, inputs[2], stance(robot, 1, 1))  # back to normal
    assert out["fault"][0] == 0.0
    assert base_error(robot, out["state"], states[1])["position"] < EXACT


def test_the_estimate_lives_in_the_context(robot):
    est = make(robot)
    used, fresh = est.CreateDefaultContext(), est.CreateDefaultContext()
    x0 = est.law.default_state
    x = pinned_states(robot, np.random.default_rng(11), 1)[0]
    tick(est, used, 0.0, imu_inputs(robot, x0, "pelvis", RotationMatrix()),
         stance(robot, 1, 1))
    anchors = est.anchors(used)
    assert anchors[0].all()
    assert not est.anchors(fresh)[0].any()
    # The fresh context's first tick anchors the feet at the default base
    # position, whatever the joints say; the used one is not touched.
    out = tick(est, fresh, PERIOD, imu_inputs(robot, x, "pelvis", RotationMatrix()),
               stance(robot, 1, 1))
    np.testing.assert_array_equal(out["state"][4:7], x0[4:7])
    np.testing.assert_array_equal(est.anchors(used)[1], anchors[1])
    out = tick(est, used, PERIOD, imu_inputs(robot, x, "pelvis", RotationMatrix()),
               stance(robot, 1, 1))
    assert base_error(robot, out["state"], x)["position"] < EXACT


def test_flight_integrates_the_imu_and_touch_down_anchors_there(robot):
    est = make(robot)
    context = est.CreateDefaultContext()
    nq = robot[0].num_positions()
    x0 = est.law.default_state.copy()
    x0[nq + 3:nq + 6] = [0.4, 0.0, 1.0]  # [m/s]
    est.set_estimate(context, x0)
    a_WI = np.array([0.0, 0.5, -9.81])  # [m/s^2] nearly free fall
    inputs = imu_inputs(robot, x0, "pelvis", RotationMatrix(), a_WI=a_WI)
    for k in range(3):
        out = tick(est, context, k * PERIOD, inputs, stance(robot, 0, 0))
        t = k * PERIOD
        np.testing.assert_allclose(out["state"][4:7], x0[4:7] + t * x0[nq + 3:nq + 6]
                                   + 0.5 * t * t * a_WI, rtol=0, atol=1e-14)
        np.testing.assert_allclose(out["state"][nq + 3:nq + 6], x0[nq + 3:nq + 6] + t * a_WI,
                                   rtol=0, atol=1e-14)
        assert out["fault"][0] == 0.0 and not est.anchors(context)[0].any()
    out = tick(est, context, 3 * PERIOD, inputs, stance(robot, 1, 0))
    latched, anchors = est.anchors(context)
    x_td = x0.copy()
    x_td[4:7] = out["state"][4:7]
    assert latched.tolist() == stance(robot, 1, 0).astype(bool).tolist()
    assert np.abs(anchors[:4] - contact_points(robot, x_td)[:4]).max() < 1e-15


def test_the_residual_test_drops_the_foot_that_moved():
    p_pred = np.zeros(3)
    w = np.ones(3)
    every = np.ones(3, dtype=bool)
    three = np.array([[0.001, 0, 0], [0, 0.002, 0], [0.05, 0, 0]])
    kept, r = consensus(three, w, every, p_pred, THRESHOLD)
    assert kept.tolist() == [True, True, False] and r[2] > THRESHOLD > r[:2].max()
    two = three[[0, 2]]  # equal residuals: the prediction tells
    kept, r = consensus(two, w[:2], every[:2], p_pred, THRESHOLD)
    assert kept.tolist() == [True, False] and r[1] == pytest.approx(0.049)
    assert r[0] == pytest.approx(0.001)  # alone: against the prediction
    kept, r = consensus(two[1:], w[:1], every[:1], p_pred, THRESHOLD)
    assert not kept.any() and r[0] == pytest.approx(0.05)
    kept, r = consensus(three, w, np.zeros(3, dtype=bool), p_pred, THRESHOLD)
    assert not kept.any() and not r.any()


def test_a_foot_rocking_on_its_edge_is_read_from_the_edge_alone():
    """A lone foot in stance (the other swinging) rocks on its front edge as
    the swing leg lifts: its two front points stay pinned, the two back ones
    rise at 0.5 m/s. Their mean implies a sinking base; past the point speed
    limit the back points do not vote, their anchors are released, and the
    estimate is the truth (the base at rest) exactly. Once they are still,
    they are anchored afresh where the estimate puts them."""
    p_BS = np.array([[0.15, 0.05, -0.9], [0.15, -0.05, -0.9],
                     [-0.07, 0.05, -0.9], [-0.07, -0.05, -0.9]])
    rising = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.5], [0.0, 0.0, 0.5]])
    everything = dict(p_WB=np.zeros(3), v_WB=np.zeros(3), a_W=np.zeros(3), dt=PERIOD,
                      R_WB=np.eye(3), w_WB=np.zeros(3), weights=np.ones(4),
                      anchors=p_BS.copy(), latched=np.ones(4, dtype=bool),
                      bodies=np.ones((1, 4)), threshold=THRESHOLD)
    moved = p_BS + PERIOD * rising  # the back points a tick later, the base still
    plain = leg_odometry(p_BS=moved, v_BS_B=rising, **everything)
    assert plain.v_WB[2] == pytest.approx(-0.25) and not plain.dropped.any()
    gated = leg_odometry(p_BS=moved, v_BS_B=rising, point_speed_limit=0.1, **everything)
    assert np.abs(gated.p_WB).max() < 1e-15 and np.abs(gated.v_WB).max() < 1e-15
    assert gated.latched.tolist() == [True, True, False, False]
    still = leg_odometry(p_BS=moved, v_BS_B=np.zeros((4, 3)), point_speed_limit=0.1,
                         **{**everything, "latched": gated.latched, "anchors": gated.anchors})
    assert still.latched.all()
    np.testing.assert_allclose(still.anchors, moved, rtol=0, atol=1e-15)
