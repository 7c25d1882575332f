"""The hydraulic joint torque loop: desired torque in, delivered torque out.

Each joint's torque follows its (saturated) command through a first-order lag
of bandwidth f_c, discretised exactly at the control period dt:

    tau[k+1] = tau[k] + a (sat(tau_des[k]) - tau[k]),   a = 1 - exp(-2 pi f_c dt)

The delivered torque is the discrete state, so the servo also breaks the
feedthrough from the controller to the plant, as a real torque loop does.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem


def lag_coefficient(bandwidth_hz: float, period_s: float) -> float:
    """Exact zero-order-hold discretisation of a first-order lag; inf -> 1."""
    if math.isinf(bandwidth_hz):
        return 1.0
    return 1.0 - math.exp(-2.0 * math.pi * bandwidth_hz * period_s)


def servo_step(tau: np.ndarray, tau_des: np.ndarray, a: float,
               limit: np.ndarray) -> np.ndarray:
    """One tick of the saturated first-order torque loop."""
    return tau + a * (np.clip(tau_des, -limit, limit) - tau)


class TorqueServo(LeafSystem):
    """Input ``desired_torque``; output ``torque`` (the delivered torque, the
    discrete state, updated every ``period_s``)."""

    def __init__(self, effort_limits: np.ndarray, bandwidth_hz: float, period_s: float,
                 initial_torque: np.ndarray | None = None):
        super().__init__()
        n = len(effort_limits)
        self._limit = np.asarray(effort_limits, dtype=float).copy()
        self._a = lag_coefficient(bandwidth_hz, period_s)
        x0 = np.zeros(n) if initial_torque is None else np.asarray(initial_torque, float)
        self._desired_torque = self.DeclareVectorInputPort("desired_torque", n)
        self._state = self.DeclareDiscreteState(BasicVector(x0))
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)
        self._torque = self.DeclareStateOutputPort("torque", self._state)

    def _update(self, context, discrete_state) -> None:
        tau = context.get_discrete_state(self._state).value()
        discrete_state.get_mutable_vector(self._state).SetFromVector(
            servo_step(tau, self._desired_torque.Eval(context), self._a, self._limit))

    def get_desired_torque_input_port(self):
        return self._desired_torque

    def get_torque_output_port(self):
        return self._torque
