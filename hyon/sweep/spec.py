"""The sweep spec: its schema, and the runs it describes.

A sweep spec (``*.sweep.yaml``, see docs/sweeps.md) names a scenario file and
a list of axes; every combination of axis values is one run, whose overrides
are layered over the scenario exactly like ``--scenario-text``. With a
``search`` section, every combination instead bisects one more value (e.g.
the push impulse) for the largest one the robot recovers from.
"""


import copy
import dataclasses as dc
import hashlib
import itertools
import json
import math
import re
import string
from pathlib import Path

import yaml

from hyon.scenario.errors import ScenarioError, choices
from hyon.scenario.limits import MAX_DURATION_S
from hyon.scenario.loading import absolutize_paths
from hyon.scenario.schema import Scenario
from hyon.scenario.yaml_schema import finite, merge, parse_yaml, ranged
from hyon.sweep.expressions import evaluate

MAX_RUNS = 100_000  # a grid larger than this is surely a mistake
MAX_AXIS_VALUES = 10_000
VALIDATED_POINTS = 24  # grid points loaded (not run) before a sweep starts
NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


@dc.dataclass
class Linspace:
    """``num`` evenly spaced values from ``start`` to ``stop``, both included."""

    start: float = finite(0.0)
    stop: float = finite(1.0)
    num: int = ranged(2, 1, MAX_AXIS_VALUES)


@dc.dataclass
class Arange:
    """``start, start + step, ...`` up to ``stop`` (included if hit)."""

    start: float = finite(0.0)
    stop: float = finite(1.0)
    step: float = ranged(1.0, 0.0, math.inf, low_open=True, high_open=True)


@dc.dataclass
class Uniform:
    """``count`` values drawn uniformly in [low, high) from the sweep's seed."""

    low: float = finite(0.0)
    high: float = finite(1.0)
    count: int = ranged(1, 1, MAX_AXIS_VALUES)


@dc.dataclass
class Axis:
    """One named dimension of the grid: a list of values or a generator."""

    name: str = ""
    values: list[float | str] | None = finite(None)
    linspace: Linspace | None = None
    arange: Arange | None = None
    uniform: Uniform | None = None
    # Optional scenario key (dotted mapping path, e.g. controller.balancer.kd)
    # set to the value; the value is also a ``${name}`` for the template.
    key: str = ""


@dc.dataclass
class Search:
    """Bisection, per grid point, for the largest value that is recovered
    (the run does not fall and, with ``max_foot_lift``, every contact body
    stays within it of the ground), between ``lo`` (assumed recovered,
    checked if no probe above it is) and ``hi`` (probed first), to
    ``tolerance``."""

    name: str = ""
    lo: float = finite(0.0)
    hi: float = finite(0.0)
    # Required (> 0).
    tolerance: float = ranged(0.0, 0.0, math.inf, low_open=True, high_open=True)
    key: str = ""
    # [m] The largest lift of a contact body's lowest point above the ground
    # a recovery allows (the report's contact_bodies.*.max_lift_m); empty:
    # not falling is enough.
    max_foot_lift: float | None = ranged(None, 0.0, math.inf, high_open=True, unit="m")


@dc.dataclass
class SweepSpec:
    # The scenario file the runs override (relative to the spec).
    scenario: str = ""
    # Seed of the uniform generators, and every run's ``random_seed``
    # (unless an axis or the template sets it).
    seed: int = ranged(0, 0, 2 ** 31, high_open=True)
    # Simulated seconds of every run (unless an axis or the template sets it).
    duration: float | None = ranged(None, 0.0, MAX_DURATION_S, low_open=True, unit="s")
    axes: list[Axis] = dc.field(default_factory=list)
    search: Search | None = None
    # Values computed from the axes' values, in order: name -> a number or an
    # arithmetic expression of the names before it.
    derived: dict[str, float | str] = finite(factory=dict)
    # A scenario layer in YAML with ``${name}`` placeholders.
    template: str = ""


@dc.dataclass
class Task:
    """One simulation: the scenario file and the YAML layered over it."""

    key: str
    values: dict[str, float | str]  # axis (and searched) values, for the table
    scenario: str  # absolute path
    overrides: str  # YAML text
    where: str  # how errors name this run


