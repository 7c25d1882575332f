"""Sweeps: a grid of scenario overrides run as independent simulations.

A sweep spec (``*.sweep.yaml``, see docs/sweeps.md) names a scenario file and
a list of axes; every combination of axis values is one run, whose overrides
are layered over the scenario exactly like ``--scenario-text``. With a
``search`` section, every combination instead bisects one more value (e.g.
the push impulse) for the largest one the robot recovers from; each probe is
still an independent simulation.

Runs go to a pool of ``spawn``-ed processes on this machine (pydrake is not
fork-safe once imported), or to a Dask distributed cluster. Every finished run
is written at once, atomically, to ``results.csv`` and ``results.json``; each
row is keyed by a hash of its overrides, so running the sweep again resumes
it instead of recomputing.
"""

import ast
import concurrent.futures as cf
import contextlib
import copy
import csv
import dataclasses as dc
import hashlib
import io
import itertools
import json
import math
import multiprocessing
import os
import re
import string
import sys
import time
import types
import typing
from collections.abc import Callable, Generator, Iterable
from pathlib import Path

import yaml
from pydrake.common.yaml import yaml_load_typed

from hyon.errors import ScenarioError, choices
from hyon.loading import schema_fields
from hyon.report import write_atomically, write_json
from hyon.scenario import Scenario

MAX_RUNS = 100_000  # a grid larger than this is surely a mistake
MAX_AXIS_VALUES = 10_000
MAX_EXPRESSION_CHARS = 500
VALIDATED_POINTS = 24  # grid points loaded (not run) before a sweep starts
RESULT_FIELDS = ("fell", "fall_time_s", "max_com_horizontal_error_m",
                 "final_com_horizontal_error_m", "min_com_height_m", "sim_time_s",
                 "wall_time_s", "error")
# Report fields that depend on the machine (left out when comparing tables).
TIMING_FIELDS = ("wall_time_s",)
PROCESS_DIED = "the simulation process died"
PROCESS_RETRIES = 2
CONNECT_TIMEOUT = "20s"  # to a Dask scheduler


# --------------------------------------------------------------------------- spec


@dc.dataclass
class Linspace:
    """``num`` evenly spaced values from ``start`` to ``stop``, both included."""

    start: float = 0.0
    stop: float = 1.0
    num: int = 2


@dc.dataclass
class Arange:
    """``start, start + step, ...`` up to ``stop`` (included if hit)."""

    start: float = 0.0
    stop: float = 1.0
    step: float = 1.0


@dc.dataclass
class Uniform:
    """``count`` values drawn uniformly in [low, high) from the sweep's seed."""

    low: float = 0.0
    high: float = 1.0
    count: int = 1


@dc.dataclass
class Axis:
    """One named dimension of the grid: a list of values or a generator."""

    name: str = ""
    values: list[float | str] | None = None
    linspace: Linspace | None = None
    arange: Arange | None = None
    uniform: Uniform | None = None
    # Optional scenario key (dotted mapping path, e.g. controller.balancer.kd)
    # set to the value; the value is also a ``${name}`` for the template.
    key: str = ""


@dc.dataclass
class Search:
    """Bisection, per grid point, for the largest value that is recovered
    (the run does not fall), between ``lo`` (assumed recovered, checked if
    no probe above it is) and ``hi`` (probed first), to ``tolerance``."""

    name: str = ""
    lo: float = 0.0
    hi: float = 0.0
    tolerance: float = 0.0
    key: str = ""


@dc.dataclass
class SweepSpec:
    # The scenario file the runs override (relative to the spec).
    scenario: str = ""
    # Seed of the uniform generators, and every run's ``random_seed``
    # (unless an axis or the template sets it).
    seed: int = 0
    # Simulated seconds of every run (unless an axis or the template sets it).
    duration: float | None = None
    axes: list[Axis] = dc.field(default_factory=list)
    search: Search | None = None
    # Values computed from the axes' values, in order: name -> a number or an
    # arithmetic expression of the names before it.
    derived: dict[str, float | str] = dc.field(default_factory=dict)
    # A scenario layer in YAML with ``${name}`` placeholders.
    template: str = ""


_SCALARS = {float: "a number", int: "an integer", str: "a string"}
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


def _is_number(node) -> bool:
    return isinstance(node, int | float) and not isinstance(node, bool)


