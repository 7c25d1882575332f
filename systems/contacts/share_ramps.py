"""Support phases that add or drop a face contact with a load share: the
share ramped in and out instead of stepped.

Each contact with a fixed share ``s_max`` (a hand on a table carrying a
fraction of the weight) has, per support phase k, an activity ``a_k`` (0/1:
whether the phase lists it). Its share's level L (0..1) moves linearly from
where it stands at the phase's start toward ``a_k`` over the phase's ramp
``T_k``, with the support schedule's own ramp r (``ramp_fraction``):

    L(t) = (1 - r(t; t_k, T_k)) L(t_k) + r(t; t_k, T_k) a_k,   t_k <= t < t_k+1
    s(t) = s_max L(t)

the first phase (and the time before it) at its own activity, with no ramp.
So a phase that adds the contact ramps its share in from 0 over its ramp, a
phase that drops it ramps it out to 0, a ramp of 0 is a step, and a phase
that starts during another's ramp carries on from the level reached
(continuous in t for every ramp > 0). The contact is held active while its
phase lists it or its level is above 0: from the start of a ramp in, through
a ramp out, inactive at its end.

The values change only at the phases' starts and, during their ramps, at
the control ticks; the system keeps them as discrete state, set as the
support schedule sets its own (``ShareRamps``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, InputPort, LeafSystem, OutputPort

from systems.leaf_utils import declare_events_at, declare_ramp_ticks
from systems.support_schedule import ramp_fraction


@dataclass(frozen=True, eq=False)
class ShareSchedule:
    """The phases as the shares see them: ``starts`` (K,) [s], ascending,
    ``ramps`` (K,) [s], ``active`` (K, C) 0/1 (whether phase k lists the
    contact of share c) and ``shares`` (C,) each share's ``s_max``."""

    starts: np.ndarray
    ramps: np.ndarray
    active: np.ndarray
    shares: np.ndarray

    def __post_init__(self) -> None:
        starts = np.asarray(self.starts, dtype=float).reshape(-1)
        ramps = np.asarray(self.ramps, dtype=float).reshape(-1)
        shares = np.asarray(self.shares, dtype=float).reshape(-1)
        active = np.asarray(self.active, dtype=float).reshape(len(starts), len(shares))
        if not len(starts):
            raise ValueError("a share schedule needs at least one phase")
        if not (np.all(np.isfinite(starts)) and np.all(np.diff(starts) >= 0.0)
                and np.all(np.isfinite(ramps)) and np.all(ramps >= 0.0)):
            raise ValueError("the phases' starts must ascend and their ramps be >= 0")
        if not (np.all(np.isfinite(shares)) and np.all((shares >= 0.0) & (shares <= 1.0))):
            raise ValueError("each share must lie in 0..1")
        object.__setattr__(self, "starts", starts)
        object.__setattr__(self, "ramps", ramps)
        object.__setattr__(self, "active", (active > 0.5).astype(float))
        object.__setattr__(self, "shares", shares)

    def ramp_windows(self, period: float) -> list[tuple[float, float]]:
        """(start, end) of each phase's ramp after the first, up to the first
        tick at or after its end, when the level reaches its phase's value."""
        return [(s, s + r + period) for s, r in zip(self.starts[1:], self.ramps[1:],
                                                     strict=True) if r > 0.0]


def share_levels(t: float, schedule: ShareSchedule) -> np.ndarray:
    """L (C,) at t: each share's fraction of its ``s_max`` (module docstring)."""
    level = schedule.active[0]
    start, ramp, target = schedule.starts[0], 0.0, schedule.active[0]
    for k in range(1, len(schedule.starts)):
        if schedule.starts[k] > t:
            break
        r = ramp_fraction(schedule.starts[k], start, ramp)  # the level at this start
        level = (1.0 - r) * level + r * target
        start, ramp, target = schedule.starts[k], schedule.ramps[k], schedule.active[k]
    r = ramp_fraction(t, start, ramp)
    return (1.0 - r) * level + r * target


