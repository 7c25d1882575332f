"""The state estimator: the robot's state [q; v], floating base included, from
an IMU and the joint encoders, for a controller that cannot read the plant.

The base's attitude and angular velocity come from the IMU (attitude.py), its
position and velocity from the feet in stance (leg_odometry.py); the joints
pass through. The stance comes from the support schedule or the step stage
(``stance_weights``), never from force sensing; a contact on a scene face
(a hand) does not anchor it.

The joint kinematics use the controller's own plant, its Context kept in a
cache entry (as ContactKinematics does), with the base at the world origin
and at rest: every body's pose and velocity in W are then its pose and
velocity relative to the base B, in B, from one pass of Drake's kinematics.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.common.containers import namedview
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import (
    EventStatus,
    InputPort,
    LeafSystem,
    OutputPort,
    ValueProducer,
)

from systems.estimation.attitude import (
    base_angular_velocity,
    base_attitude,
    imu_acceleration,
    quaternion_product,
    rotation_matrix,
    unit_quaternion,
)
from systems.estimation.leg_odometry import leg_odometry, skew
from systems.kinematics import ContactSet, as_slice
from systems.leaf_utils import SplitStage, all_finite

# The IMU's inputs: its attitude q_WI and the vectors it measures in I.
ImuAttitude = namedview("ImuAttitude", ["w", "x", "y", "z"])
ImuVector = namedview("ImuVector", ["x", "y", "z"])
# One contact point's row of the discrete state ``anchors``: whether it is
# anchored (0/1) and where, p_WS.
Anchor = namedview("Anchor", ["latched", "x", "y", "z"])

# The stage's vector outputs, in order; the law's ``signals`` output is their
# concatenation.
SIGNALS = ("state", "stance_residuals", "dropped_feet", "fault")


@dataclass(frozen=True)
class EstimatorTick:
    """One tick's outputs and the discrete state after it (``x`` None: the
    inputs were not finite and the state is held)."""

    signals: np.ndarray
    x: np.ndarray | None = None
    anchors: np.ndarray | None = None  # (k, 4) Anchor rows


class StateEstimatorLaw(LeafSystem):
    """The estimator's law: inputs as ``StateEstimator``'s; output ``signals``
    = the vectors named in SIGNALS concatenated. Discrete state, updated
    every ``period`` from t = 0: ``estimate`` (the last [q; v]), ``estimate_time``
    (its time; NaN until the first tick) and ``anchors`` (k Anchor rows)."""

    def __init__(self, plant: MultibodyPlant, model_instance: ModelInstanceIndex,
                 base_body: str, imu_body: str, X_MI: RigidTransform | RotationMatrix,
                 contact_sets: list[ContactSet], period: float, residual_threshold: float,
                 gyro_bias: np.ndarray | None = None, anchoring: Sequence[bool] | None = None,
                 point_speed_limit: float = math.inf):
        super().__init__()
        if not (period > 0.0 and residual_threshold > 0.0):
            raise ValueError("the period and the residual threshold must be positive")
        base = plant.GetBodyByName(base_body, model_instance)
        if not (base.is_floating_base_body() and base.has_quaternion_dofs()):
            raise ValueError(f"body {base_body!r} is not a quaternion floating base")
        actuators = [plant.get_joint_actuator(i)
                     for i in plant.GetJointActuatorIndices(model_instance)]
        joints = [a.joint() for a in actuators]
        n = len(joints)
        nq, nv = plant.num_positions(model_instance), plant.num_velocities(model_instance)
        if (nq, nv) != (7 + n, 6 + n) or any(j.num_positions() != 1 for j in joints):
            raise ValueError("every joint but the floating base must be a one-degree actuated "
                             "joint: the encoders give the estimator every position")
        self._plant, self._instance = plant, model_instance
        self._g_W = plant.gravity_field().gravity_vector()
        # Where each plant-wide entry sits in the instance's own [q; v] layout.
        local_q = _local_index(plant.GetPositionsFromArray(
            model_instance, np.arange(plant.num_positions(), dtype=float)))
        local_v = _local_index(plant.GetVelocitiesFromArray(
            model_instance, np.arange(plant.num_velocities(), dtype=float)))
        q0, v0 = base.floating_positions_start(), base.floating_velocities_start_in_v()
        self._quaternion = [local_q[q0 + i] for i in range(4)]  # [w, x, y, z]
        self._position = [local_q[q0 + i] for i in range(4, 7)]
        self._angular = [nq + local_v[v0 + i] for i in range(3)]  # w_WB, then v_WB, in W
        self._linear = [nq + local_v[v0 + i] for i in range(3, 6)]
        # Usually consecutive runs: slices then assign without fancy indexing.
        self._quaternion, self._position, self._angular, self._linear = (
            as_slice(np.array(i)) for i in (self._quaternion, self._position, self._angular,
                                            self._linear))
        self._joint_q = as_slice(np.array([local_q[j.position_start()] for j in joints]))
        self._joint_v = as_slice(np.array([nq + local_v[j.velocity_start()] for j in joints]))
        self.num_joints, self.num_states = n, nq + nv

        plant_context = plant.CreateDefaultContext()
        self.default_state = plant.GetPositionsAndVelocities(plant_context, model_instance)
        # The kinematics' state: the base at the world origin, at rest.
        self._relative = np.zeros(nq + nv)
        self._relative[local_q[q0]] = 1.0
        plant.SetPositionsAndVelocities(plant_context, model_instance, self._relative)

        imu = plant.GetBodyByName(imu_body, model_instance)
        self._imu_body = None if imu.index() == base.index() else imu
        R_MI = X_MI.rotation() if isinstance(X_MI, RigidTransform) else X_MI
        self._q_MI = R_MI.ToQuaternion().wxyz()
        self._bias = np.zeros(3) if gyro_bias is None else np.asarray(gyro_bias, float).reshape(3)
        self._feet = [(plant.GetBodyByName(c.body, model_instance),
                       np.asarray(c.p_BS, dtype=float).T.copy()) for c in contact_sets]
        body_of_point = np.concatenate([np.full(p.shape[1], i)
                                        for i, (_, p) in enumerate(self._feet)])
        k, nc = len(body_of_point), len(contact_sets)
        self._bodies = (body_of_point == np.arange(nc)[:, None]).astype(float)
        # A contact that may not anchor (a hand on a moving or unknown surface)
        # never votes, whatever the stance says.
        anchoring = np.ones(nc) if anchoring is None else np.asarray(anchoring, dtype=float)
        if anchoring.shape != (nc,):
            raise ValueError(f"anchoring has {anchoring.size} entries for {nc} contact sets")
        self._anchoring = anchoring[body_of_point]
        self._threshold = float(residual_threshold)
        self._speed_limit = float(point_speed_limit)
        self.num_contacts, self.num_contact_bodies = k, nc

        self._attitude = self.DeclareVectorInputPort("imu_attitude", len(ImuAttitude.get_fields()))
        self._gyro = self.DeclareVectorInputPort("imu_angular_velocity",
                                                 len(ImuVector.get_fields()))
        self._accel = self.DeclareVectorInputPort("imu_linear_acceleration",
                                                  len(ImuVector.get_fields()))
        self._q = self.DeclareVectorInputPort("joint_positions", n)
        self._qdot = self.DeclareVectorInputPort("joint_velocities", n)
        self._weights = self.DeclareVectorInputPort("stance_weights", k)
        self.estimate_index = self.DeclareDiscreteState(self.default_state)
        self.time_index = self.DeclareDiscreteState([math.nan])
        self.anchors_index = self.DeclareDiscreteState(np.zeros(k * len(Anchor.get_fields())))
        # Each Context gets its own clone of the configured plant context.
        self._plant_context = self.DeclareCacheEntry(
            description="estimator_plant_context",
            value_producer=ValueProducer(allocate=AbstractValue.Make(plant_context).Clone,
                                         calc=lambda context, value: None),
            prerequisites_of_calc={self.nothing_ticket()})
        # The output and the update share one computation per tick.
        self._tick = self.DeclareCacheEntry(
            description="estimator_tick",
            value_producer=ValueProducer(
                allocate=AbstractValue.Make(EstimatorTick(np.zeros(0))).Clone,
                calc=lambda context, value: value.set_value(self.calc_tick(context))),
            prerequisites_of_calc={self.all_input_ports_ticket(), self.xd_ticket(),
                                   self.time_ticket()})
        self.signal_sizes = dict(zip(SIGNALS, (nq + nv, nc, nc, 1), strict=True))
        self.DeclareVectorOutputPort(
            "signals", sum(self.signal_sizes.values()),
            lambda context, output: output.SetFromVector(self._tick.Eval(context).signals),
            prerequisites_of_calc={self._tick.ticket()})
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)

    def calc_tick(self, context) -> EstimatorTick:
        plant, nc = self._plant, self.num_contact_bodies
        x_prev = context.get_discrete_state(self.estimate_index).value()
        q_in, w_I, f_I = (p.Eval(context) for p in (self._attitude, self._gyro, self._accel))
        q, qdot, weights = (p.Eval(context) for p in (self._q, self._qdot, self._weights))
        weights = weights * self._anchoring
        q_WI = unit_quaternion(q_in) if all_finite(q_in, w_I, f_I, q, qdot, weights) else None
        if q_WI is None:  # hold the last good state
            return EstimatorTick(np.concatenate([x_prev, np.zeros(2 * nc), [1.0]]))

        ctx = self._plant_context.Eval(context)
        x_rel = self._relative.copy()
        x_rel[self._joint_q], x_rel[self._joint_v] = q, qdot
        plant.SetPositionsAndVelocities(ctx, self._instance, x_rel)
        q_BI, w_BI_B = self._q_MI, None
        if self._imu_body is not None:  # I turns relative to B with the joints
            X_BM = self._imu_body.EvalPoseInWorld(ctx)
            q_BI = quaternion_product(X_BM.rotation().ToQuaternion().wxyz(), self._q_MI)
            w_BI_B = self._imu_body.EvalSpatialVelocityInWorld(ctx).rotational()
        q_WB = base_attitude(q_WI, q_BI)
        R_WI, R_WB = rotation_matrix(q_WI), rotation_matrix(q_WB)
        w_WB = base_angular_velocity(R_WI, w_I, self._bias, R_WB, w_BI_B)
        a_W = imu_acceleration(R_WI, f_I, self._g_W)
        p_BS, v_BS_B = self._contact_kinematics(ctx)

        t, t_prev = context.get_time(), context.get_discrete_state(self.time_index)[0]
        rows = context.get_discrete_state(self.anchors_index).value().reshape(-1, 4)
        odometry = leg_odometry(
            x_prev[self._position], x_prev[self._linear], a_W,
            0.0 if math.isnan(t_prev) else t - t_prev, R_WB, w_WB, p_BS, v_BS_B, weights,
            rows[:, 1:], rows[:, 0] > 0.5, self._bodies, self._threshold, self._speed_limit)

        x = np.empty(self.num_states)
        x[self._quaternion], x[self._position] = q_WB, odometry.p_WB
        x[self._angular], x[self._linear] = w_WB, odometry.v_WB
        x[self._joint_q], x[self._joint_v] = q, qdot
        anchors = np.column_stack([odometry.latched.astype(float), odometry.anchors])
        signals = np.concatenate([x, odometry.residuals, odometry.dropped.astype(float),
                                  [float(odometry.all_dropped)]])
        return EstimatorTick(signals, x, anchors)

    def _contact_kinematics(self, ctx) -> tuple[np.ndarray, np.ndarray]:
        """(p_BS, v_BS_B), k x 3: the contact points relative to the base, from
        the plant context's base-relative state (module doc)."""
        p, v = [], []
        for body, p_FS in self._feet:
            X_BF = body.EvalPoseInWorld(ctx)
            V_BF = body.EvalSpatialVelocityInWorld(ctx)
            p_FS_B = X_BF.rotation().matrix() @ p_FS  # from F's origin, in B
            p.append((p_FS_B + X_BF.translation()[:, None]).T)
            v.append(V_BF.translational() - p_FS_B.T @ skew(V_BF.rotational()))
        return np.concatenate(p), np.concatenate(v)

    def _update(self, context, discrete_state) -> EventStatus:
        tick = self._tick.Eval(context)
        if tick.x is None:
            return EventStatus.DidNothing()
        discrete_state.get_mutable_vector(self.estimate_index).SetFromVector(tick.x)
        discrete_state.get_mutable_vector(self.time_index).SetFromVector([context.get_time()])
        discrete_state.get_mutable_vector(self.anchors_index).SetFromVector(
            tick.anchors.reshape(-1))
        return EventStatus.Succeeded()