def _check_spec_node(node, schema, key: str, where: str) -> None:
    """Raises ScenarioError for the first node that does not fit the schema."""
    label = key or "(top level)"
    origin, args = typing.get_origin(schema), typing.get_args(schema)
    if origin in (typing.Union, types.UnionType):
        options = [a for a in args if a is not type(None)]
        if node is None and len(options) < len(args):
            return
        if len(options) == 1:
            return _check_spec_node(node, options[0], key, where)
        if not any(_fits_scalar(node, a) for a in options):
            raise ScenarioError(f"{where}: key '{label}' must be "
                                f"{' or '.join(_SCALARS[a] for a in options)}, got {node!r}")
        return
    if origin is list:
        if not isinstance(node, list):
            raise ScenarioError(f"{where}: key '{label}' must be a list")
        for i, item in enumerate(node):
            _check_spec_node(item, args[0], f"{key}[{i}]", where)
        return
    if origin is dict:
        if not isinstance(node, dict):
            raise ScenarioError(f"{where}: key '{label}' must be a mapping")
        for k, item in node.items():
            _check_spec_node(k, args[0], f"{key} (a name)", where)
            _check_spec_node(item, args[1], f"{key}.{k}", where)
        return
    if dc.is_dataclass(schema):
        fields = schema_fields(schema)
        if not isinstance(node, dict):
            raise ScenarioError(f"{where}: key '{label}' must be a mapping with keys: "
                                f"{choices(fields)}")
        for k, item in node.items():
            path = f"{key}.{k}" if key else str(k)
            if k not in fields:
                raise ScenarioError(f"{where}: unknown key '{path}'; valid keys"
                                    f"{' of ' + repr(key) if key else ''}: {choices(fields)}")
            _check_spec_node(item, fields[k], path, where)
        return
    if not _fits_scalar(node, schema):
        raise ScenarioError(f"{where}: key '{label}' must be {_SCALARS[schema]}, got {node!r}")


def _fits_scalar(node, schema) -> bool:
    if schema is float:
        return _is_number(node)
    if schema is int:
        return isinstance(node, int) and not isinstance(node, bool)
    if schema is str:
        return isinstance(node, str)
    return False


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
        from hyon.loading import _absolutize_paths

        where = f"{self.path} run {_describe(values)}"
        layer = self._layer(values, where)
        digest = hashlib.sha256(json.dumps(
            {"scenario": self.spec.scenario, "overrides": layer}, sort_keys=True,
            allow_nan=True, default=repr).encode()).hexdigest()[:16]
        # Paths in the template are relative to the spec (after hashing, so the
        # key does not depend on where the files are).
        layer = _absolutize_paths(copy.deepcopy(layer), self.path.parent)
        overrides = yaml.safe_dump(layer, default_flow_style=True, sort_keys=True,
                                   width=10 ** 6).strip()
        return Task(digest, dict(values), str(self.scenario_path), overrides, where)

    def _layer(self, values: dict[str, float | str], where: str) -> dict:
        names = dict(values)
        for name, expression in self.spec.derived.items():
            names[name] = _evaluate(expression, names, f"{where}: key 'derived.{name}'")
        layer: dict = {}
        if self.spec.duration is not None:
            layer["duration"] = self.spec.duration
        if "random_seed" in {f.name for f in dc.fields(Scenario)}:
            layer["random_seed"] = self.spec.seed
        if self.spec.template:
            try:
                text = string.Template(self.spec.template).substitute(
                    {k: _yaml_scalar(v) for k, v in names.items()})
            except (KeyError, ValueError) as e:
                raise ScenarioError(f"{self.path}: key 'template': bad placeholder {e}; "
                                    f"valid names: {choices(names)}") from None
            data = _safe_load(text, f"{self.path}: key 'template' (for {_describe(values)})")
            if data is None:
                data = {}
            if not isinstance(data, dict):
                raise ScenarioError(f"{self.path}: key 'template' must be a YAML mapping "
                                    "of scenario keys")
            _merge(layer, data)
        keyed = [(a.key, a.name) for a in self.spec.axes if a.key]
        if self.spec.search and self.spec.search.key:
            keyed.append((self.spec.search.key, self.spec.search.name))
        for key, name in keyed:
            value = values[name]
            if isinstance(value, str):
                value = _safe_load(value, f"{self.path}: value {value!r} of axis '{name}'")
            _set_path(layer, key, value, f"{self.path}: key path {key!r} of '{name}'")
        layer.pop("base_scenario", None)
        return layer


def _describe(values: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in values.items()) or "(single run)"


def _safe_load(text: str, where: str):
    from hyon import loading

    try:
        # as scenario files are read (YAML 1.2 numbers: 1e-3 is a number)
        return yaml.load(text, Loader=getattr(loading, "_Yaml12Loader", yaml.SafeLoader))  # noqa: S506
    except yaml.YAMLError as e:
        problem = getattr(e, "problem", None) or "malformed YAML"
        raise ScenarioError(f"{where}: invalid YAML: {problem}") from None
    except (ValueError, OverflowError, RecursionError) as e:  # e.g. an escape out of range
        raise ScenarioError(f"{where}: invalid YAML: {type(e).__name__}: {e}") from None


def _merge(base: dict, top: dict) -> None:
    """Mappings merge key by key; anything else (lists too) is replaced."""
    for k, v in top.items():
        if isinstance(v, dict) and isinstance(base.get(k), dict):
            _merge(base[k], v)
        else:
            base[k] = v