@dc.dataclass
class Sweep:
    """A loaded, validated sweep spec."""

    spec: SweepSpec
    path: Path
    scenario_path: Path
    axis_values: list[list[float | str]]
    # The runs made so far, by their values: the checks before a sweep and the
    # sweep itself ask for the same runs.
    _tasks: dict[tuple, Task] = dc.field(default_factory=dict, repr=False, compare=False)

    @property
    def axis_names(self) -> list[str]:
        return [a.name for a in self.spec.axes]

    @property
    def value_names(self) -> list[str]:
        return self.axis_names + ([self.spec.search.name] if self.spec.search else [])

    def grid(self) -> list[dict[str, float | str]]:
        """Every combination of the axes' values, first axis slowest."""
        names = self.axis_names
        return [dict(zip(names, combo, strict=True))
                for combo in itertools.product(*self.axis_values)]

    def task(self, values: dict[str, float | str]) -> Task:
        """The run for these axis (and searched) values."""
        memo = tuple((k, type(v), v) for k, v in values.items())  # 0 and 0.0 apart
        made = self._tasks.get(memo)
        if made is not None:
            return made
        where = f"{self.path} run {describe(values)}"
        layer = self._layer(values, where)
        digest = hashlib.sha256(json.dumps(
            {"scenario": self.spec.scenario, "overrides": layer}, sort_keys=True,
            allow_nan=True, default=repr).encode()).hexdigest()[:16]
        # Paths in the template are relative to the spec (after hashing, so the
        # key does not depend on where the files are).
        layer = absolutize_paths(copy.deepcopy(layer), self.path.parent)
        overrides = yaml.safe_dump(layer, default_flow_style=True, sort_keys=True,
                                   width=10 ** 6).strip()
        task = Task(digest, dict(values), str(self.scenario_path), overrides, where)
        self._tasks[memo] = task
        return task

    def _layer(self, values: dict[str, float | str], where: str) -> dict:
        names = dict(values)
        for name, expression in self.spec.derived.items():
            names[name] = evaluate(expression, names, f"{where}: key 'derived.{name}'")
        layer: dict = {}
        if self.spec.duration is not None:
            layer["duration"] = self.spec.duration
        if "random_seed" in {f.name for f in dc.fields(Scenario)}:
            layer["random_seed"] = self.spec.seed
        if self.spec.template:
            try:
                text = string.Template(self.spec.template).substitute(
                    {k: yaml_scalar(v) for k, v in names.items()})
            except (KeyError, ValueError) as e:
                raise ScenarioError(f"{self.path}: key 'template': bad placeholder {e}; "
                                    f"valid names: {choices(names)}") from None
            data = parse_yaml(text, f"{self.path}: key 'template' (for {describe(values)})")
            if data is None:
                data = {}
            if not isinstance(data, dict):
                raise ScenarioError(f"{self.path}: key 'template' must be a YAML mapping "
                                    "of scenario keys")
            merge(layer, data)
        keyed = [(a.key, a.name) for a in self.spec.axes if a.key]
        if self.spec.search and self.spec.search.key:
            keyed.append((self.spec.search.key, self.spec.search.name))
        for key, name in keyed:
            value = values[name]
            if isinstance(value, str):
                value = parse_yaml(value, f"{self.path}: value {value!r} of axis '{name}'")
            set_path(layer, key, value, f"{self.path}: key path {key!r} of '{name}'")
        if layer.pop("base_scenario", None):  # would be dropped: a layer has no base
            raise ScenarioError(f"{self.path}: key 'base_scenario' cannot be set by a sweep's "
                                "template or axes; set it in the scenario file the sweep names")
        return layer


def describe(values: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in values.items()) or "(single run)"


def set_path(layer: dict, key: str, value, where: str) -> None:
    node = layer
    parts = key.split(".")
    for part in parts[:-1]:
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise ScenarioError(f"{where}: '{part}' is not a mapping in the template")
        node = child
    node[parts[-1]] = value


def yaml_scalar(value: float | str) -> str:
    """A value as YAML text: numbers as YAML numbers, strings verbatim."""
    if isinstance(value, str):
        return value
    if math.isnan(value):
        return ".nan"
    if math.isinf(value):
        return ".inf" if value > 0 else "-.inf"
    if value == int(value) and abs(value) < 1e15:
        return str(int(value))
    text = repr(float(value))
    mantissa, e, exponent = text.partition("e")
    if e and "." not in mantissa:
        text = f"{mantissa}.0e{exponent}"  # YAML 1.1 floats need the dot
    return text


