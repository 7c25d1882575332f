"""P6 (eq 25): joint torques from the distributed contact forces.

    tau = J_S^T f_S - D qdot - K_q (q - q_0)

J_S^T f_S realises the contact forces with no inverse kinematics or
dynamics; -D qdot is the paper's damping injection (zeta, eq 14) that makes
the redundant joints' internal motion converge. The last term is an optional
weak joint-space stiffness toward the initial posture q_0: the paper holds
inactive joints by local position servos (P7); a weak version on every joint
keeps the redundant posture from drifting after large pushes (K_q = 0 gives
eq 25 exactly).
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem

from systems.leaf_utils import all_finite


def contact_torques(
    J_S: np.ndarray,
    f_S: np.ndarray,
    q: np.ndarray,
    qdot: np.ndarray,
    damping: np.ndarray,
    stiffness: np.ndarray,
    q0: np.ndarray,
) -> np.ndarray:
    """tau = J_S^T f_S - D qdot - K_q (q - q0)   (25)."""
    return J_S.T @ f_S - damping * qdot - stiffness * (q - q0)


class TorqueMapping(LeafSystem):
    """Inputs ``contact_forces``, ``contact_jacobian`` (abstract),
    ``joint_positions``, ``joint_velocities``; output ``desired_torque``.
    Parameters (in the Context): per-joint damping D, posture stiffness K_q and
    posture q_0."""

    def __init__(self, damping: np.ndarray, stiffness: np.ndarray, q0: np.ndarray,
                 num_contacts: int):
        super().__init__()
        n = len(q0)
        self._damping = self.DeclareNumericParameter(BasicVector(np.asarray(damping, float)))
        self._stiffness = self.DeclareNumericParameter(
            BasicVector(np.asarray(stiffness, float)))
        self._q0 = self.DeclareNumericParameter(BasicVector(np.asarray(q0, float)))
        self._contact_forces = self.DeclareVectorInputPort("contact_forces", 3 * num_contacts)
        self._contact_jacobian = self.DeclareAbstractInputPort(
            "contact_jacobian", AbstractValue.Make(np.zeros((3 * num_contacts, n))))
        self._joint_positions = self.DeclareVectorInputPort("joint_positions", n)
        self._joint_velocities = self.DeclareVectorInputPort("joint_velocities", n)
        self._desired_torque = self.DeclareVectorOutputPort("desired_torque", n, self._calc)
        self._fault = self.DeclareVectorOutputPort(
            "fault", 1, lambda c, o: o.SetFromVector([float(not all_finite(*self._inputs(c)))]))

    def _inputs(self, context):
        return (self._contact_jacobian.Eval(context), self._contact_forces.Eval(context),
                self._joint_positions.Eval(context), self._joint_velocities.Eval(context))

    def _calc(self, context, output: BasicVector) -> None:
        inputs = self._inputs(context)
        if not all_finite(*inputs):
            output.SetZero()  # safe: no torque
            return
        output.SetFromVector(contact_torques(
            *inputs,
            context.get_numeric_parameter(self._damping).value(),
            context.get_numeric_parameter(self._stiffness).value(),
            context.get_numeric_parameter(self._q0).value()))

    def set_damping(self, context, damping: np.ndarray) -> None:
        context.get_mutable_numeric_parameter(self._damping).SetFromVector(damping)

    def set_posture_stiffness(self, context, stiffness: np.ndarray) -> None:
        context.get_mutable_numeric_parameter(self._stiffness).SetFromVector(stiffness)

    def get_damping(self, context) -> np.ndarray:
        return context.get_numeric_parameter(self._damping).value().copy()

    def get_contact_forces_input_port(self):
        return self._contact_forces

    def get_contact_jacobian_input_port(self):
        return self._contact_jacobian

    def get_joint_positions_input_port(self):
        return self._joint_positions

    def get_joint_velocities_input_port(self):
        return self._joint_velocities

    def get_desired_torque_output_port(self):
        return self._desired_torque

    def get_fault_output_port(self):
        return self._fault
