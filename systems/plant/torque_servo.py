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

``lag_coefficient``, ``velocity_limited`` and ``servo_step`` are that law in
numpy. ``TorqueServo`` is the same law as a Diagram of Drake's C++ systems, so
a simulation pays no Python call for it. Its systems, by name (they show in
the systems diagram):

- ``transport_delay``: DiscreteTimeDelay of ``desired_torque`` by d - 1
  steps, the loop's own sampling being the d-th (absent when d is 0);
- ``stall_torque``: Saturation of the command at +-tau_max;
- ``torque_loop_inputs``: Multiplexer of [sat(cmd); ``sensor_noise``];
- ``torque_loop``: discrete LinearSystem, state the loop torque tau:
  tau[k+1] = (1 - a) tau[k] + a sat - a n;
- ``loop_stall_torque``: Saturation of tau at +-tau_max (the loop regulates
  tau + n, so noise can carry tau past it; velocity_limited clips it too);
- ``valve_inputs``, ``valve_flow_limit``: Multiplexer of [tau; qdot] and a
  SymbolicVectorSystem computing velocity_limited (absent when every
  qdot_max is infinite);
- ``viscous_friction``, ``delivered_torque``: Gain -b on ``joint_velocities``
  and the Adder giving ``torque`` (absent when every b is 0).

Timing. All updates at t_k = k dt read the context from before the update: the
delay line records cmd(t_k) while handing on cmd(t_{k-d}), and the loop state
becomes tau[k+1] from tau[k], sat(cmd(t_{k-d})) and n(t_k). The loop torque
is state, so the servo breaks the feedthrough from controller to plant, as a
real torque loop does, and the controller chain is sampled once per tick.
The valve limit and the friction have no state: they use the joint velocity
at which the output is evaluated, so after the update at t_k, up to the one
at t_{k+1}, the delivered torque at time t is
``velocity_limited(tau[k+1], qdot(t)) - b qdot(t)``, i.e.
``servo_step`` with the qdot of the evaluation (joint_velocities feeds
through to torque; the plant's state output does not depend on its
actuation, so this makes no algebraic loop).

