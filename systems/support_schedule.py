"""P4 and P7: which contact points and joints are active, over time.

A schedule is a list of phases, each from its start time on. A phase says
which contact points are active (their rows of J_S are used and they may
carry force), which points' centre the balancer aims the CoM at, and which
joints are held by a local position servo at given angles instead of being
force-controlled (their columns of J_S are dropped). The CoM-target weights
and the held angles move linearly from the previous phase's values over the
phase's ``ramp`` seconds, so weight can be shifted gradually.

Everything is a pure function of time: the schedule holds no state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem


@dataclass(frozen=True)
class SupportPhase:
    start: float
    active_points: np.ndarray  # (alpha,) 1.0 active, 0.0 inactive
    target_weights: np.ndarray  # (alpha,) weights of the CoM target's centroid
    held_joints: np.ndarray  # (n,) 1.0 held by position servo, 0.0 force-controlled
    held_angles: np.ndarray  # (n,) [rad], used where held
    ramp: float = 0.0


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
    s = min(1.0, (t - current.start) / current.ramp)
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
    ``held_joints`` (n) and ``held_angles`` (n), from the time alone."""

    def __init__(self, phases: list[SupportPhase]):
        super().__init__()
        if not phases:
            raise ValueError("a support schedule needs at least one phase")
        self._phases = sorted(phases, key=lambda p: p.start)
        alpha = len(phases[0].active_points)
        n = len(phases[0].held_joints)
        deps = {self.time_ticket()}
        for name, size, index in (("active_contacts", alpha, 0),
                                  ("com_target_weights", alpha, 1),
                                  ("held_joints", n, 2), ("held_angles", n, 3)):
            self.DeclareVectorOutputPort(name, size, self._calc(index),
                                         prerequisites_of_calc=deps)

    def _calc(self, index: int):
        def calc(context, output: BasicVector) -> None:
            output.SetFromVector(phase_values(context.get_time(), self._phases)[index])
        return calc

    def get_active_contacts_output_port(self):
        return self.GetOutputPort("active_contacts")

    def get_com_target_weights_output_port(self):
        return self.GetOutputPort("com_target_weights")

    def get_held_joints_output_port(self):
        return self.GetOutputPort("held_joints")

    def get_held_angles_output_port(self):
        return self.GetOutputPort("held_angles")
