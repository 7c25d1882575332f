"""Loading scenario files, with errors a user can act on.

The YAML is first checked against the schema (unknown keys, wrong types) so
every mistake becomes one line naming the file, the key and the valid
choices; only then does ``yaml_load_typed`` build the dataclasses.
"""

from __future__ import annotations

import dataclasses as dc
import math
import re
import typing
from pathlib import Path

import yaml
from pydrake.common.yaml import yaml_load_typed

from hyon.errors import ScenarioError, choices
from hyon.packages import check_model_sources, validate_robot_keys
from hyon.scenario import (
    BASE_ANGLES,
    COLLISION_MODES,
    CONTACT_MODELS,
    DISCRETE_CONTACT_APPROXIMATIONS,
    PLOT_AXES,
    Scenario,
)
from systems.allocator import ALLOCATION_METHODS


def schema_fields(schema) -> dict[str, typing.Any] | None:
    """Field name -> type for dataclasses and Drake's bound config structs."""
    if dc.is_dataclass(schema):
        hints = typing.get_type_hints(schema)
        return {f.name: hints[f.name] for f in dc.fields(schema)}
    drake_fields = getattr(schema, "__fields__", None)
    if drake_fields is not None:
        return {f.name: f.type for f in drake_fields}
    return None


_TYPE_NAMES = {float: "a number", int: "an integer", str: "a string", bool: "true or false"}


def _check_node(node, schema, key: str, where: str) -> None:
    """Raises ScenarioError for the first node that does not fit the schema."""
    origin = typing.get_origin(schema)
    args = typing.get_args(schema)
    if origin is typing.Union:
        if node is None and type(None) in args:
            return
        schema = next(a for a in args if a is not type(None))
        return _check_node(node, schema, key, where)
    label = key or "(top level)"
    if origin in (list, list):
        if not isinstance(node, list):
            raise ScenarioError(f"{where}: key '{label}' must be a list")
        for i, item in enumerate(node):
            _check_node(item, args[0], f"{key}[{i}]", where)
        return
    if origin in (dict, dict):
        if not isinstance(node, dict):
            raise ScenarioError(f"{where}: key '{label}' must be a mapping")
        for k, item in node.items():
            _check_node(item, args[1], f"{key}.{k}" if key else str(k), where)
        return
    fields = schema_fields(schema)
    if fields is not None:
        if node is None:
            return
        if not isinstance(node, dict):
            raise ScenarioError(
                f"{where}: key '{label}' must be a mapping with keys: {choices(fields)}")
        for k, item in node.items():
            if k not in fields:
                raise ScenarioError(
                    f"{where}: unknown key '{f'{key}.{k}' if key else k}'; "
                    f"valid keys{' of ' + repr(key) if key else ''}: {choices(fields)}")
            _check_node(item, fields[k], f"{key}.{k}" if key else str(k), where)
        return
    if schema is float:
        ok = isinstance(node, int | float) and not isinstance(node, bool)
    elif schema is int:
        ok = isinstance(node, int) and not isinstance(node, bool)
    elif schema is bool:
        ok = isinstance(node, bool)
    elif schema is str:
        ok = isinstance(node, str)
    else:
        ok = True
    if not ok:
        raise ScenarioError(
            f"{where}: key '{label}' must be {_TYPE_NAMES.get(schema, schema)}, "
            f"got {node!r}")


class _Yaml12Loader(yaml.SafeLoader):
    """PyYAML's safe loader, reading floats as YAML 1.2 (and Drake) do:
    ``21.0e6`` and ``1e-3`` are numbers, not strings."""


_Yaml12Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?$"
               r"|^[-+]?\.(inf|Inf|INF)$|^\.(nan|NaN|NAN)$"),
    list("-+0123456789."))


def _parse_yaml(text: str, where: str):
    try:
        data = yaml.load(text, Loader=_Yaml12Loader)  # noqa: S506 (a safe loader)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(e, "problem", None) or "malformed YAML"
        raise ScenarioError(f"{where}: invalid YAML{at}: {problem}") from None
    except (ValueError, OverflowError, RecursionError) as e:  # e.g. an escape out of range
        raise ScenarioError(f"{where}: invalid YAML: {type(e).__name__}: {e}") from None
    if data is None:
        data = {}
    _check_node(data, Scenario, "", where)
    return data


