"""Loading and validating a sweep spec, before anything runs."""

from __future__ import annotations

import ast
import contextlib
import json
import math
import string
from pathlib import Path

from hyon.scenario.errors import ScenarioError, choices
from hyon.scenario.loading import LoadedScenario, load_scenario, read_scenario, read_text
from hyon.scenario.schema import Scenario
from hyon.scenario.yaml_schema import key_schema, load_typed, parse_checked, require
from hyon.sweep.expressions import CONSTANTS, FUNCTIONS, check_expression, parse_expression
from hyon.sweep.spec import (
    MAX_AXIS_VALUES,
    MAX_RUNS,
    NAME,
    VALIDATED_POINTS,
    Axis,
    Sweep,
    SweepSpec,
    Task,
)


def load_sweep(filename: str | Path) -> Sweep:
    """The sweep spec in ``filename``, validated (every grid point's scenario
    too). Raises ScenarioError on any bad input."""
    if not str(filename):  # Path("") would be the current folder
        raise ScenarioError("the sweep spec path is empty; give a sweep file (.sweep.yaml)")
    path = Path(filename)
    where = str(path)
    if path.is_dir():
        raise ScenarioError(f"{path}: is a folder, not a sweep file")
    if path.exists() and not path.is_file():  # a FIFO or a device: never read
        raise ScenarioError(f"{path}: is not a regular file; give a sweep file")
    if not path.is_file():
        raise ScenarioError(f"{path}: no such sweep file")
    text = read_text(path, where)
    data = parse_checked(text, SweepSpec, where)
    return _validate(load_typed(SweepSpec, data, where), path)


def _validate(spec: SweepSpec, path: Path) -> Sweep:
    where = str(path)
    require(bool(spec.scenario), where, "scenario", "is required (a scenario file)")
    try:
        scenario_path = (path.parent / spec.scenario).resolve()
        is_file = scenario_path.is_file()
    except (OSError, RuntimeError) as e:  # a name too long, a symlink loop
        raise ScenarioError(f"{where}: key 'scenario': cannot open {spec.scenario!r}: "
                            f"{e}") from None
    require(is_file, where, "scenario", f"no such file {scenario_path}")
    require(0 <= spec.seed < 2 ** 31, where, "seed", f"must be in [0, 2^31), got {spec.seed}")
    if spec.duration is not None:
        require(math.isfinite(spec.duration) and spec.duration > 0.0, where, "duration",
                 f"must be a positive number of seconds, got {spec.duration}")
    names: list[str] = []

    def name_ok(name: str, key: str) -> None:
        require(bool(NAME.match(name)), where, key,
                 f"must be a name (letters, digits, _), got {name!r}")
        require(name not in names and name not in FUNCTIONS and name not in CONSTANTS,
                 where, key, f"{name!r} is used twice (or is a function name)")
        names.append(name)

    values: list[list[float | str]] = []
    for i, axis in enumerate(spec.axes):
        key = f"axes[{i}]"
        name_ok(axis.name, f"{key}.name")
        given = [g for g in ("values", "linspace", "arange", "uniform")
                 if getattr(axis, g) is not None]
        require(len(given) == 1, where, key,
                 "needs exactly one of: arange, linspace, uniform, values")
        values.append(_axis_values(axis, spec.seed + i, where, key))
        if axis.key:
            _check_key_path(axis.key, where, f"{key}.key")
    total = math.prod(len(v) for v in values)
    require(total <= MAX_RUNS, where, "axes", f"make {total} runs; at most {MAX_RUNS}")
    s = spec.search
    if s is not None:
        name_ok(s.name, "search.name")
        for attr in ("lo", "hi", "tolerance"):
            require(math.isfinite(getattr(s, attr)), where, f"search.{attr}",
                     "must be a finite number")
        require(s.lo < s.hi, where, "search", f"needs lo < hi, got {s.lo} and {s.hi}")
        require(s.tolerance > 0.0 and (s.hi - s.lo) / s.tolerance < 2.0 ** 30, where,
                 "search.tolerance", f"must be positive and > (hi - lo) / 2^30, got "
                 f"{s.tolerance}")
        if s.key:
            _check_key_path(s.key, where, "search.key")
    uses: dict[str, set[str]] = {}  # derived name -> the names its expression uses
    for name, expression in spec.derived.items():
        key = f"derived.{name}"
        name_ok(name, key)
        if not isinstance(expression, str):
            require(math.isfinite(expression), where, key, "must be a finite number")
            uses[name] = set()
            continue
        node = parse_expression(expression, f"{where}: key '{key}'")
        check_expression(node, names[:-1], f"{where}: key '{key}'")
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
        require(not unknown, where, "template",
                 f"uses unknown placeholder ${{{unknown[0] if unknown else ''}}}; "
                 f"valid names: {choices(names)}")
    # Every axis must change the runs, or its rows would be one simulation.
    used = set(placeholders)
    for name in reversed(list(uses)):
        if name in used:
            used |= uses[name]
    for i, axis in enumerate(spec.axes):
        require(bool(axis.key) or axis.name in used, where, f"axes[{i}]",
                 f"{axis.name!r} changes nothing: give it a key, or use it in the template "
                 "(directly or through a derived value)")
    if s is not None:
        require(bool(s.key) or s.name in used, where, "search",
                 f"{s.name!r} changes nothing: give it a key, or use it in the template")
    sweep = Sweep(spec, path, scenario_path, values)
    load_scenario(scenario_path)  # the base scenario itself is sound
    for values_ in _validation_points(sweep):
        load_task(sweep.task(values_))
    return sweep


