"""Hostile input: the scenario and sweep loaders, fuzzed.

Hypothesis writes YAML documents made of the real schema's keys mixed with
junk keys, wrong types, NaN, infinities, huge numbers, null sections, keys given
twice, sexagesimal and hex numbers, truncated documents and
binary junk. Every case must end in a run (exit status 0) or in exactly one
line ``hyon: error: ...`` with exit status 2: never an exception escaping
``hyon.cli.main``, and never a hang (each case has a time limit).
"""

from __future__ import annotations

import contextlib
import io
import os
import signal
import tempfile
import types
import typing
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hyon.cli import main
from hyon.scenario.schema import Scenario
from hyon.scenario.yaml_schema import schema_fields as fields_of
from tests.conftest import SCENARIOS

STAND = str(SCENARIOS / "stand.yaml")
CASE_TIME_LIMIT_S = 60.0
# Keys whose values set how long a run takes: the last layer pins them, so
# valid cases stay short (their checks are fuzzed in the file layer's types).
GUARD = ("{duration: 0.01, simulator_config: {target_realtime_rate: 0.0}, "
         "plant_config: {time_step: 0.001}, controller: {period: 0.001}, "
         "report: {sample_period: 0.002}}")
SETTINGS = dict(
    deadline=None, derandomize=bool(os.environ.get("CI")), database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                           HealthCheck.filter_too_much])

NAMES = ["pelvis", "l_foot", "r_foot", "torso", "head", "l_hand", "l_knee", "r_knee",
         "l_hip_flexion", "neck_flexion", "left_foot", "front_outer", "sap", "tamsi",
         "point", "hydroelastic", "pseudo_inverse", "feasible", "contact_points", "model",
         "x", "y", "roll", "legs", "arms", "", " ", "hand", "../models/none.urdf",
         "package://hyon_humanoid/hyon_humanoid.urdf", "stand.yaml", "nowhere.yaml",
         "\u00e9\u00e8", "a" * 300, "1e3", ".nan", "true", "~", "1:30", "0x10", "1_000",
         "l_knee"]
NUMBERS = [float("nan"), float("inf"), float("-inf"), 0.0, -0.0, -1.0, 1e308, -1e308,
           5e-324, 10 ** 400, -(10 ** 400), 2 ** 63, 2 ** 31, -1, 0, 1, 2, 3, 0.5, 0.001,
           0.01, 0.15, 100.0, 1e-3, 50.0]

junk_scalar = st.one_of(
    st.none(), st.booleans(), st.sampled_from(NUMBERS), st.integers(),
    st.floats(allow_nan=True, allow_infinity=True), st.sampled_from(NAMES),
    st.text(max_size=12), st.dates(), st.binary(max_size=4))  # !!timestamp, !!binary
junk = st.recursive(
    junk_scalar,
    lambda children: st.one_of(st.lists(children, max_size=3),
                               st.dictionaries(st.sampled_from(NAMES) | st.text(max_size=6),
                                               children, max_size=3)),
    max_leaves=6)


@st.composite
def value_for(draw, schema, depth: int = 0):
    """Mostly a value of the schema's type (often a hostile one), sometimes junk."""
    if draw(st.integers(0, 19)) == 0:
        return draw(junk)
    origin, args = typing.get_origin(schema), typing.get_args(schema)
    if origin in (typing.Union, types.UnionType):
        options = [a for a in args if a is not type(None)]
        return draw(value_for(draw(st.sampled_from(options)), depth))
    if origin is list:
        n = draw(st.sampled_from([0, 1, 2, 3, 3, 3, 4]))
        return [draw(value_for(args[0], depth + 1)) for _ in range(n)] if depth < 4 else []
    if origin is dict:
        keys = draw(st.lists(st.sampled_from(NAMES) | st.text(max_size=8), max_size=3))
        return {k: draw(value_for(args[1], depth + 1)) for k in keys} if depth < 4 else {}
    fields = fields_of(schema)
    if fields is not None:
        if depth >= 4 or draw(st.integers(0, 29)) == 0:  # a null section, now and then
            return None if depth < 4 else {}
        return draw(mapping_for(schema, depth + 1))
    if schema is float:
        return draw(st.one_of(st.sampled_from(NUMBERS), st.floats(-1e3, 1e3)))
    if schema is int:
        return draw(st.one_of(st.sampled_from(NUMBERS), st.integers(-5, 2 ** 33)))
    if schema is bool:
        return draw(st.booleans())
    if schema is str:
        return draw(st.sampled_from(NAMES) | st.text(max_size=10))
    return draw(junk)


@st.composite
def mapping_for(draw, schema, depth: int = 0):
    fields = fields_of(schema)
    chosen = draw(st.lists(st.sampled_from(sorted(fields)), unique=True, max_size=4))
    data = {name: draw(value_for(fields[name], depth)) for name in chosen}
    if draw(st.integers(0, 11)) == 0:  # an unknown key
        data[draw(st.sampled_from(NAMES) | st.text(min_size=1, max_size=8))] = draw(junk)
    return data