def _absolutize_paths(data: dict, folder: Path) -> dict:
    """Relative model paths in a layer are relative to that layer's file."""
    robot = data.get("robot")
    if isinstance(robot, dict):
        model = robot.get("model")
        if isinstance(model, str) and model and "://" not in model:
            robot["model"] = str((folder / model).resolve())
        packages = robot.get("packages")
        if isinstance(packages, dict):
            robot["packages"] = {k: str((folder / v).resolve()) if isinstance(v, str) and v
                                 and "://" not in v else v for k, v in packages.items()}
        paths = robot.get("package_paths")
        if isinstance(paths, list):
            robot["package_paths"] = [str((folder / p).resolve()) if isinstance(p, str) else p
                                      for p in paths]
    return data


def _file_layers(path: Path, chain: tuple[Path, ...] = ()) -> list[tuple[dict, str]]:
    """The file's YAML after the layers of its ``base_scenario`` chain."""
    where = str(path)
    if not path.is_file():
        if chain:
            raise ScenarioError(f"{chain[-1]}: key 'base_scenario': no such file {path}")
        raise ScenarioError(f"{path}: no such scenario file")
    if path.resolve() in chain:
        raise ScenarioError(f"{where}: key 'base_scenario' makes a cycle")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(f"{where}: cannot read: {e}") from None
    data = _absolutize_paths(_parse_yaml(text, where), path.parent)
    layers = []
    base = data.pop("base_scenario", "")
    if base:
        layers = _file_layers(path.parent / base, (*chain, path.resolve()))
    return [*layers, (data, where)]


def load_scenario(filename: str | Path, scenario_text: str = "{}",
                  text_where: str = "--scenario-text") -> Scenario:
    """The scenario in ``filename`` (after its ``base_scenario``, if any) with
    ``scenario_text`` (YAML) layered over it, validated. Raises ScenarioError
    on any bad input; ``text_where`` names the text in its messages."""
    path = Path(filename)
    layers = _file_layers(path)
    text_data = _absolutize_paths(_parse_yaml(scenario_text, text_where), Path.cwd())
    text_data.pop("base_scenario", None)
    layers.append((text_data, text_where))
    scenario = Scenario()
    for data, where in layers:
        try:
            scenario = yaml_load_typed(schema=Scenario, data=yaml.safe_dump(data),
                                       defaults=scenario)
        except Exception as e:  # the schema check above should leave nothing here
            raise ScenarioError(f"{where}: {' '.join(str(e).split())}") from None
    validate_settings(scenario, str(path))
    validate_drake_settings(scenario, str(path))
    validate_robot_keys(scenario.robot, str(path))
    model_where, packages_where = (next(
        (w for d, w in reversed(layers) if key in (d.get("robot") or {})), str(path))
        for key in ("model", "packages"))
    check_model_sources(scenario.robot, path.parent, model_where, packages_where)
    return scenario


def _require(ok: bool, where: str, key: str, message: str) -> None:
    if not ok:
        raise ScenarioError(f"{where}: key '{key}' {message}")


def _positive(value: float) -> bool:
    return math.isfinite(value) and value > 0.0


def _finite(values) -> bool:
    return all(math.isfinite(v) for v in values)