def read_task(task: Task) -> LoadedScenario:
    """The run's scenario as loaded (hyon.scenario.loading.read_scenario); a bad one
    raises a ScenarioError naming the run."""
    with naming(task):
        return read_scenario(task.scenario, task.overrides, text_where=task.where)


def load_task(task: Task) -> Scenario:
    """The run's scenario alone (``read_task``)."""
    return read_task(task).scenario


@contextlib.contextmanager
def naming(task: Task):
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
    require(all(NAME.match(p) for p in key.split(".")), where, label,
            f"must be a dotted path of scenario keys (e.g. controller.balancer.kd), "
            f"got {key!r}")
    key_schema(Scenario, key, where, label)


def _axis_values(axis: Axis, seed: int, where: str, key: str) -> list[float | str]:
    if axis.values is not None:
        v = axis.values
        require(0 < len(v) <= MAX_AXIS_VALUES, where, f"{key}.values",
                 f"must hold 1 to {MAX_AXIS_VALUES} values")
        require(all(isinstance(x, str) or math.isfinite(x) for x in v), where,
                 f"{key}.values", "must be finite numbers or strings")
        return list(v)
    if axis.linspace is not None:
        g = axis.linspace
        require(math.isfinite(g.stop - g.start), where, f"{key}.linspace",
                 "needs finite start and stop")
        require(1 <= g.num <= MAX_AXIS_VALUES, where, f"{key}.linspace.num",
                 f"must be 1 to {MAX_AXIS_VALUES}, got {g.num}")
        if g.num == 1:
            return [g.start]
        return [g.start + (g.stop - g.start) * i / (g.num - 1) for i in range(g.num)]
    if axis.arange is not None:
        g = axis.arange
        ok = all(math.isfinite(x) for x in (g.start, g.stop, g.step))
        require(ok and g.step > 0.0 and g.stop >= g.start, where, f"{key}.arange",
                 "needs finite start <= stop and step > 0")
        steps = (g.stop - g.start) / g.step * (1 + 1e-12)
        require(steps < MAX_AXIS_VALUES, where, f"{key}.arange",
                 f"makes {steps + 1:.3g} values; at most {MAX_AXIS_VALUES}")
        return [g.start + i * g.step for i in range(math.floor(steps) + 1)]
    g = axis.uniform
    require(math.isfinite(g.high - g.low) and g.low <= g.high, where,
             f"{key}.uniform", "needs finite low <= high")
    require(1 <= g.count <= MAX_AXIS_VALUES, where, f"{key}.uniform.count",
             f"must be 1 to {MAX_AXIS_VALUES}, got {g.count}")
    import numpy as np

    rng = np.random.default_rng(seed)
    return [float(x) for x in rng.uniform(g.low, g.high, g.count)]


