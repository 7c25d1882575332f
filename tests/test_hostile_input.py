"""Hostile input, kind by kind: every numeric field has a declared range, and
a value outside it, a YAML surprise or a run that cannot finish is one line
``hyon: error: ...`` with exit status 2, refused before anything is simulated.
"""

from __future__ import annotations

import json
import math
import re
import types
import typing

import pytest
from pydrake.common.yaml import yaml_dump_typed

from hyon.cli import main
from hyon.scenario.errors import ScenarioError
from hyon.scenario.schema import Scenario
from hyon.scenario.yaml_schema import (
    OneOf,
    Range,
    field_checks,
    parse_checked,
    parse_yaml,
    schema_fields,
)
from hyon.sweep.spec import SweepSpec
from tests.conftest import SCENARIOS

STAND = str(SCENARIOS / "stand.yaml")


def _numeric(schema) -> bool:
    """Whether a field of this type holds numbers (directly, in a list or as
    a mapping's values)."""
    origin, args = typing.get_origin(schema), typing.get_args(schema)
    if origin in (typing.Union, types.UnionType):
        return any(_numeric(a) for a in args if a is not type(None))
    if origin is list:
        return _numeric(args[0])
    if origin is dict:
        return _numeric(args[1])
    return schema in (float, int)


def _schemas(schema, seen=None):
    """Every struct reachable from ``schema``."""
    seen = seen if seen is not None else []
    fields = schema_fields(schema)
    if fields is None:
        for arg in typing.get_args(schema):
            _schemas(arg, seen)
        return seen
    if schema in seen:
        return seen
    seen.append(schema)
    for t in fields.values():
        _schemas(t, seen)
    return seen


@pytest.mark.parametrize("root", [Scenario, SweepSpec])
def test_every_numeric_field_declares_its_range(root):
    missing = []
    for schema in _schemas(root):
        checks = field_checks(schema)
        for name, t in schema_fields(schema).items():
            if _numeric(t) and not isinstance(checks.get(name), Range):
                missing.append(f"{schema.__name__}.{name}")
    assert not missing, missing


def test_every_default_lies_in_its_range():
    parse_checked(yaml_dump_typed(Scenario()), Scenario, "defaults")
    for path in SCENARIOS.glob("*.yaml"):
        parse_checked(path.read_text(), Scenario, str(path))


def test_string_choices_are_declared():
    checks = {**field_checks(Scenario().controller.__class__),
              **field_checks(Scenario().robot.__class__)}
    assert isinstance(checks["allocation"], OneOf)
    assert isinstance(checks["collision"], OneOf)


@pytest.mark.parametrize("text,value", [
    ("a: 1:30", "1:30"), ("a: 0x10", "0x10"), ("a: 0o17", "0o17"), ("a: 1_000", "1_000"),
    ("a: 010", 10), ("a: 1e-3", 1e-3), ("a: 21.0e6", 21.0e6), ("a: -.inf", -math.inf),
    ("a: yes", "yes"), ("a: on", "on"), ("a: true", True), ("a: 2001-12-14", "2001-12-14"),
])
def test_numbers_are_decimal_only(text, value):
    assert parse_yaml(text, "t")["a"] == value
    assert type(parse_yaml(text, "t")["a"]) is type(value)


def test_a_key_given_twice_is_an_error():
    with pytest.raises(ScenarioError, match="line 1.*duplicate key 'duration'"):
        parse_yaml("{duration: 1, duration: 2}", "t")
    with pytest.raises(ScenarioError, match="duplicate key 'kd'"):
        parse_yaml("controller:\n  balancer:\n    kd: 1\n    kd: 2\n", "t")