def _set_path(layer: dict, key: str, value, where: str) -> None:
    node = layer
    parts = key.split(".")
    for part in parts[:-1]:
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise ScenarioError(f"{where}: '{part}' is not a mapping in the template")
        node = child
    node[parts[-1]] = value


def _yaml_scalar(value: float | str) -> str:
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


# ------------------------------------------------------------------ expressions

_FUNCTIONS: dict[str, Callable[..., float]] = {
    "sin": math.sin, "cos": math.cos, "tan": math.tan, "atan2": math.atan2,
    "radians": math.radians, "degrees": math.degrees, "sqrt": math.sqrt,
    "hypot": math.hypot, "abs": abs, "min": min, "max": max, "exp": math.exp,
    "log": math.log,
}
_CONSTANTS = {"pi": math.pi}
_BINARY = {ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b,
           ast.Mult: lambda a, b: a * b, ast.Div: lambda a, b: a / b,
           ast.Pow: lambda a, b: a ** b, ast.Mod: lambda a, b: a % b}


def _parse_expression(text: str, where: str) -> ast.expr:
    if len(text) > MAX_EXPRESSION_CHARS:
        raise ScenarioError(f"{where}: expression longer than {MAX_EXPRESSION_CHARS} "
                            "characters")
    try:
        return ast.parse(text.strip(), mode="eval").body
    except (SyntaxError, ValueError, RecursionError, MemoryError):
        raise ScenarioError(f"{where}: not an arithmetic expression: {text!r}") from None


def _check_expression(node: ast.expr, known: Iterable[str], where: str) -> None:
    """Only numbers, known names, + - * / ** %, and the functions above."""
    known = set(known) | set(_CONSTANTS)
    for sub in ast.walk(node):
        if isinstance(sub, ast.Name):
            if sub.id not in known and sub.id not in _FUNCTIONS:
                raise ScenarioError(f"{where}: unknown name {sub.id!r}; valid names: "
                                    f"{choices(known)}")
        elif isinstance(sub, ast.Call):
            if not isinstance(sub.func, ast.Name) or sub.func.id not in _FUNCTIONS \
                    or sub.keywords:
                raise ScenarioError(f"{where}: only these functions may be called: "
                                    f"{choices(_FUNCTIONS)}")
        elif isinstance(sub, ast.Constant):
            if not _is_number(sub.value):
                raise ScenarioError(f"{where}: only numbers may appear, got {sub.value!r}")
        elif isinstance(sub, ast.BinOp):
            if type(sub.op) not in _BINARY:
                raise ScenarioError(f"{where}: operators: + - * / ** %")
        elif isinstance(sub, ast.UnaryOp):
            if not isinstance(sub.op, ast.UAdd | ast.USub):
                raise ScenarioError(f"{where}: operators: + - * / ** %")
        elif not isinstance(sub, ast.operator | ast.unaryop | ast.expr_context):
            raise ScenarioError(f"{where}: not an arithmetic expression "
                                f"({type(sub).__name__})")


def _evaluate(text: float | str, names: dict[str, float | str], where: str) -> float:
    if not isinstance(text, str):
        return float(text)
    node = _parse_expression(text, where)
    _check_expression(node, names, where)

    def value(n: ast.expr) -> float:
        if isinstance(n, ast.Constant):
            return float(n.value)
        if isinstance(n, ast.Name):
            v = names.get(n.id, _CONSTANTS.get(n.id))
            if not _is_number(v):
                raise ScenarioError(f"{where}: {n.id!r} is not a number ({v!r})")
            return float(v)
        if isinstance(n, ast.UnaryOp):
            return -value(n.operand) if isinstance(n.op, ast.USub) else value(n.operand)
        if isinstance(n, ast.BinOp):
            return float(_BINARY[type(n.op)](value(n.left), value(n.right)))
        if isinstance(n, ast.Call):
            return float(_FUNCTIONS[n.func.id](*[value(a) for a in n.args]))
        raise ScenarioError(f"{where}: not an arithmetic expression")

    try:
        result = value(node)
    except ScenarioError:
        raise
    except (ArithmeticError, ValueError, TypeError, RecursionError) as e:
        raise ScenarioError(f"{where}: cannot evaluate {text!r}: {e}") from None
    if isinstance(result, complex):
        raise ScenarioError(f"{where}: {text!r} is not a real number")
    return result


# ---------------------------------------------------------------------- loading


def load_sweep(filename: str | Path) -> Sweep:
    """The sweep spec in ``filename``, validated (every grid point's scenario
    too). Raises ScenarioError on any bad input."""
    path = Path(filename)
    where = str(path)
    if not path.is_file():
        raise ScenarioError(f"{path}: no such sweep file")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(f"{where}: cannot read: {e}") from None
    data = _safe_load(text, where)
    if data is None:
        data = {}
    _check_spec_node(data, SweepSpec, "", where)
    try:
        spec = yaml_load_typed(schema=SweepSpec, data=yaml.safe_dump(data, sort_keys=False))
    except Exception as e:  # the schema check above should leave nothing here
        raise ScenarioError(f"{where}: {' '.join(str(e).split())}") from None
    sweep = _validate(spec, path)
    return sweep