The command is finite by contract: the torque mapping upstream outputs zero
torque (and raises its fault flag) whenever its inputs are not.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.symbolic import Expression, MakeVectorVariable, if_then_else
from pydrake.symbolic import max as sym_max
from pydrake.symbolic import min as sym_min
from pydrake.symbolic import pow as sym_pow
from pydrake.systems.framework import Diagram, DiagramBuilder, InputPort, OutputPort
from pydrake.systems.primitives import (
    Adder,
    DiscreteTimeDelay,
    Gain,
    LinearSystem,
    Multiplexer,
    PassThrough,
    Saturation,
    SymbolicVectorSystem,
)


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
    already delayed desired torque; ``qdot`` the joint velocity at which the
    delivered torque is read."""
    tau_next = tau + a * (np.clip(command, -tau_max, tau_max) - noise - tau)
    delivered = velocity_limited(tau_next, qdot, tau_max, qdot_max) - friction * qdot
    return tau_next, delivered


def valve_expressions(tau: np.ndarray, qdot: np.ndarray, tau_max: np.ndarray,
                      qdot_max: np.ndarray) -> list[Expression]:
    """``velocity_limited`` of a torque ``tau`` already within +-tau_max, per
    joint, in Drake's symbolic form. The direction of motion picks the one
    limit that can bind, so only that branch is evaluated; the limit is
    written tau_max - (tau_max / qdot_max^2) qdot^2, which Drake evaluates
    without a product node (equal to velocity_limited's up to rounding)."""
    out = []
    for tau_i, qdot_i, t_max, q_max in zip(tau, qdot, tau_max, qdot_max, strict=True):
        if math.isinf(q_max):
            out.append(Expression(tau_i))
            continue
        drop = (t_max / q_max ** 2) * sym_pow(qdot_i, 2)
        out.append(if_then_else(qdot_i > 0.0, sym_min(tau_i, sym_max(0.0, t_max - drop)),
                                sym_max(tau_i, sym_min(0.0, drop - t_max))))
    return out


class TorqueServo(Diagram):
    """Inputs ``desired_torque``, ``joint_velocities`` (the robot's true ones)
    and ``sensor_noise`` [N m]; output ``torque``, the delivered torque.

    Discrete state: the loop torque and the delay line (see the module
    docstring for the wiring and the timing)."""

    def __init__(self, tau_max: np.ndarray, bandwidth_hz: float, period_s: float,
                 delay_ticks: int = 0, qdot_max: np.ndarray | None = None,
                 friction: np.ndarray | None = None):
        super().__init__()
        tau_max = np.asarray(tau_max, dtype=float).copy()
        n = len(tau_max)
        qdot_max = (np.full(n, np.inf) if qdot_max is None
                    else np.asarray(qdot_max, dtype=float).copy())
        friction = np.zeros(n) if friction is None else np.asarray(friction, dtype=float).copy()
        a = lag_coefficient(bandwidth_hz, period_s)
        delay = int(delay_ticks)

        builder = DiagramBuilder()
        add = builder.AddNamedSystem
        stall = add("stall_torque", Saturation(-tau_max, tau_max))
        command = stall.get_input_port()
        if delay:
            # Before its update at t_k, a DiscreteTimeDelay of m steps outputs
            # the input of t_{k-m-1}; the loop reads it there, so m = d - 1.
            line = add("transport_delay", DiscreteTimeDelay(period_s, delay - 1, n))
            builder.Connect(line.get_output_port(), stall.get_input_port())
            command = line.get_input_port()

        # tau[k+1] = (1 - a) tau[k] + a sat - a n, on the input [sat; n].
        loop_inputs = add("torque_loop_inputs", Multiplexer([n, n]))
        builder.Connect(stall.get_output_port(), loop_inputs.get_input_port(0))
        eye = np.eye(n)
        loop = add("torque_loop", LinearSystem(
            (1.0 - a) * eye, np.hstack([a * eye, -a * eye]), eye, np.zeros((n, 2 * n)),
            period_s))
        builder.Connect(loop_inputs.get_output_port(), loop.get_input_port())
        # The loop regulates tau + n, so noise can carry tau past the stall torque.
        loop_stall = add("loop_stall_torque", Saturation(-tau_max, tau_max))
        builder.Connect(loop.get_output_port(), loop_stall.get_input_port())
        torque = loop_stall.get_output_port()

        qdot_inputs = []
        if not np.all(np.isinf(qdot_max)):
            valve_inputs = add("valve_inputs", Multiplexer([n, n]))
            builder.Connect(torque, valve_inputs.get_input_port(0))
            qdot_inputs.append(valve_inputs.get_input_port(1))
            tau_vars = MakeVectorVariable(n, "tau")
            qdot_vars = MakeVectorVariable(n, "qdot")
            valve = add("valve_flow_limit", SymbolicVectorSystem(
                input=np.concatenate([tau_vars, qdot_vars]),
                output=valve_expressions(tau_vars, qdot_vars, tau_max, qdot_max)))
            builder.Connect(valve_inputs.get_output_port(), valve.get_input_port())
            torque = valve.get_output_port()
        if np.any(friction != 0.0):
            damping = add("viscous_friction", Gain(-friction))
            qdot_inputs.append(damping.get_input_port())
            delivered = add("delivered_torque", Adder(2, n))
            builder.Connect(torque, delivered.get_input_port(0))
            builder.Connect(damping.get_output_port(), delivered.get_input_port(1))
            torque = delivered.get_output_port()
        if not qdot_inputs:  # an ideal, frictionless valve: the port stays for the wiring
            qdot_inputs.append(add("unused_joint_velocities", PassThrough(n)).get_input_port())
        builder.ExportInput(command, "desired_torque")
        builder.ExportInput(qdot_inputs[0], "joint_velocities")
        for port in qdot_inputs[1:]:
            builder.ConnectInput("joint_velocities", port)
        builder.ExportInput(loop_inputs.get_input_port(1), "sensor_noise")
        builder.ExportOutput(torque, "torque")
        builder.BuildInto(self)

        self._desired_torque = self.GetInputPort("desired_torque")
        self._joint_velocities = self.GetInputPort("joint_velocities")
        self._sensor_noise = self.GetInputPort("sensor_noise")
        self._torque = self.GetOutputPort("torque")

    def get_desired_torque_input_port(self) -> InputPort:
        return self._desired_torque

    def get_joint_velocities_input_port(self) -> InputPort:
        return self._joint_velocities

    def get_sensor_noise_input_port(self) -> InputPort:
        return self._sensor_noise

    def get_torque_output_port(self) -> OutputPort:
        return self._torque

