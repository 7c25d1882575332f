"""Appendix D (D.7-D.8): the CoM balancer that produces the user force f_u.

Sign convention (used by every stage): forces are those the robot applies to
the ground, world frame, z up. The restoring force on the CoM is -f_u, so the
paper's D.7-D.8 (written for the force acting on the CoM, per unit mass)

    -f_u = -m (K_P e + K_D edot)

gives f_u = m (K_P e + K_D edot), with e the horizontal offset of the CoM
from the centre of the support points (the paper's balancing origin) and
f_uz = 0. With the ZMP shift of D.6 the CoM error then obeys
e'' + K_D e' + K_P e = 0 while the desired CoP stays inside the support.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from systems.leaf_utils import all_finite


def support_center(p_WS: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """Horizontal (weighted) centroid of the contact points (alpha x 3) -> (2,).
    The weights pick the points the CoM is aimed at (P4: e.g. one foot)."""
    if weights is None:
        return p_WS[:, :2].mean(axis=0)
    w = weights.tolist()
    total = sum(w)
    if total <= 0.0:
        return p_WS[:, :2].mean(axis=0)
    points = p_WS.tolist()
    return np.array([sum(wi * p[0] for wi, p in zip(w, points, strict=True)) / total,
                     sum(wi * p[1] for wi, p in zip(w, points, strict=True)) / total])


def balancer_user_force(
    p_WCm: np.ndarray,
    v_WCm: np.ndarray,
    p_target_xy: np.ndarray,
    mass: float,
    kp: float,
    kd: float,
) -> np.ndarray:
    """f_u = m (K_P e + K_D edot), f_uz = 0 (D.7, D.8; sign as in the module doc)."""
    ex, ey = p_WCm[0] - p_target_xy[0], p_WCm[1] - p_target_xy[1]
    return np.array([mass * (kp * ex + kd * v_WCm[0]), mass * (kp * ey + kd * v_WCm[1]), 0.0])


class Balancer(LeafSystem):
    """Inputs ``com_position``, ``com_velocity``, ``contact_positions``,
    ``com_target_weights`` (which points' centroid is the CoM target); output
    ``user_force`` f_u. The gains are numeric parameters [K_P (1/s^2), K_D (1/s)]
    of the Context, so they can be changed while running."""

    def __init__(self, mass: float, num_contacts: int, kp: float, kd: float):
        super().__init__()
        self._mass = float(mass)
        self._gains_index = self.DeclareNumericParameter(BasicVector([kp, kd]))
        self._com_position = self.DeclareVectorInputPort("com_position", 3)
        self._com_velocity = self.DeclareVectorInputPort("com_velocity", 3)
        self._contact_positions = self.DeclareVectorInputPort(
            "contact_positions", 3 * num_contacts)
        self._target_weights = self.DeclareVectorInputPort("com_target_weights", num_contacts)
        # Narrow prerequisites: recomputed when an input or a gain changes, not
        # whenever time advances.
        self._user_force = self.DeclareVectorOutputPort(
            "user_force", 3, self._calc,
            prerequisites_of_calc={self.all_input_ports_ticket(),
                                   self.all_parameters_ticket()})
        self._fault = self.DeclareVectorOutputPort(
            "fault", 1, lambda c, o: o.SetFromVector([float(not all_finite(*self._inputs(c)))]))

    def _inputs(self, context):
        return (self._com_position.Eval(context), self._com_velocity.Eval(context),
                self._contact_positions.Eval(context), self._target_weights.Eval(context))

    def _calc(self, context, output: BasicVector) -> None:
        kp, kd = context.get_numeric_parameter(self._gains_index).value()
        p_WCm, v_WCm, p_WS, weights = self._inputs(context)
        if not all_finite(p_WCm, v_WCm, p_WS, weights):
            output.SetZero()  # safe: pure gravity compensation
            return
        output.SetFromVector(balancer_user_force(
            p_WCm, v_WCm, support_center(p_WS.reshape(-1, 3), weights), self._mass, kp, kd))

    def get_gains(self, context) -> np.ndarray:
        return context.get_numeric_parameter(self._gains_index).value().copy()

    def set_gains(self, context, kp: float, kd: float) -> None:
        context.get_mutable_numeric_parameter(self._gains_index).SetFromVector([kp, kd])

    def get_com_position_input_port(self):
        return self._com_position

    def get_com_velocity_input_port(self):
        return self._com_velocity

    def get_contact_positions_input_port(self):
        return self._contact_positions

    def get_com_target_weights_input_port(self):
        return self._target_weights

    def get_user_force_output_port(self):
        return self._user_force

    def get_fault_output_port(self):
        return self._fault