def _require(ok: bool, where: str, key: str, message: str) -> None:
    if not ok:
        raise ScenarioError(f"{where}: key '{key}' {message}")


def _validate(spec: SweepSpec, path: Path) -> Sweep:
    from hyon.loading import load_scenario

    where = str(path)
    _require(bool(spec.scenario), where, "scenario", "is required (a scenario file)")
    scenario_path = (path.parent / spec.scenario).resolve()
    _require(scenario_path.is_file(), where, "scenario", f"no such file {scenario_path}")
    _require(0 <= spec.seed < 2 ** 31, where, "seed", f"must be in [0, 2^31), got {spec.seed}")
    if spec.duration is not None:
        _require(math.isfinite(spec.duration) and spec.duration > 0.0, where, "duration",
                 f"must be a positive number of seconds, got {spec.duration}")
    names: list[str] = []

    def name_ok(name: str, key: str) -> None:
        _require(bool(_NAME.match(name)), where, key,
                 f"must be a name (letters, digits, _), got {name!r}")
        _require(name not in names and name not in _FUNCTIONS and name not in _CONSTANTS,
                 where, key, f"{name!r} is used twice (or is a function name)")
        names.append(name)

    values: list[list[float | str]] = []
    for i, axis in enumerate(spec.axes):
        key = f"axes[{i}]"
        name_ok(axis.name, f"{key}.name")
        given = [g for g in ("values", "linspace", "arange", "uniform")
                 if getattr(axis, g) is not None]
        _require(len(given) == 1, where, key,
                 "needs exactly one of: arange, linspace, uniform, values")
        values.append(_axis_values(axis, spec.seed + i, where, key))
        if axis.key:
            _check_key_path(axis.key, where, f"{key}.key")
    total = math.prod(len(v) for v in values)
    _require(total <= MAX_RUNS, where, "axes", f"make {total} runs; at most {MAX_RUNS}")
    s = spec.search
    if s is not None:
        name_ok(s.name, "search.name")
        for attr in ("lo", "hi", "tolerance"):
            _require(math.isfinite(getattr(s, attr)), where, f"search.{attr}",
                     "must be a finite number")
        _require(s.lo < s.hi, where, "search", f"needs lo < hi, got {s.lo} and {s.hi}")
        _require(s.tolerance > 0.0 and (s.hi - s.lo) / s.tolerance < 2.0 ** 30, where,
                 "search.tolerance", f"must be positive and > (hi - lo) / 2^30, got "
                 f"{s.tolerance}")
        if s.key:
            _check_key_path(s.key, where, "search.key")
    uses: dict[str, set[str]] = {}  # derived name -> the names its expression uses
    for name, expression in spec.derived.items():
        key = f"derived.{name}"
        name_ok(name, key)
        if not isinstance(expression, str):
            _require(math.isfinite(expression), where, key, "must be a finite number")
            uses[name] = set()
            continue
        node = _parse_expression(expression, f"{where}: key '{key}'")
        _check_expression(node, names[:-1], f"{where}: key '{key}'")
        uses[name] = {n.id for n in ast.walk(node) if isinstance(n, ast.Name)}
    placeholders: set[str] = set()
    if spec.template:
        try:
            placeholders = {m.group("named") or m.group("braced")
                            for m in string.Template.pattern.finditer(spec.template)
                            if m.group("invalid") is None}
        except (ValueError, TypeError):
            placeholders = set()
        unknown = sorted(p for p in placeholders if p and p not in names)
        _require(not unknown, where, "template",
                 f"uses unknown placeholder ${{{unknown[0] if unknown else ''}}}; "
                 f"valid names: {choices(names)}")
    # Every axis must change the runs, or its rows would be one simulation.
    used = set(placeholders)
    for name in reversed(list(uses)):
        if name in used:
            used |= uses[name]
    for i, axis in enumerate(spec.axes):
        _require(bool(axis.key) or axis.name in used, where, f"axes[{i}]",
                 f"{axis.name!r} changes nothing: give it a key, or use it in the template "
                 "(directly or through a derived value)")
    if s is not None:
        _require(bool(s.key) or s.name in used, where, "search",
                 f"{s.name!r} changes nothing: give it a key, or use it in the template")
    sweep = Sweep(spec, path, scenario_path, values)
    load_scenario(scenario_path)  # the base scenario itself is sound
    for values_ in _validation_points(sweep):
        load_task(sweep.task(values_))
    return sweep


def load_task(task: Task) -> Scenario:
    """The run's scenario; a bad one raises a ScenarioError naming the run."""
    from hyon.loading import load_scenario

    with _naming(task):
        return load_scenario(task.scenario, task.overrides, text_where=task.where)


@contextlib.contextmanager
def _naming(task: Task):
    """Prefixes the run to a ScenarioError that does not name it already."""
    try:
        yield
    except ScenarioError as error:
        if task.where in str(error):
            raise
        raise ScenarioError(f"{task.where}: {error}") from None


