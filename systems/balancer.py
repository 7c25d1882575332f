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

from typing import NamedTuple

import numpy as np
from pydrake.systems.framework import BasicVector, InputPort, LeafSystem, OutputPort

from systems.leaf_utils import Digest, GainStage, all_finite, declare_signals_output


def target_weights(weights: np.ndarray | None, num_contacts: int) -> np.ndarray:
    """Weights normalised to sum to one (alpha,); none, or none positive, means
    every point equally. The balancer recomputes these only when its
    ``com_target_weights`` input changes."""
    if weights is not None:
        total = float(weights.sum())
        if total > 0.0:
            return weights / total
    return np.full(num_contacts, 1.0 / num_contacts)


def support_center(p_WS: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """Horizontal (weighted) centroid of the contact points (alpha x 3) -> (2,).
    The weights pick the points the CoM is aimed at (P4: e.g. one foot)."""
    return (target_weights(weights, len(p_WS)) @ p_WS)[:2]


def balancer_user_force(
    p_WCm: np.ndarray,
    v_WCm: np.ndarray,
    p_target_xy: np.ndarray,
    mass: float,
    kp: float,
    kd: float,
    scale: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0),
) -> np.ndarray:
    """f_u = m (K_P e + K_D edot), f_uz = 0 (D.7, D.8; sign as in the module doc),
    K_P = kp diag(scale[:2]) and K_D = kd diag(scale[2:]) on the world x, y."""
    (cx, cy, *_), (vx, vy, *_) = p_WCm.tolist(), v_WCm.tolist()
    tx, ty, *_ = p_target_xy.tolist()
    sp_x, sp_y, sd_x, sd_y = scale
    return np.array([mass * (kp * sp_x * (cx - tx) + kd * sd_x * vx),
                     mass * (kp * sp_y * (cy - ty) + kd * sd_y * vy), 0.0])


class TargetWeights(NamedTuple):
    """The ``com_target_weights`` input, digested once per change."""

    weights: np.ndarray  # normalised (alpha,)
    finite: bool  # the input was finite


class BalancerLaw(LeafSystem):
    """The balancer's law: inputs as ``Balancer``'s; output ``signals`` =
    [f_u (3); fault (1)]. The gains are numeric parameters [K_P (1/s^2),
    K_D (1/s)] of the Context, so they can be changed while running; their
    factors per world axis, ``scale`` (kp's x, y; kd's x, y), are fixed."""

    def __init__(self, mass: float, num_contacts: int, kp: float, kd: float,
                 ground: np.ndarray | None = None, target_offset: np.ndarray | None = None,
                 scale: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)):
        super().__init__()
        self._mass = float(mass)
        self._scale = tuple(float(x) for x in scale)
        # p_TO: the CoM target moved off the target points' centroid (world x, y).
        self._offset = None if target_offset is None or not np.any(target_offset) else \
            np.append(np.asarray(target_offset, dtype=float)[:2], 0.0)
        self._ground = None if ground is None or np.all(ground) else \
            np.asarray(ground, dtype=float)
        self.gains_index = self.DeclareNumericParameter(BasicVector([kp, kd]))
        self._com_position = self.DeclareVectorInputPort("com_position", 3)
        self._com_velocity = self.DeclareVectorInputPort("com_velocity", 3)
        self._contact_positions = self.DeclareVectorInputPort(
            "contact_positions", 3 * num_contacts)
        self._target_weights = self.DeclareVectorInputPort("com_target_weights", num_contacts)
        # The weights change with the support phase only, not every tick.
        self._weights = Digest(
            self, "normalised_target_weights", TargetWeights(np.zeros(num_contacts), True),
            [self._target_weights], self._calc_weights)
        declare_signals_output(self, 4, self._calc)

    def _calc_weights(self, weights: np.ndarray) -> TargetWeights:
        if not all_finite(weights):
            return TargetWeights(target_weights(None, len(weights)), False)
        if self._ground is not None and (weights * self._ground).sum() > 0.0:
            weights = weights * self._ground  # aimed at the feet, as the CoP clamp's polygon
        return TargetWeights(target_weights(weights, len(weights)), True)

    def _calc(self, context) -> np.ndarray:
        p_WCm = self._com_position.Eval(context)
        v_WCm = self._com_velocity.Eval(context)
        p_WS = self._contact_positions.Eval(context)
        target = self._weights.Eval(context)
        if not (target.finite and all_finite(p_WCm, v_WCm, p_WS)):
            return SAFE_SIGNALS  # pure gravity compensation, fault raised
        kp, kd = context.get_numeric_parameter(self.gains_index).value()
        p_target = target.weights.dot(p_WS.reshape(-1, 3))
        if self._offset is not None:
            p_target = p_target + self._offset
        f_x, f_y, f_z = balancer_user_force(p_WCm, v_WCm, p_target, self._mass, kp, kd,
                                            self._scale)
        return np.array([f_x, f_y, f_z, 0.0])


SAFE_SIGNALS = np.array([0.0, 0.0, 0.0, 1.0])  # no user force; fault


class Balancer(GainStage):
    """Inputs ``com_position``, ``com_velocity``, ``contact_positions``,
    ``com_target_weights`` (which points' centroid is the CoM target); outputs
    ``user_force`` f_u and ``fault``. The gains are numeric parameters of the
    law's Context (``get_gains``, ``set_gains`` on this stage's Context).
    ``ground`` (per point, a foot on the ground): the target is the centroid
    of the weighted feet's points while one of them has weight, so that a
    contact on a scene face does not move it (the CoP clamp's polygon is the
    feet's too). ``target_offset`` (x, y; world) moves the target off that
    centroid, e.g. past the toes while a hand on a table carries a share
    (the CoP clamp's region then reaches there: systems.contacts.region_clamp).
    ``scale`` (kp's x, y; kd's x, y) scales the gains per world axis."""

    def __init__(self, mass: float, num_contacts: int, kp: float, kd: float,
                 ground: np.ndarray | None = None, target_offset: np.ndarray | None = None,
                 scale: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)):
        super().__init__("balancer_law",
                         BalancerLaw(mass, num_contacts, kp, kd, ground, target_offset, scale),
                         {"user_force": 3, "fault": 1})

    def get_com_position_input_port(self) -> InputPort:
        return self.GetInputPort("com_position")

    def get_com_velocity_input_port(self) -> InputPort:
        return self.GetInputPort("com_velocity")

    def get_contact_positions_input_port(self) -> InputPort:
        return self.GetInputPort("contact_positions")

    def get_com_target_weights_input_port(self) -> InputPort:
        return self.GetInputPort("com_target_weights")

    def get_user_force_output_port(self) -> OutputPort:
        return self.GetOutputPort("user_force")

    def get_fault_output_port(self) -> OutputPort:
        return self.GetOutputPort("fault")
