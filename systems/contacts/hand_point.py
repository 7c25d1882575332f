"""The reach's hand point from the contact kinematics, and the contact set it
switches on: the glue between ``Reach`` and the controller's signals.

``HandPoint``: the hand point H is the mean of a contact's points S_i, so

    p_WH = mean_i p_WS_i,   J_H = mean_i J_S_i,   v_WH = J_H qdot + v_WC

with J_S the kinematics stage's d(r_S - r_C)/dq (joint columns, as the step
stage drives the swing foot through its rows of J_S) and v_WC the CoM's
velocity. ``ContactGate``: the support's active contacts with the hand's
points held inactive until ``arrived`` is 1.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, InputPort, LeafSystem, OutputPort


class HandPoint(LeafSystem):
    """Inputs ``contact_positions`` (3 alpha), ``contact_jacobian`` (J_S, 3
    alpha x n row-major), ``joint_velocities`` (n), ``com_velocity`` (3);
    outputs ``hand_position``, ``hand_velocity`` (3) and ``hand_jacobian``
    (3 x n row-major) of the mean of the points ``points`` (indices)."""

    def __init__(self, num_contacts: int, num_joints: int, points: list[int]):
        super().__init__()
        if not points or min(points) < 0 or max(points) >= num_contacts:
            raise ValueError("the hand's points must be contact point indices")
        self._alpha, self._n = int(num_contacts), int(num_joints)
        self._points = np.asarray(points, dtype=int)
        self._p = self.DeclareVectorInputPort("contact_positions", 3 * self._alpha)
        self._J = self.DeclareVectorInputPort("contact_jacobian", 3 * self._alpha * self._n)
        self._qdot = self.DeclareVectorInputPort("joint_velocities", self._n)
        self._v_C = self.DeclareVectorInputPort("com_velocity", 3)
        self.DeclareVectorOutputPort("hand_position", 3, self._position,
                                     {self._p.ticket()})
        self.DeclareVectorOutputPort("hand_jacobian", 3 * self._n, self._jacobian,
                                     {self._J.ticket()})
        self.DeclareVectorOutputPort("hand_velocity", 3, self._velocity,
                                     {self._J.ticket(), self._qdot.ticket(), self._v_C.ticket()})

    def _J_H(self, context) -> np.ndarray:  # noqa: N802 (monogram notation)
        J_S = self._J.Eval(context).reshape(self._alpha, 3, self._n)
        return J_S[self._points].mean(axis=0)

    def _position(self, context, output: BasicVector) -> None:
        p = self._p.Eval(context).reshape(self._alpha, 3)
        output.SetFromVector(p[self._points].mean(axis=0))

    def _jacobian(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._J_H(context).reshape(-1))

    def _velocity(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._J_H(context) @ self._qdot.Eval(context)
                             + self._v_C.Eval(context))

    def get_hand_position_output_port(self) -> OutputPort:
        return self.GetOutputPort("hand_position")

    def get_hand_velocity_output_port(self) -> OutputPort:
        return self.GetOutputPort("hand_velocity")

    def get_hand_jacobian_output_port(self) -> OutputPort:
        return self.GetOutputPort("hand_jacobian")


class ContactGate(LeafSystem):
    """Inputs ``support_active_contacts`` (alpha) and ``arrived`` (1); output
    ``active_contacts``: the support's, the points ``points`` times
    ``arrived`` (inactive until the hand has arrived)."""

    def __init__(self, num_contacts: int, points: list[int]):
        super().__init__()
        self._hand = np.zeros(int(num_contacts), dtype=bool)
        self._hand[np.asarray(points, dtype=int)] = True
        self._support = self.DeclareVectorInputPort("support_active_contacts", num_contacts)
        self._arrived = self.DeclareVectorInputPort("arrived", 1)
        self.DeclareVectorOutputPort("active_contacts", num_contacts, self._calc)

    def _calc(self, context, output: BasicVector) -> None:
        active = np.array(self._support.Eval(context), dtype=float)
        arrived = float(self._arrived.Eval(context)[0])
        active[self._hand] *= 1.0 if arrived > 0.5 else 0.0
        output.SetFromVector(active)

    def get_support_active_contacts_input_port(self) -> InputPort:
        return self.GetInputPort("support_active_contacts")

    def get_arrived_input_port(self) -> InputPort:
        return self.GetInputPort("arrived")

    def get_active_contacts_output_port(self) -> OutputPort:
        return self.GetOutputPort("active_contacts")