def _validation_points(sweep: Sweep) -> list[dict]:
    """Grid points loaded before anything runs, so that a bad value stops the
    sweep at once: every value of every axis at least once (the other axes at
    their first value), the last point, the searched value at lo and hi; at
    most VALIDATED_POINTS of them. (A bad point not among them stops the
    sweep when its run starts.)"""
    names = sweep.axis_names
    first = {n: v[0] for n, v in zip(names, sweep.axis_values, strict=True)}
    last = {n: v[-1] for n, v in zip(names, sweep.axis_values, strict=True)}
    points = [first, last]
    for name, values in zip(names, sweep.axis_values, strict=True):
        points += [{**first, name: v} for v in values[1:VALIDATED_POINTS]]
    s = sweep.spec.search
    if s is not None:
        points = [{**p, s.name: v} for p in points for v in (s.lo, s.hi)]
    unique = {json.dumps(p, sort_keys=True): p for p in points}
    return list(unique.values())[:VALIDATED_POINTS]


def _check_key_path(key: str, where: str, label: str) -> None:
    parts = key.split(".")
    _require(all(_NAME.match(p) for p in parts), where, label,
             f"must be a dotted path of scenario keys (e.g. controller.balancer.kd), "
             f"got {key!r}")
    schema = Scenario
    for i, part in enumerate(parts):
        fields = None
        if dc.is_dataclass(schema):
            fields = schema_fields(schema)
        elif hasattr(schema, "__fields__"):
            fields = {f.name: f.type for f in schema.__fields__}
        if fields is None:
            if typing.get_origin(schema) is dict:  # free names (joint_groups.legs...)
                schema = typing.get_args(schema)[1]
                continue
            _require(False, where, label, f"{'.'.join(parts[:i])!r} has no sub-keys")
        _require(part in fields, where, label,
                 f"unknown scenario key {'.'.join(parts[:i + 1])!r}; valid keys"
                 f"{' of ' + repr('.'.join(parts[:i])) if i else ''}: {choices(fields)}")
        schema = fields[part]


def _axis_values(axis: Axis, seed: int, where: str, key: str) -> list[float | str]:
    if axis.values is not None:
        v = axis.values
        _require(0 < len(v) <= MAX_AXIS_VALUES, where, f"{key}.values",
                 f"must hold 1 to {MAX_AXIS_VALUES} values")
        _require(all(isinstance(x, str) or math.isfinite(x) for x in v), where,
                 f"{key}.values", "must be finite numbers or strings")
        return list(v)
    if axis.linspace is not None:
        g = axis.linspace
        _require(math.isfinite(g.stop - g.start), where, f"{key}.linspace",
                 "needs finite start and stop")
        _require(1 <= g.num <= MAX_AXIS_VALUES, where, f"{key}.linspace.num",
                 f"must be 1 to {MAX_AXIS_VALUES}, got {g.num}")
        if g.num == 1:
            return [g.start]
        return [g.start + (g.stop - g.start) * i / (g.num - 1) for i in range(g.num)]
    if axis.arange is not None:
        g = axis.arange
        ok = all(math.isfinite(x) for x in (g.start, g.stop, g.step))
        _require(ok and g.step > 0.0 and g.stop >= g.start, where, f"{key}.arange",
                 "needs finite start <= stop and step > 0")
        steps = (g.stop - g.start) / g.step * (1 + 1e-12)
        _require(steps < MAX_AXIS_VALUES, where, f"{key}.arange",
                 f"makes {steps + 1:.3g} values; at most {MAX_AXIS_VALUES}")
        return [g.start + i * g.step for i in range(math.floor(steps) + 1)]
    g = axis.uniform
    _require(math.isfinite(g.high - g.low) and g.low <= g.high, where,
             f"{key}.uniform", "needs finite low <= high")
    _require(1 <= g.count <= MAX_AXIS_VALUES, where, f"{key}.uniform.count",
             f"must be 1 to {MAX_AXIS_VALUES}, got {g.count}")
    import numpy as np

    rng = np.random.default_rng(seed)
    return [float(x) for x in rng.uniform(g.low, g.high, g.count)]


# ------------------------------------------------------------------------- runs


def run_task(task: Task) -> dict:
    """Simulates one run (in a worker process). A run that fails inside the
    simulation counts as fallen, with the error; bad input raises."""
    from hyon import run as running

    scenario = load_task(task)
    start = time.perf_counter()
    try:
        with _naming(task):
            report = running.run(scenario=scenario, base_dir=Path(task.scenario).parent,
                                 where=task.scenario, progress=False).report
    except ScenarioError:
        raise
    except Exception as e:  # noqa: BLE001 - any failure of the simulation itself
        report = {"fell": True, "wall_time_s": time.perf_counter() - start,
                  "error": f"{type(e).__name__}: {' '.join(str(e).split())[:300]}"}
    row = {"key": task.key, **task.values}
    for field in RESULT_FIELDS:
        value = report.get(field)
        if isinstance(value, float) and not math.isfinite(value):
            value = None
        row[field] = value
    row["fell"] = bool(row["fell"])
    row["error"] = row["error"] or ""
    return row


