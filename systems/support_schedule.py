"""P4 and P7: which contact points and joints are active, over time.

A schedule is a list of phases, each from its start time on. A phase says
which contact points are active (their rows of J_S are used and they may
carry force), which points' centre the balancer aims the CoM at, and which
joints are held by a local position servo at given angles instead of being
force-controlled (their columns of J_S are dropped). The CoM-target weights
and the held angles move linearly from the previous phase's values over the
phase's ``ramp`` seconds, so weight can be shifted gradually.

The values are a pure function of time (``phase_values``); the system keeps
them as state, updated where they change (see ``SupportSchedule``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem, OutputPort

from systems.leaf_utils import declare_events_at, declare_ramp_ticks

PORTS = ("active_contacts", "com_target_weights", "held_joints", "held_angles")


@dataclass(frozen=True)
class SupportPhase:
    start: float
    active_points: np.ndarray  # (alpha,) 1.0 active, 0.0 inactive
    target_weights: np.ndarray  # (alpha,) weights of the CoM target's centroid
    held_joints: np.ndarray  # (n,) 1.0 held by position servo, 0.0 force-controlled
    held_angles: np.ndarray  # (n,) [rad], used where held
    ramp: float = 0.0


def ramp_fraction(t: float, start: float, ramp: float) -> float:
    """How far a linear ramp of ``ramp`` seconds from ``start`` has gone at t:
    0 before it, 1 after it (a step at ``start`` when ``ramp`` <= 0). The
    schedule's ramps, and the contacts' load shares (systems.contacts.reach)."""
    if ramp <= 0.0:
        return 1.0 if t >= start else 0.0
    return min(1.0, max(0.0, (t - start) / ramp))


def phase_values(t: float, phases: list[SupportPhase]
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(active_points, target_weights, held_joints, held_angles) at time t.
    Before the first phase, the first phase applies."""
    k = 0
    for i, phase in enumerate(phases):
        if phase.start <= t:
            k = i
    current = phases[k]
    if k == 0 or current.ramp <= 0.0:
        return (current.active_points, current.target_weights, current.held_joints,
                current.held_angles)
    previous = phases[k - 1]
    s = ramp_fraction(t, current.start, current.ramp)
    weights = (1.0 - s) * _normalised(previous.target_weights) + s * _normalised(
        current.target_weights)
    # where a joint was not held before, its held_angles are its posture then
    angles = (1.0 - s) * previous.held_angles + s * current.held_angles
    return current.active_points, weights, current.held_joints, angles


def _normalised(w: np.ndarray) -> np.ndarray:
    total = w.sum()
    return w / total if total > 0.0 else w


class SupportSchedule(LeafSystem):
    """Outputs ``active_contacts`` (alpha), ``com_target_weights`` (alpha),
    ``held_joints`` (n) and ``held_angles`` (n): ``phase_values`` of the time.

    The values change only at a phase's start and, during its ramp, at the
    control ticks (every ``period`` from 0), so they are discrete state: set
    at initialisation, half a tick before the first tick of each phase, and,
    while a phase ramps, at each tick, in a discrete update, to the values
    of the next tick (``declare_ramp_ticks``): every
    reader at a tick, a publish or an update, sees the values of that tick,
    and the simulator stops nowhere but at the ticks. Outside the ramps the
    update does nothing, though Drake marks the outputs changed at every
    tick all the same; the stages' digests of them (``leaf_utils.Digest``)
    compare the values and keep theirs. The outputs are state output ports,
    read in C++."""

    def __init__(self, phases: list[SupportPhase], period: float):
        super().__init__()
        if not phases:
            raise ValueError("a support schedule needs at least one phase")
        self._phases = sorted(phases, key=lambda p: p.start)
        self._indices = []
        for name, value in zip(PORTS, phase_values(0.0, self._phases), strict=True):
            index = self.DeclareDiscreteState(np.asarray(value, dtype=float))
            self.DeclareStateOutputPort(name, index)
            self._indices.append(index)
        self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize)
        declare_events_at(self, [p.start for p in self._phases], self._set_at, period)
        # up to the first tick after each ramp's end, when it reaches its end value
        declare_ramp_ticks(self, [(p.start, p.start + p.ramp + period)
                                  for k, p in enumerate(self._phases) if k > 0 and p.ramp > 0.0],
                           self._ramp_tick, period)

    def _initialize(self, context, state) -> None:
        self._set_at(state, context.get_time())

    def _set_at(self, state, t: float) -> None:
        """The values at t into ``state`` (an unrestricted update's)."""
        self._update(state.get_mutable_discrete_state(), t)

    def _update(self, values, t: float) -> None:
        """The values at t into ``values`` (this system's DiscreteValues)."""
        for index, value in zip(self._indices, phase_values(t, self._phases), strict=True):
            values.get_mutable_vector(index).SetFromVector(value)

    def _ramp_tick(self, context, values, t_k: float) -> EventStatus:
        self._update(values, t_k)
        return EventStatus.Succeeded()

    def get_active_contacts_output_port(self) -> OutputPort:
        return self.GetOutputPort("active_contacts")

    def get_com_target_weights_output_port(self) -> OutputPort:
        return self.GetOutputPort("com_target_weights")

    def get_held_joints_output_port(self) -> OutputPort:
        return self.GetOutputPort("held_joints")

    def get_held_angles_output_port(self) -> OutputPort:
        return self.GetOutputPort("held_angles")
