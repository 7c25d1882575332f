"""An upper-body ("hip") strategy past the CoP bound.

When D.9 cuts the horizontal GAF because the desired CoP would leave the
support, the strategy keeps a share ``g`` of the cut part ``f_cut`` and lets
the ground reaction miss the CoM: the ground-applied moment of the kept part
at the CoP r_P about the CoM p_C (GAF sign, roll and pitch only)

    N_u = ((r_P - p_C) x g f_cut)_xy

is produced by turning the trunk: the joints between the base and the trunk
body B apply -N_u to B (tau = -J_wB^T N_u), so the bodies below receive the
ground's moment -N_u and give it on to B; the CoM then feels the whole
horizontal force while the CoP stays inside the support (the centroidal
moment pivot leaves it).

The lean budget bounds the trunk's excursion. With u the direction B is
turned (that of -N_u), theta = e_R . u and omega = w_WB . u its lean and lean
rate (e_R, w_WB B's rotation error and angular velocity), the lean it would
stop at if braked at max_decel from now on is

    theta_stop = theta + max(omega, 0)^2 / (2 max_decel)

and the share of the cut force kept is

    g = clip(min(1 - theta_stop / max_lean, 1 - omega / max_rate), g_min, 1)

(past the budget, theta_stop > max_lean, the first term is steepened tenfold,
-10 (theta_stop / max_lean - 1), so that the lean does not hover over it).

Past the point where B could still stop inside the budget g turns negative:
the moment reverses and brakes the lean (the horizontal force drops below
D.9's by |g| f_cut, never so far that it changes direction: g_min =
-min(1, s / (1 - s)), s the share D.9 kept). The trunk-orientation term
brings B back once the CoM is recovered.

The strategy is its own stage (``UpperBodyStrategy``) between the CoP clamp
and the allocator: it reads the clamp's f_P, r_P and fault, and hands on the
f_P with the kept share of the cut force.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, InputPort, LeafSystem, OutputPort

from systems.leaf_utils import SplitStage, all_finite, declare_signals_output

# Past the budget the reversal grows this much faster than the fade inside it:
# the whole reversal at 10 % over, so the lean does not hover beyond the budget.
OVERRUN_GAIN = 10.0


def lean_allowance(N_u: np.ndarray, e_R: np.ndarray, w_WB: np.ndarray, max_lean: float,
                   max_rate: float, max_decel: float = math.inf,
                   g_min: float = 0.0) -> float:
    """g in [g_min, 1]: the share of the strategy moment the lean budget allows
    (negative: the moment reversed, braking the lean; module doc)."""
    norm = float(np.linalg.norm(N_u))
    if norm == 0.0:
        return 0.0
    u = -N_u / norm  # the direction B is turned
    theta, omega = float(e_R @ u), float(w_WB @ u)
    theta_stop = theta + max(omega, 0.0) ** 2 / (2.0 * max_decel)
    over = theta_stop / max_lean - 1.0  # > 0: B would stop past the budget
    g = min(-over if over <= 0.0 else -OVERRUN_GAIN * over, 1.0 - omega / max_rate)
    return min(max(g, g_min), 1.0)


def upper_body_gaf(f_full: np.ndarray, f_P: np.ndarray, r_P: np.ndarray, p_WCm: np.ndarray,
                   trunk_lean: np.ndarray, max_lean: float, max_rate: float,
                   max_decel: float = math.inf) -> tuple[np.ndarray, np.ndarray]:
    """(f_P with the allowed share of the cut horizontal force, N_u).
    ``f_full``: the GAF before D.9; ``f_P``, ``r_P``: after it; ``trunk_lean``:
    [e_R (3); w_WB (3)] of the trunk body. With a finite ``max_decel`` the lean
    is braked by the reversed moment (module doc)."""
    f_cut = np.array([f_full[0] - f_P[0], f_full[1] - f_P[1], 0.0])
    if f_P[2] >= 0.0 or not f_cut.any():
        return f_P, np.zeros(3)
    N_full = np.cross(r_P - p_WCm, f_cut)
    N_full[2] = 0.0  # roll and pitch: the allocation keeps the yaw as it was
    g_min = 0.0
    if math.isfinite(max_decel):
        # f_P = s f_full and f_cut = (1 - s) f_full horizontally (D.9)
        kept, cut = float(np.hypot(f_P[0], f_P[1])), float(np.hypot(f_cut[0], f_cut[1]))
        g_min = -min(1.0, kept / cut)
    g = lean_allowance(N_full, trunk_lean[:3], trunk_lean[3:], max_lean, max_rate,
                       max_decel, g_min)
    return f_P + g * f_cut, g * N_full


def strategy_gaf(f_u: np.ndarray, f_P: np.ndarray, r_P: np.ndarray, p_WCm: np.ndarray,
                 trunk_lean: np.ndarray, clamp_fault: float, mass: float,
                 gravity: np.ndarray, max_lean: float, max_rate: float,
                 max_decel: float = math.inf) -> tuple[np.ndarray, np.ndarray, bool]:
    """(f_P handed on, N_u, fault): ``upper_body_gaf`` on the CoP clamp's
    f_P and r_P. While the clamp reports a fault its f_P is not a D.9 cut of
    f_u + M g, so it passes as it is with N_u = 0. On non-finite inputs:
    the fault, the clamp's f_P if finite (else M g) and N_u = 0."""
    if not (math.isfinite(clamp_fault) and all_finite(f_u, f_P, r_P, p_WCm, trunk_lean)):
        return (f_P if all_finite(f_P) else mass * gravity), np.zeros(3), True
    if clamp_fault != 0.0:
        return f_P, np.zeros(3), False
    f_full = f_u + mass * gravity  # P3, before D.9
    f_kept, N_u = upper_body_gaf(f_full, f_P, r_P, p_WCm, trunk_lean, max_lean, max_rate,
                                 max_decel)
    return f_kept, N_u, False


