"""Small helpers shared by the stages' LeafSystems."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import (
    CacheEntry,
    Diagram,
    DiagramBuilder,
    EventStatus,
    LeafSystem,
    OutputPort,
    ValueProducer,
)
from pydrake.systems.primitives import Demultiplexer, ZeroOrderHold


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


def check_robot_only(plant, model_instance) -> None:
    """A stage that sets its plant's whole state from the robot's own [q; v]
    and indexes joints by their plant-wide starts needs a plant holding the
    robot alone (the controller's own model is one)."""
    if (plant.num_positions() != plant.num_positions(model_instance)
            or plant.num_velocities() != plant.num_velocities(model_instance)):
        raise ValueError("the controller's plant must hold the robot's model instance "
                         "alone (it moves nothing else)")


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


class Digest:
    """A cache entry holding ``calc(*values)``, the values being those of
    ``ports`` (input ports of ``system``): a digest of inputs that change
    rarely (the support phase's). It is recomputed only when one of them
    changes value: Drake marks an input changed whenever its source's state
    is written, even to the same values (a source with an update at every
    tick), and then the digest, the same object, is kept. ``Eval(context)``
    is the digest."""

    def __init__(self, system: LeafSystem, description: str, model_value: Any,
                 ports: list, calc: Callable[..., Any]):
        def fill(context, value) -> None:
            values = [port.Eval(context) for port in ports]
            key = tuple(v.tobytes() for v in values)
            if value.get_value()[0] != key:
                value.set_value((key, calc(*values)))

        self._entry = system.DeclareCacheEntry(
            description=description,
            value_producer=ValueProducer(
                allocate=AbstractValue.Make((None, model_value)).Clone, calc=fill),
            prerequisites_of_calc={port.ticket() for port in ports})

    def Eval(self, context) -> Any:  # noqa: N802 (as Drake's)
        return self._entry.Eval(context)[1]


def declare_signals_output(system: LeafSystem, size: int,
                           calc: Callable[[Any], np.ndarray]) -> OutputPort:
    """The law's one output ``signals`` (its named outputs concatenated, see
    ``SplitStage``), ``calc(context)``, recomputed only when an input or a
    parameter changes (not whenever time advances)."""

    def fill(context, output) -> None:
        output.SetFromVector(calc(context))

    return system.DeclareVectorOutputPort(
        "signals", size, fill,
        prerequisites_of_calc={system.all_input_ports_ticket(),
                               system.all_parameters_ticket()})


# The period of an event meant to happen once: longer than any simulation.
ONE_SHOT_PERIOD = 1.0e12  # [s]


def next_sample(t: float, period: float) -> tuple[int, float]:
    """(k, t_k): the first sample t_k = k period at or after t, as Drake
    times a periodic event of that period."""
    k = max(0, math.ceil(t / period))
    while k > 0 and (k - 1) * period >= t:  # ceil's rounding, either way
        k -= 1
    while k * period < t:
        k += 1
    return k, k * period


def declare_events_at(system: LeafSystem, times, update: Callable[[Any, float], Any],
                      period: float) -> None:
    """For each change at one of ``times`` (after 0; initialisation covers
    the start), ``update(state, t_k)`` with the values for t_k, the first
    instant at or after it at which the readers sample (every ``period``:
    the plant's steps, the control ticks), in an unrestricted update half a
    period before t_k. At t_k itself, Drake would apply it together with the
    plant's own (unrestricted) step, which would then read the old value.
    With no ``period`` (a continuous reader), at the change itself."""
    if period <= 0.0:
        for t in times:
            if 0.0 < t < math.inf:
                system.DeclarePeriodicUnrestrictedUpdateEvent(
                    ONE_SHOT_PERIOD, t, lambda context, state: update(state, context.get_time()))
        return
    for k in sorted({next_sample(t, period)[0] for t in times if 0.0 < t < math.inf}):
        def handler(context, state, t_k=k * period) -> None:
            update(state, t_k)
        system.DeclarePeriodicUnrestrictedUpdateEvent(ONE_SHOT_PERIOD, (k - 0.5) * period,
                                                      handler)


def declare_ramp_ticks(system: LeafSystem, windows: list[tuple[float, float]],
                       update: Callable[[Any, Any, float], EventStatus],
                       period: float) -> None:
    """While a ramp runs, the values of each tick set one tick ahead: at
    every tick t_k (every ``period`` from 0), a discrete update
    ``update(context, discrete_values, t_{k+1})`` when t_{k+1} lies in one
    of the (start, end) ``windows``, nothing otherwise; no event at all
    without windows. At t_k, Drake runs the publishes, then the
    unrestricted updates, then computes every discrete update from the
    state as it is then; so each reader at t_k (a log, the region clamp,
    the allocator, the torque servo's loop) still reads the values of t_k,
    and the simulator stops at the ticks only. A discrete update marks its
    system's outputs changed even when it does nothing: readers digest them
    with ``Digest``, which compares the values."""
    if not windows:
        return

    def handler(context, discrete_values) -> EventStatus:
        t_next = (round(context.get_time() / period) + 1) * period
        if not any(start <= t_next <= end for start, end in windows):
            return EventStatus.DidNothing()
        return update(context, discrete_values, t_next)

    system.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, handler)


class SplitStage(Diagram):
    """A stage: its law, a LeafSystem computing everything in one call per
    tick into its one output ``signals``, and a C++ Demultiplexer handing the
    pieces to the stage's named output ports (``outputs``: name -> size, in
    the order of ``signals``). The law's inputs are the stage's inputs, by
    name; reading any output, or several, costs one call into Python.
    ``held``: law input -> (one of ``outputs``, period): that output fed back
    into that input through a C++ ZeroOrderHold at the period, inside the
    stage, so the law reads its own value of the last tick (the hold's state,
    in the Context) without an update event of its own."""

    def __init__(self, name: str, law: LeafSystem, outputs: dict[str, int],
                 held: dict[str, tuple[str, float]] | None = None):
        super().__init__()
        builder = DiagramBuilder()
        builder.AddNamedSystem(name, law)
        split = builder.AddNamedSystem(f"{name}_outputs", Demultiplexer(list(outputs.values())))
        builder.Connect(law.GetOutputPort("signals"), split.get_input_port())
        held = held or {}
        for input_name, (output, period) in held.items():
            hold = builder.AddNamedSystem(f"{name}_{input_name}",
                                          ZeroOrderHold(period, outputs[output]))
            builder.Connect(split.get_output_port(list(outputs).index(output)),
                            hold.get_input_port())
            builder.Connect(hold.get_output_port(), law.GetInputPort(input_name))
        for i in range(law.num_input_ports()):
            port = law.get_input_port(i)
            if port.get_name() not in held:
                builder.ExportInput(port, port.get_name())
        for i, output in enumerate(outputs):
            builder.ExportOutput(split.get_output_port(i), output)
        builder.BuildInto(self)
        self.law = law
        self.output_sizes = dict(outputs)

    def law_context(self, context):
        """The law's (mutable) context within this stage's ``context``."""
        return self.GetMutableSubsystemContext(self.law, context)


class GainStage(SplitStage):
    """A SplitStage whose law keeps its gains [kp, kd] as a numeric parameter
    (``law.gains_index``) of its Context, so they can be retuned live."""

    def get_gains(self, context) -> np.ndarray:
        law_context = self.GetSubsystemContext(self.law, context)
        return law_context.get_numeric_parameter(self.law.gains_index).value().copy()

    def set_gains(self, context, kp: float, kd: float) -> None:
        self.law_context(context).get_mutable_numeric_parameter(
            self.law.gains_index).SetFromVector([kp, kd])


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