def recovered(row: dict) -> bool:
    return not row["fell"] and not row["error"]


class SerialExecutor:
    """Runs the tasks one by one in this process (``--jobs 1``), each when
    it is waited for, so every finished run is recorded before the next."""

    def __init__(self):
        self._tasks: dict[cf.Future, Task] = {}

    def submit(self, task: Task) -> cf.Future:
        future: cf.Future = cf.Future()
        self._tasks[future] = task
        return future

    def wait(self, futures):
        future = next(iter(futures))
        task = self._tasks.pop(future)
        try:
            future.set_result(run_task(task))
        except Exception as e:  # noqa: BLE001 - handed to the caller as for a pool
            future.set_exception(e)
        return {future}

    def close(self) -> None:
        pass


class PoolExecutor:
    """Processes on this machine, started with ``spawn``."""

    def __init__(self, jobs: int):
        self._jobs = jobs
        self._pool = self._new_pool()

    def _new_pool(self):
        return cf.ProcessPoolExecutor(max_workers=self._jobs,
                                      mp_context=multiprocessing.get_context("spawn"))

    def submit(self, task: Task) -> cf.Future:
        try:
            return self._pool.submit(run_task, task)
        except cf.process.BrokenProcessPool:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = self._new_pool()
            return self._pool.submit(run_task, task)

    def wait(self, futures):
        done, _ = cf.wait(futures, return_when=cf.FIRST_COMPLETED)
        return done

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


class DaskExecutor:
    """Workers of a Dask distributed cluster (``--scheduler ADDRESS``). They
    must see this machine's files at the same paths and import hyon."""

    def __init__(self, address: str):
        try:
            from distributed import Client
        except ImportError:
            raise ScenarioError("--scheduler: Dask distributed is not installed "
                                "(pip install 'dask[distributed]')") from None
        try:
            self._client = Client(address, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError, TypeError) as e:
            raise ScenarioError(f"--scheduler {address}: cannot connect: "
                                f"{' '.join(str(e).split())[:200]}") from None

    def submit(self, task: Task):
        return self._client.submit(run_task, task, key=f"hyon-run-{task.key}", pure=False)

    def wait(self, futures):
        from distributed import wait

        return wait(list(futures), return_when="FIRST_COMPLETED").done

    def close(self) -> None:
        self._client.close()


def make_executor(jobs: int | None = None, scheduler: str | None = None):
    if scheduler:
        return DaskExecutor(scheduler)
    jobs = jobs or os.cpu_count() or 1
    return SerialExecutor() if jobs == 1 else PoolExecutor(jobs)


# ----------------------------------------------------------------------- tables


class ResultsTable:
    """The rows of a sweep, in plan order, in ``results.csv`` and
    ``results.json`` (rewritten atomically after every finished run)."""

    def __init__(self, out_dir: Path, sweep: Sweep, resume: bool = True):
        self.out_dir = out_dir
        self.sweep = sweep
        self.columns = ["key", *sweep.value_names, *RESULT_FIELDS]
        self.previous: dict[str, dict] = self._read() if resume else {}
        self.rows: dict[str, dict] = {}
        self.order: dict[str, tuple] = {}
        self.searches: list[dict] = []

    @property
    def json_path(self) -> Path:
        return self.out_dir / "results.json"

    @property
    def csv_path(self) -> Path:
        return self.out_dir / "results.csv"

    def _read(self) -> dict[str, dict]:
        try:
            data = json.loads(self.json_path.read_text())
            rows = data["rows"]
            return {row["key"]: row for row in rows if isinstance(row, dict) and "key" in row
                    and "fell" in row}
        except (OSError, ValueError, KeyError, TypeError):
            return {}

    def cached(self, task: Task) -> dict | None:
        row = self.rows.get(task.key) or self.previous.get(task.key)
        if row is None or str(row.get("error") or "").startswith(PROCESS_DIED):
            return None  # never run, or its process died: run it (again)
        return {**row, **task.values, "key": task.key}

    def add(self, row: dict, order: tuple) -> None:
        self.rows[row["key"]] = row
        self.order.setdefault(row["key"], order)
        self.write()

    def sorted_rows(self) -> list[dict]:
        keys = sorted(self.rows, key=lambda k: self.order[k])
        return [{c: self.rows[k].get(c) for c in self.columns} for k in keys]

    def write(self) -> None:
        self.out_dir.mkdir(parents=True, exist_ok=True)
        rows = self.sorted_rows()
        data = {"spec": str(self.sweep.path), "scenario": self.sweep.spec.scenario,
                "columns": self.columns, "rows": rows}
        if self.sweep.spec.search is not None:
            data["search"] = {"name": self.sweep.spec.search.name, "rows": self.searches}
        write_json(self.json_path, data, indent=1)
        write_atomically(self.csv_path, _csv_text(self.columns, rows))
        if self.sweep.spec.search is not None:
            columns = [*self.sweep.axis_names, "largest_recovered", "smallest_fallen",
                       "probes"]
            write_atomically(self.out_dir / "search.csv", _csv_text(columns, self.searches))