def validate_settings(scenario: Scenario, where: str) -> None:
    """Checks that need no robot model (those come when it is loaded)."""
    _require(_positive(scenario.duration), where, "duration",
             f"must be a positive number of seconds, got {scenario.duration}")
    pc = scenario.plant_config
    _require(_positive(pc.time_step), where, "plant_config.time_step",
             f"must be positive (a discrete plant), got {pc.time_step}")
    _require(pc.contact_model in CONTACT_MODELS, where, "plant_config.contact_model",
             f"is {pc.contact_model!r}; valid choices: {choices(CONTACT_MODELS)}")
    _require(pc.discrete_contact_approximation in DISCRETE_CONTACT_APPROXIMATIONS, where,
             "plant_config.discrete_contact_approximation",
             f"is {pc.discrete_contact_approximation!r}; valid choices: "
             f"{choices(DISCRETE_CONTACT_APPROXIMATIONS)}")
    robot = scenario.robot
    _require(bool(robot.model), where, "robot.model", "is required (a URDF or SDFormat file)")
    _require(bool(robot.floating_base), where, "robot.floating_base",
             "is required (the name of the base body)")
    _require(robot.collision in COLLISION_MODES, where, "robot.collision",
             f"is {robot.collision!r}; valid choices: {choices(COLLISION_MODES)}")
    _require(_positive(robot.contact_sphere_radius), where, "robot.contact_sphere_radius",
             "must be positive")
    _require(len(robot.contacts) > 0, where, "robot.contacts",
             "must list at least one contact body with its points")
    for i, contact in enumerate(robot.contacts):
        key = f"robot.contacts[{i}]"
        _require(bool(contact.body), where, f"{key}.body", "is required")
        for j, point in enumerate(contact.points):
            _require(len(point.p_BS) == 3 and _finite(point.p_BS), where,
                     f"{key}.points[{j}].p_BS", f"must be 3 finite numbers, got {point.p_BS}")
    _require(len(robot.base_xy) == 2 and _finite(robot.base_xy), where, "robot.base_xy",
             "must be 2 finite numbers")
    _require(_finite(robot.initial_posture.values()), where, "robot.initial_posture",
             "must hold finite angles")
    for name, group in robot.joint_groups.items():
        for attr in ("damping", "posture_stiffness"):
            value = getattr(group, attr)
            _require(math.isfinite(value) and value >= 0.0, where,
                     f"robot.joint_groups.{name}.{attr}", f"must be >= 0, got {value}")
    c = scenario.controller
    _require(_positive(c.period), where, "controller.period", "must be positive")
    _require(c.allocation in ALLOCATION_METHODS, where, "controller.allocation",
             f"is {c.allocation!r}; valid choices: {choices(ALLOCATION_METHODS)}")
    _require(_positive(c.friction_coefficient), where, "controller.friction_coefficient",
             "must be positive")
    _require(math.isfinite(c.cop_margin) and c.cop_margin >= 0.0, where,
             "controller.cop_margin", "must be >= 0")
    for attr in ("kp", "kd"):
        value = getattr(c.balancer, attr)
        _require(math.isfinite(value) and value >= 0.0, where,
                 f"controller.balancer.{attr}", f"must be >= 0, got {value}")
    bw = c.torque_servo.bandwidth_hz
    _require(bw > 0.0 and not math.isnan(bw), where, "controller.torque_servo.bandwidth_hz",
             f"must be positive (or .inf), got {bw}")
    _require(_positive(scenario.ground.friction), where, "ground.friction", "must be positive")
    for i, push in enumerate(scenario.pushes):
        key = f"pushes[{i}]"
        _require(bool(push.body), where, f"{key}.body", "is required")
        _require(len(push.force) == 3 and _finite(push.force), where, f"{key}.force",
                 "must be 3 finite numbers [N]")
        _require(len(push.p_BQ) == 3 and _finite(push.p_BQ), where, f"{key}.p_BQ",
                 "must be 3 finite numbers [m]")
        _require(math.isfinite(push.start) and push.start >= 0.0, where, f"{key}.start",
                 "must be >= 0")
        _require(_positive(push.duration), where, f"{key}.duration", "must be positive")
    r = scenario.report
    _require(_positive(r.sample_period), where, "report.sample_period", "must be positive")
    _require(math.isfinite(r.settle_time) and r.settle_time >= 0.0, where,
             "report.settle_time", "must be >= 0")
    _require(_positive(r.settle_tolerance), where, "report.settle_tolerance",
             "must be positive [m]")
    for i, step in enumerate(scenario.ground.steps):
        key = f"ground.steps[{i}]"
        _require(len(step.center) == 3 and _finite(step.center), where, f"{key}.center",
                 "must be 3 finite numbers [m]")
        _require(len(step.size) == 3 and all(_positive(v) for v in step.size), where,
                 f"{key}.size", "must be 3 positive numbers [m]")
    for i, door in enumerate(scenario.ground.trapdoors):
        key = f"ground.trapdoors[{i}]"
        _require(len(door.top_center) == 3 and all(abs(v) <= 1.0e3 for v in door.top_center),
                 where, f"{key}.top_center", "must be 3 numbers within 1000 m")
        _require(len(door.size) == 3 and all(_positive(v) and v <= 100.0 for v in door.size),
                 where, f"{key}.size", "must be 3 positive numbers, at most 100 [m]")
        _require(math.isfinite(door.drop_time) and door.drop_time >= 0.0, where,
                 f"{key}.drop_time", "must be >= 0 [s]")
        _require(_positive(door.depth) and door.depth <= 10.0, where, f"{key}.depth",
                 "must be positive, at most 10 [m]")
    plot = scenario.plot
    _require(plot.axis in PLOT_AXES, where, "plot.axis",
             f"is {plot.axis!r}; valid choices: {choices(PLOT_AXES)}")
    _require(plot.base_angle in BASE_ANGLES, where, "plot.base_angle",
             f"is {plot.base_angle!r}; valid choices: {choices(BASE_ANGLES)}")