def _local_index(plant_wide: np.ndarray) -> dict[int, int]:
    """{plant-wide index: index in the instance's vector} from the instance's
    entries of an arange."""
    return {int(i): k for k, i in enumerate(plant_wide)}


class StateEstimator(SplitStage):
    """The state estimator stage (module doc). Inputs ``imu_attitude`` (q_WI,
    ImuAttitude), ``imu_angular_velocity`` (w_WI in I), ``imu_linear_acceleration``
    (the specific force in I), ``joint_positions`` and ``joint_velocities`` (n,
    actuator order) and ``stance_weights`` (one per contact point, as
    ``active_contacts``); outputs ``state`` ([q; v] of the model instance in the
    plant's own layout), ``stance_residuals`` [m] and ``dropped_feet`` (0/1),
    one per contact body, and ``fault`` (the inputs not finite: the last state
    held; or every voting foot dropped: the propagated estimate).

    ``X_MI`` is the IMU frame's pose in ``imu_body`` (only its rotation is
    used); ``gyro_bias`` (in I) is subtracted from the gyro's reading;
    ``anchoring`` (one per contact set, default all) says which contacts may
    anchor the leg odometry: the others never vote, in stance or not;
    ``point_speed_limit`` [m/s]: leg_odometry's (default: no limit)."""

    def __init__(self, plant: MultibodyPlant, model_instance: ModelInstanceIndex,
                 base_body: str, imu_body: str, X_MI: RigidTransform | RotationMatrix,
                 contact_sets: list[ContactSet], period: float,
                 residual_threshold: float = 0.01, gyro_bias: np.ndarray | None = None,
                 anchoring: Sequence[bool] | None = None, point_speed_limit: float = math.inf):
        law = StateEstimatorLaw(plant, model_instance, base_body, imu_body, X_MI, contact_sets,
                                period, residual_threshold, gyro_bias, anchoring,
                                point_speed_limit)
        super().__init__("state_estimator", law, law.signal_sizes)
        self.num_joints = law.num_joints
        self.num_contacts = law.num_contacts
        self.num_states = law.num_states

    def set_estimate(self, context, x: np.ndarray) -> None:
        """Take ``x`` ([q; v]) as the estimate at ``context``'s time, with no
        anchors (a robot started at a known state)."""
        law_context = self.law_context(context)
        law_context.SetDiscreteState(self.law.estimate_index, np.asarray(x, dtype=float))
        law_context.SetDiscreteState(self.law.time_index, [context.get_time()])
        law_context.SetDiscreteState(self.law.anchors_index,
                                     np.zeros(4 * self.num_contacts))

    def anchors(self, context) -> tuple[np.ndarray, np.ndarray]:
        """(latched (k,) bool, p_WS (k x 3)): the points' anchors in ``context``."""
        law_context = self.GetSubsystemContext(self.law, context)
        rows = law_context.get_discrete_state(self.law.anchors_index).value().reshape(-1, 4)
        return rows[:, 0] > 0.5, rows[:, 1:].copy()

    def get_imu_attitude_input_port(self) -> InputPort:
        return self.GetInputPort("imu_attitude")

    def get_imu_angular_velocity_input_port(self) -> InputPort:
        return self.GetInputPort("imu_angular_velocity")

    def get_imu_linear_acceleration_input_port(self) -> InputPort:
        return self.GetInputPort("imu_linear_acceleration")

    def get_joint_positions_input_port(self) -> InputPort:
        return self.GetInputPort("joint_positions")

    def get_joint_velocities_input_port(self) -> InputPort:
        return self.GetInputPort("joint_velocities")

    def get_stance_weights_input_port(self) -> InputPort:
        return self.GetInputPort("stance_weights")

    def get_state_output_port(self) -> OutputPort:
        return self.GetOutputPort("state")

    def get_stance_residuals_output_port(self) -> OutputPort:
        return self.GetOutputPort("stance_residuals")

    def get_dropped_feet_output_port(self) -> OutputPort:
        return self.GetOutputPort("dropped_feet")

    def get_fault_output_port(self) -> OutputPort:
        return self.GetOutputPort("fault")