def _csv_text(columns: list[str], rows: list[dict]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_csv_cell(row.get(c)) for c in columns])
    return buffer.getvalue()


def _csv_cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


# ---------------------------------------------------------------------- driving

# A chain yields tasks and is sent each task's row; its return value (if any)
# is a search result. A grid point is a chain of one task.
Chain = Generator[Task, dict, dict | None]


def _single(task: Task) -> Chain:
    yield task
    return None


def _bisection(sweep: Sweep, point: dict) -> Chain:
    s = sweep.spec.search
    lo, hi = s.lo, s.hi
    probes = 1
    row = yield sweep.task({**point, s.name: hi})
    if recovered(row):
        return {**point, "largest_recovered": hi, "smallest_fallen": None, "probes": probes}
    fallen, found = hi, False
    while fallen - lo > s.tolerance:
        mid = 0.5 * (lo + fallen)
        probes += 1
        row = yield sweep.task({**point, s.name: mid})
        if recovered(row):
            lo, found = mid, True
        else:
            fallen = mid
    if not found:
        probes += 1
        row = yield sweep.task({**point, s.name: lo})
        if not recovered(row):
            return {**point, "largest_recovered": None, "smallest_fallen": lo,
                    "probes": probes}
    return {**point, "largest_recovered": lo, "smallest_fallen": fallen, "probes": probes}


def expected_runs(sweep: Sweep) -> int:
    points = len(sweep.grid())
    s = sweep.spec.search
    if s is None:
        return points
    return points * (1 + max(0, math.ceil(math.log2((s.hi - s.lo) / s.tolerance))))


@dc.dataclass
class SweepOutcome:
    table: ResultsTable
    ran: int = 0
    resumed: int = 0
    fell: int = 0
    errors: int = 0


def run_sweep(sweep: Sweep, out_dir: Path, executor, progress: bool = True,
              resume: bool = True) -> SweepOutcome:
    """Runs every task of the sweep not already in ``out_dir``'s table."""
    table = ResultsTable(out_dir, sweep, resume)
    outcome = SweepOutcome(table)
    if sweep.spec.search is None:
        chains = [_single(sweep.task(p)) for p in sweep.grid()]
    else:
        chains = [_bisection(sweep, p) for p in sweep.grid()]
    bar = _ProgressBar(expected_runs(sweep), progress)
    pending: dict = {}  # future -> (task, [(chain index, probe index)])
    inflight: dict[str, object] = {}  # task key -> future
    results: dict[int, dict] = {}
    steps = [0] * len(chains)

    def feed(index: int, row: dict | None) -> None:
        chain = chains[index]
        while True:
            try:
                task = next(chain) if row is None else chain.send(row)
            except StopIteration as stop:
                if stop.value is not None:
                    results[index] = stop.value
                return
            order = (index, steps[index])
            steps[index] += 1
            cached = table.cached(task)
            if cached is not None:
                if task.key not in table.rows:
                    outcome.resumed += 1
                    outcome.fell += bool(cached["fell"])
                    outcome.errors += bool(cached["error"])
                    bar.update(outcome, resumed=True)
                table.add(cached, order)
                row = cached
                continue
            if task.key in inflight:
                pending[inflight[task.key]][1].append((index, order))
            else:
                future = executor.submit(task)
                inflight[task.key] = future
                pending[future] = (task, [(index, order)])
            return

    attempts: dict[str, int] = {}
    try:
        for i in range(len(chains)):
            feed(i, None)
        while pending:
            for future in executor.wait(list(pending)):
                task, waiters = pending.pop(future)
                inflight.pop(task.key, None)
                row = _result(future, task)
                if row is None and attempts.get(task.key, 0) < PROCESS_RETRIES:
                    # Its process died (perhaps because of another run in it):
                    # run it again in a new one.
                    attempts[task.key] = attempts.get(task.key, 0) + 1
                    retry = executor.submit(task)
                    inflight[task.key] = retry
                    pending[retry] = (task, waiters)
                    continue
                if row is None:
                    row = {"key": task.key, **task.values, **dict.fromkeys(RESULT_FIELDS),
                           "fell": True, "error": f"{PROCESS_DIED} (tried "
                           f"{PROCESS_RETRIES + 1} times)"}
                outcome.ran += 1
                outcome.fell += bool(row["fell"])
                outcome.errors += bool(row["error"])
                for _, order in waiters:
                    table.add(row, order)
                bar.update(outcome)
                for index, _ in waiters:
                    feed(index, row)
    finally:
        for future in pending:
            future.cancel()
        bar.close()
    table.searches = [results[i] for i in sorted(results)]
    table.write()
    return outcome


