"""P1: whole-body kinematics for the contact force controller.

From the robot's state this stage computes, once per tick, the centre of mass
(CoM) position and velocity, the preset contact points' world positions and the
multi-contact Jacobian

    J_S = d(r_S - r_C)/dq        (3 alpha x n, joint columns only)

i.e. each point's translational Jacobian minus the CoM Jacobian, both expressed
in the world frame W, with the floating base's columns dropped. It maps forces
the robot applies at the contact points to the joint torques producing them
with the feet held still.

The stage owns its own (controller) MultibodyPlant and Context, so the model it
believes in may differ from the simulated one.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable, ModelInstanceIndex
from pydrake.systems.framework import InputPort, LeafSystem, OutputPort, ValueProducer

from systems.leaf_utils import SplitStage, all_finite, check_robot_only, declare_signals_output


@dataclass(frozen=True)
class ContactSet:
    """Preset contact points p_BS (k x 3) fixed on one body."""

    body: str
    p_BS: np.ndarray


@dataclass
class KinematicsFrame:
    """Everything the downstream stages need, computed once per tick."""

    p_WCm: np.ndarray  # (3,)
    v_WCm: np.ndarray  # (3,)
    p_WS: np.ndarray  # (alpha, 3)
    J_S: np.ndarray  # (3 alpha, n)
    q: np.ndarray  # (n,) actuated joint positions
    qdot: np.ndarray  # (n,) actuated joint velocities
    fault: bool = False  # the state was not finite: everything above is zero

    @property
    def signals(self) -> np.ndarray:
        """The vectors named in SIGNALS, concatenated (J_S row-major)."""
        return np.concatenate([self.p_WCm, self.v_WCm, self.p_WS.reshape(-1),
                               self.J_S.reshape(-1), self.q, self.qdot, [float(self.fault)]])


def multi_contact_jacobian(
    J_WS: np.ndarray, J_WCm: np.ndarray, joint_velocity_indices: np.ndarray | slice
) -> np.ndarray:
    """J_S = J_WS - J_WCm per point, joint columns only (P1).

    J_WS is (3 alpha x nv), J_WCm is (3 x nv); the result is (3 alpha x n).
    """
    alpha = J_WS.shape[0] // 3
    J = J_WS[:, joint_velocity_indices].reshape(alpha, 3, -1) \
        - J_WCm[np.newaxis, :, joint_velocity_indices]
    return J.reshape(3 * alpha, -1)


def as_slice(indices: np.ndarray) -> np.ndarray | slice:
    """A consecutive run of indices as a slice (a view, no copy, when indexing)."""
    if len(indices) and np.array_equal(indices, np.arange(indices[0], indices[0] + len(indices))):
        return slice(int(indices[0]), int(indices[0]) + len(indices))
    return indices


# The stage's vector outputs, in order; the law's ``signals`` output is their
# concatenation.
SIGNALS = ("com_position", "com_velocity", "contact_positions", "contact_jacobian",
           "joint_positions", "joint_velocities", "fault")


class MultiContactKinematics(LeafSystem):
    """The stage's law as one LeafSystem: input ``state`` [q; v] of the robot;
    output ``signals``, the vectors named in SIGNALS concatenated (J_S
    row-major, 3 alpha x n).

    The controller plant's Context lives in a cache entry of this system's
    Context (as Drake's InverseDynamics keeps its own), never on ``self``: it
    is set from the state input inside the one computation per tick."""

    def __init__(
        self,
        plant: MultibodyPlant,
        model_instance: ModelInstanceIndex,
        contact_sets: list[ContactSet],
        mass_scale: float = 1.0,
        p_BcmOffset: np.ndarray | None = None,
    ):
        """``mass_scale`` and ``p_BcmOffset`` (added to every body's CoM, in
        its own frame) make the controller's model deliberately wrong."""
        super().__init__()
        check_robot_only(plant, model_instance)
        self._plant = plant
        plant_context = plant.CreateDefaultContext()
        self._instances = [model_instance]
        offset = np.zeros(3) if p_BcmOffset is None else np.asarray(p_BcmOffset, float)
        for body_index in plant.GetBodyIndices(model_instance):
            body = plant.get_body(body_index)
            body.SetMass(plant_context, body.default_mass() * mass_scale)
            body.SetCenterOfMassInBodyFrame(plant_context, body.default_com() + offset)
        self.total_mass = plant.CalcTotalMass(plant_context, self._instances)
        self._frames = [plant.GetBodyByName(c.body, model_instance).body_frame()
                        for c in contact_sets]
        self._p_BS = [np.asarray(c.p_BS, dtype=float).T.copy() for c in contact_sets]
        self._points = list(zip(self._frames, self._p_BS, strict=True))
        self._W = plant.world_frame()
        actuators = [plant.get_joint_actuator(i)
                     for i in plant.GetJointActuatorIndices(model_instance)]
        joints = [a.joint() for a in actuators]
        # Joints in actuator order; usually a consecutive run of the state.
        self._q_index = as_slice(np.array([j.position_start() for j in joints], dtype=int))
        self._v_index = as_slice(np.array([j.velocity_start() for j in joints], dtype=int))
        self._nq = plant.num_positions()
        n = len(joints)
        alpha = sum(p.shape[1] for p in self._p_BS)
        self.num_joints = n
        self.num_contacts = alpha

        nx = plant.num_positions(model_instance) + plant.num_velocities(model_instance)
        self._state_port = self.DeclareVectorInputPort("state", nx)
        # Each Context gets its own clone of the configured plant context; it
        # depends on nothing, so evaluating it never calls back into Python.
        self._plant_context = self.DeclareCacheEntry(
            description="controller_plant_context",
            value_producer=ValueProducer(allocate=AbstractValue.Make(plant_context).Clone,
                                         calc=lambda context, value: None),
            prerequisites_of_calc={self.nothing_ticket()})
        self._empty = KinematicsFrame(np.zeros(3), np.zeros(3), np.zeros((alpha, 3)),
                                      np.zeros((3 * alpha, n)), np.zeros(n), np.zeros(n))
        self.signal_sizes = dict(zip(SIGNALS, (3, 3, 3 * alpha, 3 * alpha * n, n, n, 1),
                                     strict=True))
        declare_signals_output(self, sum(self.signal_sizes.values()),
                               lambda context: self.calc_frame(context).signals)

    def calc_frame(self, context) -> KinematicsFrame:
        plant, W, kV = self._plant, self._W, JacobianWrtVariable.kV
        x = self._state_port.Eval(context)
        if not all_finite(x):
            return dataclasses.replace(self._empty, fault=True)
        ctx = self._plant_context.Eval(context)
        plant.SetPositionsAndVelocities(ctx, x)
        q, v = x[:self._nq], x[self._nq:]
        p_WCm = plant.CalcCenterOfMassPositionInWorld(ctx, self._instances)
        J_WCm = plant.CalcJacobianCenterOfMassTranslationalVelocity(
            ctx, self._instances, kV, W, W)
        p_WS = np.concatenate([plant.CalcPointsPositions(ctx, frame, p_BS, W).T
                               for frame, p_BS in self._points])
        J_WS = np.concatenate([plant.CalcJacobianTranslationalVelocity(
            ctx, kV, frame, p_BS, W, W) for frame, p_BS in self._points])
        return KinematicsFrame(
            p_WCm=p_WCm, v_WCm=J_WCm.dot(v),  # one Drake call fewer than asking for v_WCm
            p_WS=p_WS, J_S=multi_contact_jacobian(J_WS, J_WCm, self._v_index),
            q=q[self._q_index], qdot=v[self._v_index])

    def get_state_input_port(self) -> InputPort:
        return self._state_port


class ContactKinematics(SplitStage):
    """The kinematics stage: input ``state`` [q; v] of the robot; outputs
    ``com_position``, ``com_velocity``, ``contact_positions`` (3 alpha,
    point-major), ``contact_jacobian`` (J_S row-major, 3 alpha x n),
    ``joint_positions`` and ``joint_velocities`` (n, actuator order) and
    ``fault``.

    The law (MultiContactKinematics) computes everything in one call per
    tick; a C++ Demultiplexer hands out the vectors, so each of the many
    readers of these ports costs no call into Python."""

    def __init__(
        self,
        plant: MultibodyPlant,
        model_instance: ModelInstanceIndex,
        contact_sets: list[ContactSet],
        mass_scale: float = 1.0,
        p_BcmOffset: np.ndarray | None = None,
    ):
        law = MultiContactKinematics(plant, model_instance, contact_sets, mass_scale,
                                     p_BcmOffset)
        super().__init__("multi_contact_kinematics", law, law.signal_sizes)
        self.total_mass = law.total_mass
        self.num_joints = law.num_joints
        self.num_contacts = law.num_contacts

    def get_state_input_port(self) -> InputPort:
        return self.GetInputPort("state")

    def get_com_position_output_port(self) -> OutputPort:
        return self.GetOutputPort("com_position")

    def get_com_velocity_output_port(self) -> OutputPort:
        return self.GetOutputPort("com_velocity")

    def get_contact_positions_output_port(self) -> OutputPort:
        return self.GetOutputPort("contact_positions")

    def get_contact_jacobian_output_port(self) -> OutputPort:
        return self.GetOutputPort("contact_jacobian")

    def get_joint_positions_output_port(self) -> OutputPort:
        return self.GetOutputPort("joint_positions")

    def get_joint_velocities_output_port(self) -> OutputPort:
        return self.GetOutputPort("joint_velocities")

    def get_fault_output_port(self) -> OutputPort:
        return self.GetOutputPort("fault")
