"""P6 (eq 25): joint torques from the distributed contact forces.

    tau = J_S^T f_S - D qdot - K_q (q - q_0)

J_S^T f_S realises the contact forces with no inverse kinematics or
dynamics; -D qdot is the paper's damping injection (zeta, eq 14) that makes
the redundant joints' internal motion converge. The last term is an optional
weak joint-space stiffness toward the initial posture q_0: the paper holds
inactive joints by local position servos (P7); a weak version on every joint
keeps the redundant posture from drifting after large pushes (K_q = 0 gives
eq 25 exactly). Optionally the joint-space term is applied in the null space
of the contact task (eq 26).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from pydrake.systems.framework import BasicVector, InputPort, LeafSystem, OutputPort

from systems.leaf_utils import (
    Digest,
    SplitStage,
    all_finite,
    declare_cached,
    declare_signals_output,
)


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
    return J_S.T.dot(f_S) - damping * qdot - stiffness * (q - q0)


def null_space_torques(J_S: np.ndarray, f_S: np.ndarray, zeta: np.ndarray) -> np.ndarray:
    """tau = J_S^T f_S + (I - J_S^T (J_S^T)^#) zeta   (26): the joint-space term
    acts only where it does not disturb the contact forces."""
    Jt = J_S.T
    return Jt @ f_S + zeta - Jt @ (np.linalg.pinv(Jt, rcond=1e-9) @ zeta)


def held_joint_torques(q: np.ndarray, qdot: np.ndarray, q_target: np.ndarray,
                       kp: np.ndarray, kd: np.ndarray) -> np.ndarray:
    """P7: the local position servo of a joint taken out of the contact task."""
    return -kp * (q - q_target) - kd * qdot


class JointGains(NamedTuple):
    """The Context's joint-space parameters, digested once per change."""

    damping: np.ndarray  # D
    stiffness: np.ndarray  # K_q
    q0: np.ndarray


class HeldSplit(NamedTuple):
    """The support phase's joints and points (P4, P7), digested once per change."""

    held: np.ndarray | None  # the held joints (mask), None when none is
    free: np.ndarray  # the force-controlled joints (mask)
    rows: np.ndarray | None  # the active points' rows of J_S, None when all are
    held_angles: np.ndarray
    finite: bool  # the inputs were finite


class TorqueMappingLaw(LeafSystem):
    """The torque mapping's law: inputs as ``TorqueMapping``'s; output
    ``signals`` = [tau (n); fault (1)]. Parameters (in the Context): per-joint
    damping D, posture stiffness K_q, posture q_0."""

    def __init__(self, damping: np.ndarray, stiffness: np.ndarray, q0: np.ndarray,
                 num_contacts: int, hold_stiffness: np.ndarray | None = None,
                 hold_damping: np.ndarray | None = None, null_space_damping: bool = False):
        super().__init__()
        n = len(q0)
        self._n, self._rows_J = n, 3 * num_contacts
        self.damping_index = self.DeclareNumericParameter(
            BasicVector(np.asarray(damping, float)))
        self.stiffness_index = self.DeclareNumericParameter(
            BasicVector(np.asarray(stiffness, float)))
        self._q0 = self.DeclareNumericParameter(BasicVector(np.asarray(q0, float)))
        self._hold_kp = np.zeros(n) if hold_stiffness is None else np.asarray(hold_stiffness)
        self._hold_kd = np.zeros(n) if hold_damping is None else np.asarray(hold_damping)
        self._null_space = bool(null_space_damping)
        self._contact_forces = self.DeclareVectorInputPort("contact_forces", 3 * num_contacts)
        # J_S row-major (3 alpha x n), as the kinematics stage puts it out.
        self._contact_jacobian = self.DeclareVectorInputPort(
            "contact_jacobian", 3 * num_contacts * n)
        self._joint_positions = self.DeclareVectorInputPort("joint_positions", n)
        self._joint_velocities = self.DeclareVectorInputPort("joint_velocities", n)
        self._active = self.DeclareVectorInputPort("active_contacts", num_contacts)
        self._held = self.DeclareVectorInputPort("held_joints", n)
        self._held_angles = self.DeclareVectorInputPort("held_angles", n)
        # Digested once per change of the parameters, or of the support phase.
        self._gains = declare_cached(
            self, "joint_gains", JointGains(np.zeros(n), np.zeros(n), np.zeros(n)),
            self._calc_gains, {self.all_parameters_ticket()})
        self._split = Digest(
            self, "held_split",
            self._held_split(np.zeros(n), np.ones(num_contacts), np.zeros(n)),
            [self._held, self._active, self._held_angles], self._held_split)
        self._safe = np.zeros(n + 1)
        self._safe[n] = 1.0  # no torque; fault
        declare_signals_output(self, n + 1, self._calc)

    def _calc_gains(self, context) -> JointGains:
        return JointGains(*(context.get_numeric_parameter(i).value().copy()
                            for i in (self.damping_index, self.stiffness_index, self._q0)))

    @staticmethod
    def _held_split(held_in: np.ndarray, active_in: np.ndarray,
                    held_angles: np.ndarray) -> HeldSplit:
        finite = all_finite(held_in, active_in, held_angles)
        held = held_in > 0.5
        rows = np.repeat(active_in > 0.5, 3)
        return HeldSplit(held if held.any() else None, ~held, None if rows.all() else rows,
                         held_angles, finite)

    def _calc(self, context) -> np.ndarray:
        J_S = self._contact_jacobian.Eval(context).reshape(self._rows_J, self._n)
        f_S = self._contact_forces.Eval(context)
        q = self._joint_positions.Eval(context)
        qdot = self._joint_velocities.Eval(context)
        split = self._split.Eval(context)
        if not (split.finite and all_finite(J_S, f_S, q, qdot)):
            return self._safe
        D, K, q0 = self._gains.Eval(context)
        held, free = split.held, split.free
        tau = np.empty(self._n + 1)
        tau[self._n] = 0.0
        if not self._null_space:
            if held is None:  # inactive points carry f_S = 0: their rows add nothing
                tau[:self._n] = contact_torques(J_S, f_S, q, qdot, D, K, q0)
                return tau
            tau[:self._n] = held_joint_torques(q, qdot, split.held_angles, self._hold_kp,
                                               self._hold_kd)
            tau[:self._n][free] = contact_torques(J_S[:, free], f_S, q[free], qdot[free],
                                                  D[free], K[free], q0[free])
            return tau
        tau[:self._n] = 0.0 if held is None else held_joint_torques(
            q, qdot, split.held_angles, self._hold_kp, self._hold_kd)
        if split.rows is not None:  # eq (26) projects with the active rows only
            J_S, f_S = J_S[split.rows], f_S[split.rows]
        zeta = -D[free] * qdot[free] - K[free] * (q[free] - q0[free])
        tau[:self._n][free] = null_space_torques(J_S[:, free], f_S, zeta)
        return tau


class TorqueMapping(SplitStage):
    """Inputs ``contact_forces``, ``contact_jacobian`` (J_S row-major),
    ``joint_positions``, ``joint_velocities``, ``active_contacts``,
    ``held_joints`` and ``held_angles``; outputs ``desired_torque`` and
    ``fault``. Parameters (in the law's Context): per-joint damping D,
    posture stiffness K_q, posture q_0.

    Held joints (P4, P7) have their J_S columns dropped and follow a local PD
    servo; with ``null_space_damping`` the joint-space term uses eq (26)
    instead of eq (25)."""

    def __init__(self, damping: np.ndarray, stiffness: np.ndarray, q0: np.ndarray,
                 num_contacts: int, hold_stiffness: np.ndarray | None = None,
                 hold_damping: np.ndarray | None = None, null_space_damping: bool = False):
        n = len(q0)
        super().__init__("torque_mapping_law", TorqueMappingLaw(
            damping, stiffness, q0, num_contacts, hold_stiffness, hold_damping,
            null_space_damping), {"desired_torque": n, "fault": 1})

    def set_damping(self, context, damping: np.ndarray) -> None:
        self.law_context(context).get_mutable_numeric_parameter(
            self.law.damping_index).SetFromVector(damping)

    def set_posture_stiffness(self, context, stiffness: np.ndarray) -> None:
        self.law_context(context).get_mutable_numeric_parameter(
            self.law.stiffness_index).SetFromVector(stiffness)

    def get_damping(self, context) -> np.ndarray:
        law_context = self.GetSubsystemContext(self.law, context)
        return law_context.get_numeric_parameter(self.law.damping_index).value().copy()

    def get_contact_forces_input_port(self) -> InputPort:
        return self.GetInputPort("contact_forces")

    def get_contact_jacobian_input_port(self) -> InputPort:
        return self.GetInputPort("contact_jacobian")

    def get_joint_positions_input_port(self) -> InputPort:
        return self.GetInputPort("joint_positions")

    def get_joint_velocities_input_port(self) -> InputPort:
        return self.GetInputPort("joint_velocities")

    def get_active_contacts_input_port(self) -> InputPort:
        return self.GetInputPort("active_contacts")

    def get_held_joints_input_port(self) -> InputPort:
        return self.GetInputPort("held_joints")

    def get_held_angles_input_port(self) -> InputPort:
        return self.GetInputPort("held_angles")

    def get_desired_torque_output_port(self) -> OutputPort:
        return self.GetOutputPort("desired_torque")

    def get_fault_output_port(self) -> OutputPort:
        return self.GetOutputPort("fault")
