"""The layout of a named-doubles message (Drake's ``lcmt_drake_signal``)
and its checks, as pure functions testable without LCM or Drake's systems.

A message carries groups of entries (a sensor, a command, a telemetry
signal), each entry named ``<group>.<entry>``, in a fixed order both ends
agree on. ``check_signal`` says why a received message cannot be used, or
nothing; ``safe_command`` is the joint damping a controller falls back on.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

# What a check found, as a code carried by a decoder's ``status`` output.
OK = 0
NO_MESSAGE = 1  # nothing received yet
WRONG_SIZE = 2
WRONG_NAMES = 3
NOT_FINITE = 4
STALE = 5  # older than the timeout at the receiver's time
GAP = 6  # a gap since the last good message longer than the timeout
SILENT = 7  # nothing received for the timeout, in wall time (set by the application)

STATUS_NAMES = {OK: "ok", NO_MESSAGE: "no message yet", WRONG_SIZE: "wrong size",
                WRONG_NAMES: "wrong names", NOT_FINITE: "not finite", STALE: "stale",
                GAP: "gap", SILENT: "silent"}

MICROSECONDS = 1e6


@dataclass(frozen=True)
class SignalLayout:
    """The groups of a message, in order: (group, its entries' names)."""

    groups: tuple[tuple[str, tuple[str, ...]], ...]

    @staticmethod
    def of(groups: Sequence[tuple[str, Sequence[str]]]) -> SignalLayout:
        return SignalLayout(tuple((name, tuple(entries)) for name, entries in groups))

    @property
    def names(self) -> tuple[str, ...]:
        """Every entry's name on the wire, ``<group>.<entry>``, in order."""
        return tuple(f"{group}.{entry}" for group, entries in self.groups for entry in entries)

    @property
    def sizes(self) -> dict[str, int]:
        return {group: len(entries) for group, entries in self.groups}

    @property
    def size(self) -> int:
        return sum(len(entries) for _, entries in self.groups)

    def split(self, values: np.ndarray) -> dict[str, np.ndarray]:
        """The groups' values out of a message's ``values``."""
        out, start = {}, 0
        for group, entries in self.groups:
            out[group] = np.asarray(values[start:start + len(entries)], dtype=float)
            start += len(entries)
        return out


def stamp_us(t: float) -> int:
    """A time [s] as the message's timestamp [us]."""
    return int(round(t * MICROSECONDS))


def stamp_s(timestamp: int) -> float:
    return timestamp / MICROSECONDS


def check_signal(names: Sequence[str], values: Sequence[float], expected: Sequence[str],
                 stamp: float, *, now: float = -math.inf, last_good: float = math.nan,
                 timeout: float = math.inf) -> tuple[int, str]:
    """(status, why) of a received message: its entries' ``names`` and
    ``values`` against the ``expected`` names, its ``stamp`` [s] against
    the receiver's time ``now`` (older, or newer, by more than ``timeout``:
    stale) and the
    stamp of the last good message ``last_good`` (NaN: none; a gap longer
    than ``timeout``). ``(OK, "")`` when it can be used."""
    status, why = check_content(names, values, expected)
    if status != OK:
        return status, why
    return check_stamp(stamp, now=now, last_good=last_good, timeout=timeout)


def check_content(names: Sequence[str], values: Sequence[float],
                  expected: Sequence[str]) -> tuple[int, str]:
    """``check_signal``'s checks of the message alone: its size, names and
    values (once a message, however often its stamp is checked)."""
    if len(values) != len(expected) or len(names) != len(values):
        return WRONG_SIZE, (f"{len(values)} values and {len(names)} names, expected "
                            f"{len(expected)}")
    if names is not expected and tuple(names) != tuple(expected):
        i = next(i for i, (a, b) in enumerate(zip(names, expected, strict=True)) if a != b)
        return WRONG_NAMES, f"entry {i} is {names[i]!r}, expected {expected[i]!r}"
    v = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(v)):
        i = int(np.flatnonzero(~np.isfinite(v))[0])
        return NOT_FINITE, f"{names[i]} is {v[i]}"
    return OK, ""


def check_stamp(stamp: float, *, now: float = -math.inf, last_good: float = math.nan,
                timeout: float = math.inf) -> tuple[int, str]:
    """``check_signal``'s checks of the stamp [s]: stale, ahead, a gap."""
    if now - stamp > timeout:
        return STALE, f"its stamp {stamp:.3f} s is {now - stamp:.3f} s old (timeout {timeout:g} s)"
    if stamp - now > timeout:  # a clock of its own, or a stamp made up
        return STALE, (f"its stamp {stamp:.3f} s is {stamp - now:.3f} s ahead of {now:.3f} s "
                       f"(timeout {timeout:g} s)")
    if math.isfinite(last_good) and stamp - last_good > timeout:
        return GAP, (f"{stamp - last_good:.3f} s since the last good message at "
                     f"{last_good:.3f} s (timeout {timeout:g} s)")
    return OK, ""


def safe_command(damping: np.ndarray, velocities: np.ndarray) -> np.ndarray:
    """The fault command: joint damping, tau = -D qdot, on the last good
    encoder velocities (zero where they are not finite)."""
    qdot = np.where(np.isfinite(velocities), velocities, 0.0)
    return -np.asarray(damping, dtype=float) * qdot
