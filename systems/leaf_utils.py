"""Small helpers shared by the stages' LeafSystems."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import CacheEntry, LeafSystem, OutputPort, ValueProducer


def all_finite(*arrays) -> bool:
    """True when every entry of every array is finite (the stages' input guard:
    a stage fed NaN or inf outputs a safe value and raises its ``fault``).

    A sum of squares is finite exactly when every entry is, short of overflow
    at |x| > 1e154, far beyond any physical signal here; one dot product per
    array is the cheapest test on these tiny arrays."""
    for a in arrays:
        v = a.ravel()
        if not math.isfinite(v.dot(v)):
            return False
    return True


def declare_cached(
    system: LeafSystem,
    description: str,
    model_value: Any,
    calc: Callable[[Any], Any],
    prerequisites: set,
) -> CacheEntry:
    """A cache entry holding the Python object ``calc(context)``, recomputed
    only when one of ``prerequisites`` changes. Several output ports can then
    share one computation per tick."""

    def fill(context, value) -> None:
        value.set_value(calc(context))

    return system.DeclareCacheEntry(
        description=description,
        value_producer=ValueProducer(allocate=AbstractValue.Make(model_value).Clone,
                                     calc=fill),
        prerequisites_of_calc=prerequisites,
    )


def declare_cached_output(system: LeafSystem, name: str, size: int, cache: CacheEntry,
                          pick: Callable[[Any], Any]) -> OutputPort:
    """A vector output port ``pick(value)`` of a ``declare_cached`` entry's
    value: several ports share the entry's one computation per tick and are
    recomputed only with it."""

    def calc(context, output) -> None:
        output.SetFromVector(pick(cache.Eval(context)))

    return system.DeclareVectorOutputPort(name, size, calc,
                                          prerequisites_of_calc={cache.ticket()})


@dataclass(frozen=True)
class ActiveSet:
    """An ``active_contacts`` input (1.0 active, 0.0 inactive per point),
    digested once per change of the input rather than every tick."""

    index: np.ndarray | None  # the active points; None when all or none are
    finite: bool  # the input was finite
    any_active: bool

    @staticmethod
    def of(active_in: np.ndarray) -> ActiveSet:
        finite = all_finite(active_in)
        active = active_in > 0.5
        any_active = bool(active.any())
        if not finite or not any_active or active.all():
            return ActiveSet(None, finite, any_active)
        return ActiveSet(np.flatnonzero(active), finite, True)