MAX_FRICTION = 1.0e3  # larger coefficients overflow Drake's combined friction
MAX_DELAY_TICKS = 10_000


def validate_drake_settings(scenario: Scenario, where: str) -> None:
    """Values Drake would reject with an exception (or an abort) of its own."""
    from pydrake.systems.analysis import GetIntegrationSchemes

    seed = getattr(scenario, "random_seed", 0)
    _require(0 <= seed < 2 ** 32, where, "random_seed", f"must be in [0, 2^32), got {seed}")
    sc = scenario.simulator_config
    schemes = GetIntegrationSchemes()
    _require(sc.integration_scheme in schemes, where, "simulator_config.integration_scheme",
             f"is {sc.integration_scheme!r}; valid choices: {choices(schemes)}")
    for attr in ("max_step_size", "accuracy"):
        _require(_positive(getattr(sc, attr)), where, f"simulator_config.{attr}",
                 f"must be positive, got {getattr(sc, attr)}")
    _require(sc.start_time == 0.0, where, "simulator_config.start_time",
             f"must be 0 (runs start at t = 0), got {sc.start_time}")
    _require(math.isfinite(sc.target_realtime_rate) and sc.target_realtime_rate >= 0.0, where,
             "simulator_config.target_realtime_rate", "must be >= 0 (0: as fast as possible)")
    pc = scenario.plant_config
    for attr in ("penetration_allowance", "stiction_tolerance"):
        _require(_positive(getattr(pc, attr)), where, f"plant_config.{attr}",
                 f"must be positive, got {getattr(pc, attr)}")
    _require(math.isfinite(pc.sap_near_rigid_threshold) and pc.sap_near_rigid_threshold >= 0,
             where, "plant_config.sap_near_rigid_threshold", "must be >= 0")
    representations = ("polygon", "triangle")
    _require(pc.contact_surface_representation in representations, where,
             "plant_config.contact_surface_representation",
             f"is {pc.contact_surface_representation!r}; valid choices: "
             f"{choices(representations)}")
    robot = scenario.robot
    _require(math.isfinite(robot.base_yaw), where, "robot.base_yaw", "must be finite [rad]")
    _require(robot.default_effort_limit > 0.0, where, "robot.default_effort_limit",
             f"must be positive [N m], got {robot.default_effort_limit}")
    _require(scenario.ground.friction <= MAX_FRICTION, where, "ground.friction",
             f"must be at most {MAX_FRICTION:g}, got {scenario.ground.friction}")
    r = scenario.report
    _require(0.0 <= r.fall_height_fraction <= 1.0, where, "report.fall_height_fraction",
             f"must be in [0, 1], got {r.fall_height_fraction}")
    _require(_positive(r.fall_tilt), where, "report.fall_tilt", "must be positive [rad]")
    servo = scenario.controller.torque_servo
    delay = getattr(servo, "delay_ticks", 0)
    _require(0 <= delay <= MAX_DELAY_TICKS, where, "controller.torque_servo.delay_ticks",
             f"must be in [0, {MAX_DELAY_TICKS}], got {delay}")
    pressure = getattr(servo, "supply_pressure", 1.0)
    _require(_positive(pressure), where, "controller.torque_servo.supply_pressure",
             f"must be positive [Pa], got {pressure}")
    noise = getattr(servo, "sensor_noise", 0.0)
    _require(math.isfinite(noise) and noise >= 0.0, where,
             "controller.torque_servo.sensor_noise", f"must be >= 0 [N m], got {noise}")