class UpperBodyStrategyLaw(LeafSystem):
    """The strategy's law: inputs as ``UpperBodyStrategy``'s; output
    ``signals`` = [f_P (3); N_u (3); fault (1)]."""

    def __init__(self, mass: float, gravity: np.ndarray, max_lean: float, max_rate: float,
                 max_decel: float = math.inf):
        super().__init__()
        self._mass = float(mass)
        self._gravity = np.asarray(gravity, dtype=float).copy()
        self._budget = (float(max_lean), float(max_rate), float(max_decel))
        self._user_force = self.DeclareVectorInputPort("user_force", 3)
        self._clamped_gaf = self.DeclareVectorInputPort("clamped_gaf", 3)
        self._desired_cop = self.DeclareVectorInputPort("desired_cop", 3)
        self._com_position = self.DeclareVectorInputPort("com_position", 3)
        self._trunk_lean = self.DeclareVectorInputPort("trunk_lean", 6)
        self._clamp_fault = self.DeclareVectorInputPort("clamp_fault", 1)
        declare_signals_output(self, 7, self._calc)

    def _calc(self, context) -> np.ndarray:
        f_P, N_u, fault = strategy_gaf(
            self._user_force.Eval(context), self._clamped_gaf.Eval(context),
            self._desired_cop.Eval(context), self._com_position.Eval(context),
            self._trunk_lean.Eval(context), float(self._clamp_fault.Eval(context)[0]),
            self._mass, self._gravity, *self._budget)
        return np.concatenate([f_P, N_u, [1.0 if fault else 0.0]])


class UpperBodyStrategy(SplitStage):
    """Inputs ``user_force`` f_u (the balancer's), ``clamped_gaf`` f_P and
    ``desired_cop`` r_P (the CoP clamp's, after D.9), ``com_position``,
    ``trunk_lean`` [e_R; w_WB] (the trunk-orientation stage's) and
    ``clamp_fault`` (the CoP clamp's); outputs ``desired_gaf`` f_P (3, for the
    allocator), ``strategy_moment`` N_u (3, for the trunk's joints) and
    ``fault``. The lean budget: ``max_lean`` [rad], ``max_rate`` [rad/s],
    ``max_decel`` [rad/s^2] (module doc)."""

    def __init__(self, mass: float, gravity: np.ndarray, max_lean: float, max_rate: float,
                 max_decel: float = math.inf):
        super().__init__("upper_body_strategy_law",
                         UpperBodyStrategyLaw(mass, gravity, max_lean, max_rate, max_decel),
                         {"desired_gaf": 3, "strategy_moment": 3, "fault": 1})

    def get_user_force_input_port(self) -> InputPort:
        return self.GetInputPort("user_force")

    def get_clamped_gaf_input_port(self) -> InputPort:
        return self.GetInputPort("clamped_gaf")

    def get_desired_cop_input_port(self) -> InputPort:
        return self.GetInputPort("desired_cop")

    def get_com_position_input_port(self) -> InputPort:
        return self.GetInputPort("com_position")

    def get_trunk_lean_input_port(self) -> InputPort:
        return self.GetInputPort("trunk_lean")

    def get_clamp_fault_input_port(self) -> InputPort:
        return self.GetInputPort("clamp_fault")

    def get_desired_gaf_output_port(self) -> OutputPort:
        return self.GetOutputPort("desired_gaf")

    def get_strategy_moment_output_port(self) -> OutputPort:
        return self.GetOutputPort("strategy_moment")

    def get_fault_output_port(self) -> OutputPort:
        return self.GetOutputPort("fault")


def trunk_torques_for(J_wB: np.ndarray, N: np.ndarray) -> np.ndarray:
    """tau = -J_wB^T N: the joints between the base and B apply -N to B."""
    return -(J_wB.T @ N)


class UpperBodyTorque(LeafSystem):
    """Inputs ``trunk_jacobian`` (J_wB row-major, 3 x n) and
    ``strategy_moment`` N_u; output ``upper_body_torque`` -J_wB^T N_u."""

    def __init__(self, num_joints: int):
        super().__init__()
        self._n = num_joints
        self._jacobian = self.DeclareVectorInputPort("trunk_jacobian", 3 * num_joints)
        self._moment = self.DeclareVectorInputPort("strategy_moment", 3)
        self.DeclareVectorOutputPort("upper_body_torque", BasicVector(num_joints), self._calc)

    def _calc(self, context, output) -> None:
        J_wB = self._jacobian.Eval(context).reshape(3, self._n)
        N = self._moment.Eval(context)
        tau = trunk_torques_for(J_wB, N)
        output.SetFromVector(tau if np.isfinite(tau).all() else np.zeros(self._n))

    def get_trunk_jacobian_input_port(self) -> InputPort:
        return self._jacobian

    def get_strategy_moment_input_port(self) -> InputPort:
        return self._moment

    def get_upper_body_torque_output_port(self) -> OutputPort:
        return self.get_output_port(0)