HOSTILE = [
    # values that used to reach Drake or numpy unchecked
    ("{controller: {model_error: {mass_scale: 0}}}", "controller.model_error.mass_scale"),
    ("{controller: {model_error: {mass_scale: -1}}}", "controller.model_error.mass_scale"),
    ("{controller: {model_error: {mass_scale: -.inf}}}", "controller.model_error.mass_scale"),
    ("{controller: {model_error: {com_offset: [0, 0]}}}", "controller.model_error.com_offset"),
    ("{controller: {model_error: {com_offset: [0, .nan, 0]}}}",
     "controller.model_error.com_offset[1]"),
    ("{robot: {contacts: [{body: l_foot, points: [{p_BS: [0, 0, 0]}]}, "
     "{body: l_foot, points: [{p_BS: [0.1, 0, 0]}]}]}}", "robot.contacts"),
    # nonsense that used to run and exit 0
    ("{controller: {state_noise: {position: .nan}}}", "controller.state_noise.position"),
    ("{controller: {state_noise: {velocity: -1}}}", "controller.state_noise.velocity"),
    ("{controller: {model_error: {mass_scale: .nan}}}", "controller.model_error.mass_scale"),
    ("{robot: {joint_groups: {legs: {actuator: {viscous_friction: .nan}}}}}",
     "robot.joint_groups.legs.actuator.viscous_friction"),
    ("{robot: {joint_groups: {legs: {actuator: {piston_area: -1}}}}}",
     "robot.joint_groups.legs.actuator.piston_area"),
    ("{robot: {joint_groups: {legs: {actuator: {moment_arm: .inf}}}}}",
     "robot.joint_groups.legs.actuator.moment_arm"),
    ("{robot: {joint_groups: {legs: {actuator: {valve_flow: -1e-4}}}}}",
     "robot.joint_groups.legs.actuator.valve_flow"),
    ("{robot: {joint_groups: {legs: {hold_stiffness: -1}}}}",
     "robot.joint_groups.legs.hold_stiffness"),
    ("{robot: {joint_groups: {legs: {hold_damping: .inf}}}}",
     "robot.joint_groups.legs.hold_damping"),
    ("{controller: {support_schedule: [{start: 0, held_joints: {l_knee: .nan}}]}}",
     "controller.support_schedule[0].held_joints.l_knee"),
    ("{controller: {torque_servo: {bandwidth_hz: .nan}}}",
     "controller.torque_servo.bandwidth_hz"),
    ("{controller: {torque_servo: {delay_ticks: -1}}}", "controller.torque_servo.delay_ticks"),
    # YAML surprises
    ("{duration: 1, duration: 2}", "duplicate key 'duration'"),
    ("{duration: 1:30}", "duration"),
    ("{duration: 0x10}", "duration"),
    ("{controller: null}", "controller"),
    ("{robot: {joint_groups: {extra: {joints: [l_knee]}}}}", "l_knee"),
    ("{simulator_config: {accuracy: -1}}", "simulator_config.accuracy"),
    ("{simulator_config: {start_time: 1}}", "simulator_config.start_time"),
    ("{plant_config: {time_step: 0}}", "plant_config.time_step"),
    ("{plant_config: {penetration_allowance: .nan}}", "plant_config.penetration_allowance"),
    ("{plant_config: {contact_model: magic}}", "plant_config.contact_model"),
    ("{controller: {support_schedule: [{start: 1}, {start: 0.5}]}}",
     "controller.support_schedule"),
    # durations that cannot finish
    ("{duration: 1e9}", "duration"),
    ("{duration: 86401}", "duration"),
    ("{duration: .inf}", "duration"),
    # steps so small the run cannot finish (and its first progress line never comes)
    ("{plant_config: {time_step: 1e-300}}", "plant_config.time_step' is 1e-300 s: 1e+301 steps"),
    ("{controller: {period: 1e-12}}", "controller.period"),
    ("{report: {sample_period: 1e-9}}", "report.sample_period"),
]


@pytest.mark.parametrize("text,key", HOSTILE)
def test_hostile_value_is_one_line_before_anything_runs(capsys, monkeypatch, text, key):
    import hyon.sim.run

    def no_simulation(**_):
        raise AssertionError("a simulation started")

    monkeypatch.setattr(hyon.sim.run, "run", no_simulation)
    code = main(["run", STAND, "--quiet", "--scenario-text", text])
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("hyon: error: "), err
    assert key in lines[0], lines[0]