def _result(future, task: Task) -> dict | None:
    """The run's row, or None if the process running it died."""
    try:
        return future.result()
    except ScenarioError:
        raise
    except Exception:  # noqa: BLE001 - the worker died (or the cluster lost it)
        return None


class _ProgressBar:
    """One line on stderr: runs done, resumed, fallen, time left."""

    def __init__(self, total: int, show: bool):
        self.total = max(total, 1)
        self.show = show
        self.start = time.perf_counter()
        self.shown = False

    def update(self, outcome: SweepOutcome, resumed: bool = False) -> None:
        if not self.show:
            return
        done = outcome.ran + outcome.resumed
        total = max(self.total, done)
        elapsed = time.perf_counter() - self.start
        left = ""
        if outcome.ran and not resumed:
            rate = elapsed / outcome.ran
            left = f", ~{_minutes(rate * max(0, total - done))} left"
        width = 30
        filled = int(width * done / total)
        sys.stderr.write(f"\r  [{'#' * filled}{'.' * (width - filled)}] {done}/{total} runs "
                         f"({outcome.resumed} resumed, {outcome.fell} fell), "
                         f"{_minutes(elapsed)}{left}   ")
        sys.stderr.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown:
            sys.stderr.write("\n")
            sys.stderr.flush()


def _minutes(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.1f} min"


# -------------------------------------------------------------- command line


def default_out_dir(spec_path: Path) -> Path:
    stem = spec_path.name.removesuffix(".yaml").removesuffix(".sweep")
    return Path("out") / "sweeps" / stem


def add_sweep_arguments(parser) -> None:
    parser.add_argument("spec", help="sweep spec, e.g. scenarios/recovery_map.sweep.yaml")
    parser.add_argument("--out", metavar="DIR",
                        help="folder of the results table (default out/sweeps/NAME)")
    parser.add_argument("--jobs", type=int, metavar="N",
                        help="parallel processes (default: the number of CPUs)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run on this Dask distributed scheduler, e.g. tcp://host:8786")
    parser.add_argument("--fresh", action="store_true",
                        help="recompute every run instead of resuming the table")
    parser.add_argument("--dry-run", action="store_true",
                        help="check the spec and list the runs; simulate nothing")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def prepare(args) -> tuple[Sweep, Path]:
    if args.jobs is not None and args.jobs < 1:
        raise ScenarioError(f"--jobs {args.jobs}: must be at least 1")
    sweep = load_sweep(args.spec)
    out = Path(args.out) if args.out else default_out_dir(sweep.path)
    if out.exists() and not out.is_dir():
        raise ScenarioError(f"--out {out}: not a folder")
    return sweep, out


def run_sweep_for(args, sweep: Sweep, out: Path):
    """Runs the sweep with the executor and options the command line asked for."""
    executor = make_executor(args.jobs, args.scheduler)
    try:
        return run_sweep(sweep, out, executor, progress=not args.quiet, resume=not args.fresh)
    finally:
        executor.close()


def cmd_sweep(args) -> int:
    sweep, out = prepare(args)
    if args.dry_run:
        print(_plan_text(sweep))
        return 0
    print(_summary(run_sweep_for(args, sweep, out)))
    return 0


def _plan_text(sweep: Sweep) -> str:
    points = sweep.grid()
    s = sweep.spec.search
    lines = [f"{sweep.path}: {len(points)} grid point(s) over {sweep.spec.scenario}"
             + (f", each bisecting {s.name} in [{s.lo}, {s.hi}] to {s.tolerance}" if s else "")
             + f"; about {expected_runs(sweep)} run(s)"]
    for point in points[:20]:
        values = {**point, s.name: s.hi} if s else point
        task = sweep.task(values)
        lines.append(f"  {task.key}  {_describe(values)}: {task.overrides}")
    if len(points) > 20:
        lines.append(f"  ... and {len(points) - 20} more")
    return "\n".join(lines)


def _summary(outcome: SweepOutcome) -> str:
    t = outcome.table
    lines = [f"{outcome.ran} run(s) simulated, {outcome.resumed} resumed from the table; "
             f"{outcome.fell} of them fell, {outcome.errors} with errors",
             f"results: {t.csv_path} and {t.json_path}"]
    for row in t.searches:
        values = {k: row[k] for k in t.sweep.axis_names}
        lines.append(f"  {_describe(values)}: largest recovered {t.sweep.spec.search.name} "
                     f"{row['largest_recovered']} (fell at {row['smallest_fallen']}, "
                     f"{row['probes']} probes)")
    return "\n".join(lines)


def register(subparsers) -> None:
    """Adds ``hyon sweep`` and ``hyon recovery-map`` to the command line."""
    from hyon import recovery_map

    sweep = subparsers.add_parser("sweep", help="run a grid of scenario overrides")
    add_sweep_arguments(sweep)
    sweep.set_defaults(func=cmd_sweep)
    recovery_map.register(subparsers)
