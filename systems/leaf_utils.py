"""Small helpers shared by the stages' LeafSystems."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import CacheEntry, LeafSystem, ValueProducer


def all_finite(*arrays) -> bool:
    """True when every entry of every array is finite (the stages' input guard:
    a stage fed NaN or inf outputs a safe value and raises its ``fault``).

    A sum is finite exactly when its terms are (inf - inf is NaN), short of
    overflow at 1e308, far beyond any physical signal here; one reduction per
    array is much cheaper than elementwise tests on these tiny arrays."""
    return math.isfinite(sum(float(np.sum(a)) for a in arrays))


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