def test_a_symlink_loop_as_model_is_one_line(tmp_path, capsys):
    loop = tmp_path / "loop.urdf"
    loop.symlink_to(tmp_path / "loop.urdf")
    code = main(["run", STAND, "--quiet", "--scenario-text",
                 f"{{robot: {{model: {loop}}}}}"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "--scenario-text" in err and "robot.model" in err


def test_a_run_longer_than_a_minute_starts_with_its_wall_time(capsys):
    # pushed over at once, so the run stops after its first chunk
    code = main(["run", STAND, "--quiet", "--scenario-text",
                 "{duration: 61, pushes: [{body: pelvis, force: [4000, 0, 0], "
                 "duration: 0.5}]}"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    first = captured.err.strip().splitlines()[0]
    assert first.startswith("hyon: 61 s simulated will take about"), captured.err
    assert "fell" in captured.out


@pytest.mark.parametrize("change,words", [
    (lambda text: re.sub(r'<mass value="[^"]*"', '<mass value="0"', text), "zero mass"),
    (lambda text: re.sub(r'<mass value="[^"]*"', '<mass value="-3"', text, count=1),
     "negative masses: pelvis (-3 kg)"),
])
def test_a_model_without_real_masses_is_one_line(tmp_path, capsys, change, words):
    shipped = SCENARIOS.parent / "models" / "hyon_humanoid" / "hyon_humanoid.urdf"
    model = tmp_path / "robot.urdf"
    model.write_text(change(shipped.read_text()))
    code = main(["run", STAND, "--quiet", "--scenario-text",
                 f"{{duration: 0.05, robot: {{model: {model}}}}}"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert words in err and "robot.model" in err, err


def _error_line(capsys, *argv) -> str:
    """The one line of the error ``hyon ARGV`` must end with."""
    try:
        code = main([*argv])
    except SystemExit as e:  # argparse's errors
        code = e.code
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("hyon: error: "), err
    return lines[0].removeprefix("hyon: error: ")


def _negative_mass_model(tmp_path):
    shipped = SCENARIOS.parent / "models" / "hyon_humanoid" / "hyon_humanoid.urdf"
    model = tmp_path / "robot.urdf"
    model.write_text(re.sub(r'<mass value="[^"]*"', '<mass value="-3"', shipped.read_text(),
                            count=1))
    return model


def test_a_model_content_error_names_the_model_file_and_who_named_it(tmp_path, capsys):
    model = _negative_mass_model(tmp_path)
    line = _error_line(capsys, "run", STAND, "--quiet", "--scenario-text",
                       f"{{robot: {{model: {model}}}}}")
    assert line.startswith(f"{model} (key 'robot.model' of --scenario-text): declares "
                           "negative masses: pelvis (-3 kg)"), line
    assert "stand.yaml" not in line, line
    # named by a scenario file: that file is the one that named it
    scenario = tmp_path / "s.yaml"
    scenario.write_text(f"base_scenario: {STAND}\nrobot: {{model: robot.urdf}}\n")
    line = _error_line(capsys, "run", str(scenario), "--quiet")
    assert line.startswith(f"{model} (key 'robot.model' of {scenario}): declares negative "
                           "masses"), line


def test_a_drake_parse_error_names_the_model_file_and_its_line(tmp_path, capsys):
    shipped = SCENARIOS.parent / "models" / "hyon_humanoid" / "hyon_humanoid.urdf"
    text = shipped.read_text()
    model = tmp_path / "bad.urdf"
    model.write_text(text.replace('<joint name="l_knee" type="revolute">',
                                  '<joint name="l_knee" type="bogus">'))
    line = _error_line(capsys, "run", STAND, "--quiet", "--scenario-text",
                       f"{{robot: {{model: {model}}}}}")
    number = next(i for i, s in enumerate(model.read_text().splitlines(), 1) if "bogus" in s)
    assert line.startswith(f"{model} (key 'robot.model' of --scenario-text): Drake cannot "
                           "parse"), line
    assert f"bad.urdf:{number}" in line and "bogus" in line and "stand.yaml" not in line, line


@pytest.mark.parametrize("text,key", [
    ("robot: {contacts: [{body: no_foot}]}", "robot.contacts[0].body"),
    ("robot: {floating_base: no_base}", "robot.floating_base"),
    ("robot: {initial_posture: {no_joint: 0.1}}", "robot.initial_posture.no_joint"),
    ("robot: {welds: [no_such_joint]}", "robot.welds[0]"),
    ("pushes: [{body: no_body, force: [1, 0, 0]}]", "pushes[0].body"),
    ("robot: {packages: {p: /no/such/folder}}", "robot.packages.p"),
])
def test_a_model_dependent_key_from_scenario_text_names_scenario_text(capsys, text, key):
    line = _error_line(capsys, "run", STAND, "--quiet", "--scenario-text",
                       f"{{duration: 0.05, {text}}}")
    assert line.startswith(f"--scenario-text: key '{key}'"), line
    assert "stand.yaml" not in line, line


def test_a_key_names_the_layer_of_the_chain_that_gave_it(tmp_path, capsys):
    base = tmp_path / "base.yaml"
    base.write_text(f"base_scenario: {STAND}\nrobot: {{initial_posture: {{no_joint: 0.1}}}}\n")
    top = tmp_path / "top.yaml"
    top.write_text("base_scenario: base.yaml\nrobot: {contacts: [{body: l_foot}, "
                   "{body: l_foot}]}\n")
    line = _error_line(capsys, "run", str(top), "--quiet")
    assert line.startswith(f"{top}: key 'robot.contacts'"), line  # the top's own key
    top.write_text("base_scenario: base.yaml\nduration: 0.05\n")
    line = _error_line(capsys, "run", str(top), "--quiet")
    assert line.startswith(f"{base}: key 'robot.initial_posture.no_joint'"), line


def test_the_layer_of_each_key_reaches_a_sweep_worker():
    import pickle

    from hyon.scenario.loading import read_scenario

    where = read_scenario(STAND, "{robot: {floating_base: x}}").where
    again = pickle.loads(pickle.dumps(where))
    assert str(again) == STAND and again.of("robot.floating_base") == "--scenario-text"
    assert again.of("robot.contacts[1].body") == STAND


def test_odd_scenario_paths_are_one_line_that_says_what_is_wrong(tmp_path, capsys):
    (tmp_path / "folder.yaml").mkdir()
    assert _error_line(capsys, "run", "") == \
        "the scenario path is empty; give a scenario file (.yaml)"
    assert _error_line(capsys, "run", str(tmp_path / "folder.yaml")) == \
        f"{tmp_path / 'folder.yaml'}: is a folder, not a scenario file"
    top = tmp_path / "top.yaml"
    top.write_text("base_scenario: folder.yaml\n")
    line = _error_line(capsys, "run", str(top))
    assert line.startswith(f"{top}: key 'base_scenario': a folder"), line
    # a cycle is the fault of the file whose base_scenario closes it
    (tmp_path / "a.yaml").write_text("base_scenario: b.yaml\n")
    (tmp_path / "b.yaml").write_text("base_scenario: a.yaml\n")
    line = _error_line(capsys, "run", str(tmp_path / "a.yaml"))
    assert line.startswith(f"{tmp_path / 'b.yaml'}: key 'base_scenario': "), line
    assert "makes a cycle" in line, line
    line = _error_line(capsys, "run", STAND, "--scenario-text", f"{{robot: {{model: {tmp_path}}}}}")
    assert line.startswith("--scenario-text: key 'robot.model': ") and "is a folder" in line
    assert ".urdf" in line, line


def test_base_scenario_in_scenario_text_is_refused_not_ignored(capsys):
    line = _error_line(capsys, "run", STAND, "--quiet", "--scenario-text",
                       "{base_scenario: other.yaml}")
    assert line.startswith("--scenario-text: key 'base_scenario': cannot be given here"), line


@pytest.mark.parametrize("text,words", [
    ("duration: 1\n\x00\n", "invalid YAML at character 13: '\\x00' is not allowed"),
    ("duration: " + "[" * 5000 + "]" * 5000 + "\n", "invalid YAML: nested too deeply"),
    ("duration: '" + "x" * 5000 + "'\n", "got 'xxxx"),
    ("x" * 1000 + ": 1\n", "unknown key 'xxxx"),  # (YAML allows keys to 1024)
])
def test_odd_yaml_is_one_short_line(tmp_path, capsys, text, words):
    path = tmp_path / "odd.yaml"
    path.write_text(text)
    line = _error_line(capsys, "run", str(path))
    assert line.startswith(f"{path}: ") and words in line, line
    assert len(line) < 600, line  # a huge value is cut short in the message


@pytest.mark.parametrize("argv", [
    ["run", STAND, "--report", "a.json", "--report", "b.json"],
    ["run", STAND, "--scenario-text", "{duration: 1}", "--scenario-text", "{}"],
    ["diagram", STAND, "-o", "a.svg", "--output", "b.svg"],
    ["results", "--only", "hip_push", "--only", "knee_push"],
])
def test_an_option_given_twice_is_refused_rather_than_the_first_dropped(capsys, argv):
    line = _error_line(capsys, *argv)
    assert "given twice; give it once" in line and "--help" in line, line


def test_argparse_errors_are_one_line(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["run", STAND, "--no-such-flag"])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and len(err.strip().splitlines()) == 1, err
    assert err.startswith("hyon: error: unrecognized arguments: --no-such-flag"), err


@pytest.mark.parametrize("argv,words", [
    (["diagram", STAND, "-o", "x.svg", "--depth", "99999999999999999999"],
     "--depth 99999999999999999999: must be in [1, 100]"),
    (["diagram", STAND, "-o", "x.svg", "--depth", "0"], "--depth 0: must be in [1, 100]"),
    (["diagram", STAND, "-o", "x.svg", "--meshcat"], "--meshcat: works only with --all"),
    (["run", STAND, "--realtime-rate", "-5"], "--realtime-rate -5: works only with --meshcat"),
    (["run", STAND, "--push-force", "300", "--html", "r.html"],
     "--push-force 300: works only with --meshcat"),
])
def test_a_flag_that_would_do_nothing_or_overflow_is_refused(tmp_path, monkeypatch, capsys,
                                                              argv, words):
    monkeypatch.chdir(tmp_path)
    line = _error_line(capsys, *argv)
    assert line.startswith(words), line
    assert list(tmp_path.iterdir()) == []  # refused before anything was written


SWEEPS = SCENARIOS / "sweeps"


@pytest.mark.parametrize("argv,words", [
    (["sweep", ""], "the sweep spec path is empty"),
    (["sweep", str(SCENARIOS)], f"{SCENARIOS}: is a folder, not a sweep file"),
    (["sweep", str(SWEEPS / "robustness.sweep.yaml"), "--out", ""],
     "--out '': the path is empty"),
    (["recovery-map", str(SWEEPS / "recovery_map.sweep.yaml"), "--png", ""],
     "--png '': the path is empty"),
    (["results", "--jobs", "0", "--only", "hip_push"], "--jobs 0: must be at least 1"),
    (["results", "--out", "", "--only", "hip_push"], "--out '': the path is empty"),
])
def test_empty_paths_and_no_jobs_are_refused_not_replaced_by_defaults(tmp_path, monkeypatch,
                                                                      capsys, argv, words):
    import hyon.sweep.cli

    def no_sweep(*_, **__):
        raise AssertionError("the sweep started")

    monkeypatch.setattr(hyon.sweep.cli, "run_sweep", no_sweep)
    monkeypatch.chdir(tmp_path)
    line = _error_line(capsys, *argv)
    assert line.startswith(words), line
    assert list(tmp_path.iterdir()) == []  # no default folder made either


def test_a_fifo_as_scenario_base_model_or_sweep_is_refused_unread(tmp_path, capsys):
    import os

    fifo = tmp_path / "pipe.yaml"
    os.mkfifo(fifo)  # reading it would block for ever
    model = tmp_path / "pipe.urdf"
    os.mkfifo(model)
    top = tmp_path / "top.yaml"
    top.write_text("base_scenario: pipe.yaml\n")
    assert _error_line(capsys, "run", str(fifo)) == \
        f"{fifo}: is not a regular file; give a scenario file"
    assert _error_line(capsys, "run", str(top)).startswith(
        f"{top}: key 'base_scenario': not a regular file")
    assert _error_line(capsys, "sweep", str(fifo)) == \
        f"{fifo}: is not a regular file; give a sweep file"
    line = _error_line(capsys, "run", STAND, "--scenario-text", f"{{robot: {{model: {model}}}}}")
    assert line.startswith(f"--scenario-text: key 'robot.model': {model} is not a regular file")


def test_base_scenario_set_by_a_sweep_is_refused_not_dropped(tmp_path, capsys):
    spec = tmp_path / "s.sweep.yaml"
    spec.write_text(f"scenario: {STAND}\nduration: 0.05\naxes:\n  - name: b\n"
                    "    key: base_scenario\n    values: [other.yaml]\n")
    line = _error_line(capsys, "sweep", str(spec), "--dry-run")
    assert line.startswith(f"{spec}: key 'base_scenario' cannot be set by a sweep"), line


@pytest.mark.parametrize("axis,template,words", [
    ("{name: base, key: robot.floating_base, values: [pelvis, nope]}", "",
     "run base=nope: key 'robot.floating_base': unknown body 'nope'; closest of the model's"),
    ("{name: j, values: [torso_flexion, torso_flexon]}",
     "robot: {joint_groups: {torso: {joints: [torso_rotation, torso_adduction, ${j}]}}}",
     "run kd=5.0, j=torso_flexon: key 'robot.joint_groups.torso.joints': unknown joint "
     "'torso_flexon'; closest of the model's 34 joints: torso_flexion"),
    ("{name: body, values: [pelvis, torso, nope]}",
     "pushes: [{body: '${body}', force: [0, 1, 0], start: 0.5, duration: 0.01}]",
     "run kd=5.0, body=nope: key 'pushes[0].body': unknown body 'nope'"),
    ("{name: trunk, values: [torso, nope]}",
     "controller: {trunk: {enabled: true, body: '${trunk}'}}",
     "run kd=5.0, trunk=nope: key 'controller.trunk.body'"),
])
def test_a_value_the_model_lacks_is_refused_before_any_run(tmp_path, monkeypatch, capsys,
                                                           axis, template, words):
    """Names the robot model lacks are only found as a run is built: every
    distinct model configuration is built before the first run starts."""
    import hyon.sweep.cli

    def no_sweep(*_, **__):
        raise AssertionError("the sweep started")

    monkeypatch.setattr(hyon.sweep.cli, "run_sweep", no_sweep)
    spec = tmp_path / "s.sweep.yaml"
    kd = "{name: kd, key: controller.balancer.kd, values: [5, 10]}"
    axes = f"[{axis}]" if "robot.floating_base" in axis else f"[{kd}, {axis}]"
    spec.write_text(f"scenario: {STAND}\nduration: 0.05\naxes: {axes}\n"
                    f"template: {json.dumps(template)}\n")  # JSON strings are YAML
    monkeypatch.chdir(tmp_path)
    line = _error_line(capsys, "sweep", str(spec))
    assert line.startswith(f"{spec} {words}"), line
    assert list(tmp_path.iterdir()) == [spec]  # no output folder made


def test_jobs_bound_is_four_per_usable_cpu():
    import os

    from hyon.sweep.jobs import check_jobs, max_jobs

    assert max_jobs() == 4 * len(os.sched_getaffinity(0))
    check_jobs(max_jobs())  # the bound itself is allowed
    with pytest.raises(ScenarioError, match=rf"--jobs {max_jobs() + 1}: at most {max_jobs()}"):
        check_jobs(max_jobs() + 1)


@pytest.mark.parametrize("command", [
    ["sweep", str(SCENARIOS / "sweeps" / "robustness.sweep.yaml")],
    ["recovery-map", str(SCENARIOS / "sweeps" / "recovery_map.sweep.yaml")],
    ["results", "--only", "hip_push"],
])
def test_too_many_jobs_are_refused_with_the_bound(tmp_path, monkeypatch, capsys, command):
    import os

    import hyon.sweep.cli

    def no_sweep(*_, **__):
        raise AssertionError("the sweep started")

    monkeypatch.setattr(hyon.sweep.cli, "run_sweep", no_sweep)
    monkeypatch.chdir(tmp_path)
    cpus = len(os.sched_getaffinity(0))
    line = _error_line(capsys, *command, "--jobs", "100000", "--out", str(tmp_path / "out"))
    assert line == (f"--jobs 100000: at most {4 * cpus} (4 per CPU this process may use, "
                    f"of which there are {cpus})"), line
    assert list(tmp_path.iterdir()) == []
