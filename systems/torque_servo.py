"""The hydraulic joint torque loop: desired torque in, delivered torque out.

Per joint, every control tick dt:

1. transport delay: the command reaches the loop ``delay_ticks`` ticks late;
2. saturation at the actuator's stall torque tau_max = P_s A r (supply
   pressure, piston area, moment arm);
3. the torque loop closes on a torque sensor with additive noise n, so it
   regulates tau + n to the command; its closed-loop response is a first-order
   lag of bandwidth f_c, discretised exactly:
       tau[k+1] = tau[k] + a (sat(cmd[k-d]) - n[k] - tau[k]),  a = 1 - exp(-2 pi f_c dt)
4. the valve's flow limits the speed: with the square-root valve law the load
   pressure available while moving at qdot is P_s (1 - (qdot / qdot_max)^2),
   qdot_max = Q / (A r), so the torque in the direction of motion shrinks to
   zero at qdot_max (braking torque is not reduced);
5. viscous friction of the actuator, -b qdot.

The delivered torque is discrete state (the output needs no Python call), so
the servo also breaks the feedthrough from controller to plant, as a real
torque loop does; the joint velocity it sees is the one of the sampling tick.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import LeafSystem


def lag_coefficient(bandwidth_hz: float, period_s: float) -> float:
    """Exact zero-order-hold discretisation of a first-order lag; inf -> 1."""
    if math.isinf(bandwidth_hz):
        return 1.0
    return 1.0 - math.exp(-2.0 * math.pi * bandwidth_hz * period_s)


def velocity_limited(tau: np.ndarray, qdot: np.ndarray, tau_max: np.ndarray,
                     qdot_max: np.ndarray) -> np.ndarray:
    """Clips tau to what the valve can deliver while the joint moves at qdot."""
    upper = tau_max * np.maximum(0.0, 1.0 - (np.maximum(qdot, 0.0) / qdot_max) ** 2)
    lower = -tau_max * np.maximum(0.0, 1.0 - (np.minimum(qdot, 0.0) / qdot_max) ** 2)
    return np.minimum(np.maximum(tau, lower), upper)


def servo_step(
    tau: np.ndarray,
    command: np.ndarray,
    noise: np.ndarray,
    qdot: np.ndarray,
    a: float,
    tau_max: np.ndarray,
    qdot_max: np.ndarray,
    friction: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """One tick: (next loop torque, delivered torque). ``command`` is the
    already delayed desired torque."""
    tau_next = tau + a * (np.clip(command, -tau_max, tau_max) - noise - tau)
    delivered = velocity_limited(tau_next, qdot, tau_max, qdot_max) - friction * qdot
    return tau_next, delivered


class TorqueServo(LeafSystem):
    """Inputs ``desired_torque``, ``joint_velocities`` (the robot's true ones)
    and ``sensor_noise`` [N m]; output ``torque``, the delivered torque.

    Discrete state: the loop torque, the delivered torque and the delay line.
    A non-finite command is not passed on: the delay line holds the last
    finite one, and the ``fault`` output counts such ticks."""

    def __init__(self, tau_max: np.ndarray, bandwidth_hz: float, period_s: float,
                 delay_ticks: int = 0, qdot_max: np.ndarray | None = None,
                 friction: np.ndarray | None = None):
        super().__init__()
        n = len(tau_max)
        self._n = n
        self._tau_max = np.asarray(tau_max, dtype=float).copy()
        self._qdot_max = (np.full(n, np.inf) if qdot_max is None
                          else np.asarray(qdot_max, dtype=float).copy())
        self._friction = np.zeros(n) if friction is None else np.asarray(friction, float)
        self._a = lag_coefficient(bandwidth_hz, period_s)
        self._delay = int(delay_ticks)
        self._desired_torque = self.DeclareVectorInputPort("desired_torque", n)
        self._joint_velocities = self.DeclareVectorInputPort("joint_velocities", n)
        self._sensor_noise = self.DeclareVectorInputPort("sensor_noise", n)
        self._loop = self.DeclareDiscreteState(n)
        self._delivered = self.DeclareDiscreteState(n)
        self._line = self.DeclareDiscreteState(max(1, self._delay) * n)
        self._faults = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)
        self._torque = self.DeclareStateOutputPort("torque", self._delivered)
        self._fault = self.DeclareStateOutputPort("fault_count", self._faults)

    def _update(self, context, discrete_state) -> None:
        n, d = self._n, self._delay
        line = context.get_discrete_state(self._line).value()
        faults = context.get_discrete_state(self._faults).value()[0]
        command = self._desired_torque.Eval(context)
        if not np.all(np.isfinite(command)):
            faults += 1.0
            command = line[-n:] if d else context.get_discrete_state(self._loop).value()
        if d:
            delayed = line[:n]
            discrete_state.get_mutable_vector(self._line).SetFromVector(
                np.concatenate([line[n:], command]))
        else:
            delayed = command
        noise = self._sensor_noise.Eval(context)
        qdot = self._joint_velocities.Eval(context)
        if not np.all(np.isfinite(qdot)):
            qdot = np.zeros(n)
        tau, delivered = servo_step(
            context.get_discrete_state(self._loop).value(), delayed, noise, qdot,
            self._a, self._tau_max, self._qdot_max, self._friction)
        discrete_state.get_mutable_vector(self._loop).SetFromVector(tau)
        discrete_state.get_mutable_vector(self._delivered).SetFromVector(delivered)
        discrete_state.get_mutable_vector(self._faults).SetFromVector([faults])

    def get_desired_torque_input_port(self):
        return self._desired_torque

    def get_joint_velocities_input_port(self):
        return self._joint_velocities

    def get_sensor_noise_input_port(self):
        return self._sensor_noise

    def get_torque_output_port(self):
        return self._torque

    def get_fault_count_output_port(self):
        return self._fault