def ramped_shares(t: float, schedule: ShareSchedule) -> tuple[np.ndarray, np.ndarray]:
    """(s (C,), each share's load share at t; held (C,), 1.0 where its contact
    is active: its phase lists it, or its level is still above 0)."""
    level = share_levels(t, schedule)
    k = max(0, int(np.searchsorted(schedule.starts, t, side="right")) - 1)
    held = np.maximum(schedule.active[k], (level > 0.0).astype(float))
    return schedule.shares * level, held


def held_active_contacts(active_in: np.ndarray, held: np.ndarray,
                         points: Sequence[Sequence[int]]) -> np.ndarray:
    """The support's active contacts with the points of each held share's
    contact (``points[c]``, indices) set active."""
    active = np.array(active_in, dtype=float)
    for c, index in enumerate(points):
        if held[c] > 0.5:
            active[list(index)] = 1.0
    return active


class ShareRamps(LeafSystem):
    """Input ``support_active_contacts`` (alpha, the support schedule's);
    outputs ``active_contacts`` (alpha: the input with each held share's
    points active) and ``load_share`` (C: ``s(t)``, one per share, in the
    order of ``points``), for the allocator's and the CoP clamp's
    ``face_shares``.

    The shares' values and which are held are discrete state, set at
    initialisation, half a tick before the first tick of each phase and,
    during a ramp, at each tick to the values of the next one, as the
    support schedule sets its own (``declare_ramp_ticks``); ``load_share``
    is a state output port, ``active_contacts`` depends on the input and
    that state only."""

    def __init__(self, num_contacts: int, points: Sequence[Sequence[int]],
                 schedule: ShareSchedule, period: float):
        super().__init__()
        if not period > 0.0:
            raise ValueError("the period must be positive")
        if len(points) != len(schedule.shares):
            raise ValueError("one set of points per share")
        alpha = int(num_contacts)
        if any(not index or min(index) < 0 or max(index) >= alpha for index in points):
            raise ValueError("each share's points must be contact point indices")
        self._points = tuple(tuple(int(i) for i in index) for index in points)
        self._schedule = schedule
        share, held = ramped_shares(0.0, schedule)
        self._share = self.DeclareDiscreteState(share)
        self._held = self.DeclareDiscreteState(held)
        self._support = self.DeclareVectorInputPort("support_active_contacts", alpha)
        self.DeclareVectorOutputPort("active_contacts", alpha, self._active,
                                     {self._support.ticket(), self.xd_ticket()})
        self.DeclareStateOutputPort("load_share", self._share)
        self.DeclareInitializationUnrestrictedUpdateEvent(
            lambda context, state: self._set(context, state.get_mutable_discrete_state(),
                                             context.get_time()))
        declare_events_at(self, schedule.starts,
                          lambda state, t: self._write(state.get_mutable_discrete_state(),
                                                       *ramped_shares(t, schedule)),
                          period)
        declare_ramp_ticks(self, schedule.ramp_windows(period), self._set, period)

    def _write(self, values, share: np.ndarray, held: np.ndarray) -> None:
        """``share`` and ``held`` into ``values`` (this system's DiscreteValues)."""
        values.get_mutable_vector(self._share).SetFromVector(share)
        values.get_mutable_vector(self._held).SetFromVector(held)

    def _set(self, context, values, t: float) -> EventStatus:
        share, held = ramped_shares(t, self._schedule)
        if (np.array_equal(share, context.get_discrete_state(self._share).value())
                and np.array_equal(held, context.get_discrete_state(self._held).value())):
            return EventStatus.DidNothing()
        self._write(values, share, held)
        return EventStatus.Succeeded()

    def _active(self, context, output: BasicVector) -> None:
        output.SetFromVector(held_active_contacts(
            self._support.Eval(context), context.get_discrete_state(self._held).value(),
            self._points))

    def get_support_active_contacts_input_port(self) -> InputPort:
        return self.GetInputPort("support_active_contacts")

    def get_active_contacts_output_port(self) -> OutputPort:
        return self.GetOutputPort("active_contacts")

    def get_load_share_output_port(self) -> OutputPort:
        return self.GetOutputPort("load_share")