def render(draw, data: dict) -> bytes:
    style = draw(st.sampled_from(["block", "block", "block", "flow", "flow", "truncated",
                                  "binary", "junk", "duplicate"]))
    if style == "junk":
        return draw(st.binary(max_size=64))
    try:
        text = yaml.safe_dump(data, default_flow_style=style == "flow", allow_unicode=True,
                              width=draw(st.sampled_from([80, 10 ** 6])))
    except (yaml.YAMLError, RecursionError, ValueError):
        text = "{}"
    raw = text.encode("utf-8", "surrogatepass")
    if style == "duplicate" and data:  # a top-level key given twice
        key = draw(st.sampled_from(sorted(map(str, data))))
        raw += yaml.safe_dump({key: draw(junk)}, allow_unicode=True).encode(
            "utf-8", "surrogatepass")
    if style == "truncated":
        raw = raw[:draw(st.integers(0, len(raw)))]
    if style == "binary":
        at = draw(st.integers(0, len(raw)))
        raw = raw[:at] + draw(st.binary(min_size=1, max_size=8)) + raw[at:]
    return raw


class Hang(BaseException):
    """Raised by the time limit of one case (BaseException: nothing catches it)."""


@contextlib.contextmanager
def time_limit(seconds: float):
    def expire(*_):
        raise Hang(f"no result after {seconds} s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)


def run_main(argv: list[str], case: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            with time_limit(CASE_TIME_LIMIT_S):
                code = main(argv)
        except Hang:
            pytest.fail(f"hang on case:\n{case}")
        except SystemExit as e:  # argparse: not expected for these arguments
            pytest.fail(f"SystemExit {e.code} on case:\n{case}\n{err.getvalue()}")
    return code, out.getvalue(), err.getvalue()


def check_outcome(code: int, out: str, err: str, case: str) -> None:
    assert "Traceback" not in err, case
    if code == 0:
        return
    lines = err.strip().splitlines()
    assert code == 2, (code, err, case)
    assert len(lines) == 1 and lines[0].startswith("hyon: error: "), (err, case)


@st.composite
def scenario_case(draw):
    data = draw(mapping_for(Scenario))
    # the shipped robot underneath (most cases), or a file standing alone
    if draw(st.integers(0, 9)) < 9:
        data = {"base_scenario": STAND, **data}
    channel = draw(st.sampled_from(["file", "file", "file", "text"]))
    if channel == "text":
        data.pop("base_scenario", None)
        guard = yaml.safe_load(GUARD)
        text = yaml.safe_dump({**data, **guard}, default_flow_style=True,
                              allow_unicode=True)
        return STAND.encode(), text
    return render(draw, data), GUARD


@settings(max_examples=500, **SETTINGS)
@given(case=scenario_case())
def test_fuzzed_scenarios_run_or_fail_in_one_line(case):
    content, text = case
    with tempfile.TemporaryDirectory() as folder:
        if content == STAND.encode():
            path = STAND
        else:
            path = str(Path(folder) / "fuzz.yaml")
            Path(path).write_bytes(content)
        description = f"{content[:2000]!r}\n--scenario-text {text[:2000]}"
        code, out, err = run_main(["run", path, "--quiet", "--scenario-text", text],
                                  description)
        check_outcome(code, out, err, description)
        if code == 0:
            assert out.startswith(("stood: ", "fell at ")), description


EXPRESSIONS = ["a + 1", "a * b", "sin(radians(a))", "a / 0", "a ** 1e308", "sqrt(-1)",
               "log(0)", "9 ** 9 ** 9", "__import__('os')", "a.b", "[1, 2]", "'x'",
               "lambda: 1", "(" * 300 + "1" + ")" * 300, "-" * 400 + "1", "a if b else c",
               "min()", "max(a, b, 3)", "hypot(a, b)", "atan2(a)", "abs(-a)", "", "1 +",
               "pi * a", "a % 0", "exp(1e308)", "c", "impulse_Ns / 0.1"]
TEMPLATES = ["duration: ${a}", "pushes: [{body: pelvis, force: [${a}, ${b}, 0], "
             "duration: 0.1}]", "controller: {balancer: {kd: ${a}}}", "${a}", "$", "${",
             "${1a}", "$$a", "duration: ${c}", "robot: {model: ${b}}", "[1, 2]", "{",
             "pushes: [{body: ${b}, duration: 1}]", "ground: {friction: ${a}}",
             "base_scenario: ${a}", "duration: 0.02\ncontroller: {allocation: ${b}}"]
KEYS = ["controller.balancer.kd", "duration", "robot.floating_base", "pushes", "x.y", "",
        "controller..kd", "robot.joint_groups.legs.damping", "robot.initial_posture.l_knee",
        "plant_config.time_step", "controller.balancer.kd.x", "1a"]
AXIS_NAMES = ["a", "b", "c", "impulse_Ns", "1a", "", "a b", "sin", "pi"]


@st.composite
def axis_doc(draw):
    axis: dict = {}
    if draw(st.integers(0, 9)):
        axis["name"] = draw(st.sampled_from(AXIS_NAMES) | st.text(max_size=4))
    kind = draw(st.sampled_from(["values", "values", "linspace", "arange", "uniform",
                                 "none", "two"]))
    numbers = st.sampled_from(NUMBERS)
    if kind in ("values", "two"):
        axis["values"] = draw(st.lists(numbers | st.sampled_from(NAMES) | junk, max_size=4))
    if kind in ("linspace", "two"):
        axis["linspace"] = {"start": draw(numbers), "stop": draw(numbers),
                            "num": draw(st.sampled_from([0, 1, 2, 3, -1, 10 ** 9, 2.5]))}
    if kind == "arange":
        axis["arange"] = {"start": draw(numbers), "stop": draw(numbers),
                          "step": draw(numbers)}
    if kind == "uniform":
        axis["uniform"] = {"low": draw(numbers), "high": draw(numbers),
                           "count": draw(st.sampled_from([0, 1, 3, 10 ** 9, -2]))}
    if draw(st.integers(0, 3)) == 0:
        axis["key"] = draw(st.sampled_from(KEYS) | junk)
    if draw(st.integers(0, 9)) == 0:
        axis[draw(st.sampled_from(NAMES))] = draw(junk)
    return axis


VALID_SWEEP = {
    "scenario": STAND,
    "seed": 3,
    "duration": 0.02,
    "axes": [{"name": "a", "values": [0.5, 1.0]},
             {"name": "b", "linspace": {"start": 0.0, "stop": 10.0, "num": 3}}],
    "derived": {"c": "a * b", "d": "sin(radians(b)) * 100"},
    "template": "controller: {balancer: {kd: ${a}}}\n"
                "pushes: [{body: pelvis, force: [0, ${c}, ${d}], duration: 0.1}]\n",
}


@st.composite
def sweep_case(draw):
    """A sound spec with a few hostile changes, or one made from scratch."""
    if draw(st.integers(0, 3)) == 0:
        doc: dict = {}
        for key in ("scenario", "seed", "duration", "template"):
            if draw(st.booleans()):
                doc[key] = draw(st.sampled_from([STAND, *NUMBERS, *TEMPLATES]) | junk)
        if draw(st.booleans()):
            doc["axes"] = draw(st.lists(axis_doc(), max_size=3))
        return render(draw, doc)
    doc = yaml.safe_load(yaml.safe_dump(VALID_SWEEP))
    hostile = st.sampled_from(NUMBERS) | st.sampled_from(NAMES) | junk
    for _ in range(draw(st.sampled_from([0, 1, 1, 1, 2, 3]))):
        change = draw(st.sampled_from([
            "top", "axis", "axis_values", "new_axis", "derived", "template", "search",
            "key", "unknown", "drop"]))
        if change == "top":
            doc[draw(st.sampled_from(sorted(VALID_SWEEP)))] = draw(hostile)
        elif change == "axis" and isinstance(doc.get("axes"), list) and doc["axes"]:
            axis = doc["axes"][0]
            if isinstance(axis, dict):
                axis[draw(st.sampled_from(["name", "values", "linspace", "key"]))] = \
                    draw(hostile)
        elif change == "axis_values":
            doc["axes"] = [{"name": "a", "values": draw(st.lists(hostile, min_size=1,
                                                                 max_size=3))},
                           {"name": "b", "values": [1.0]}]
        elif change == "new_axis":
            axes = doc.get("axes")
            doc["axes"] = (axes[:2] if isinstance(axes, list) else []) + [draw(axis_doc())]
        elif change == "derived":
            doc["derived"] = {draw(st.sampled_from(["c", "d", "e", "a", "1x"])):
                              draw(st.sampled_from(EXPRESSIONS) | hostile)}
        elif change == "template":
            doc["template"] = draw(st.sampled_from(TEMPLATES) | hostile)
        elif change == "search":
            doc["search"] = {"name": draw(st.sampled_from(AXIS_NAMES)),
                             **{k: draw(st.sampled_from(NUMBERS)) for k in
                                ("lo", "hi", "tolerance") if draw(st.integers(0, 5))}}
        elif change == "key":
            doc["axes"] = [{"name": "a", "values": [draw(hostile)],
                            "key": draw(st.sampled_from(KEYS))}]
        elif change == "unknown":
            doc[draw(st.sampled_from(NAMES))] = draw(junk)
        elif change == "drop":
            doc.pop(draw(st.sampled_from(sorted(VALID_SWEEP))), None)
    return render(draw, doc)


@settings(max_examples=300, **SETTINGS)
@given(content=sweep_case())
def test_fuzzed_sweep_specs_load_or_fail_in_one_line(content):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "fuzz.sweep.yaml"
        path.write_bytes(content)
        description = repr(content[:3000])
        code, out, err = run_main(["sweep", str(path), "--dry-run", "--out",
                                   str(Path(folder) / "out")], description)
        check_outcome(code, out, err, description)
