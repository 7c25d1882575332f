"""Loading scenario files, with errors a user can act on.

Each layer (the ``base_scenario`` chain, the file, ``--scenario-text``) is
parsed and checked against the schema and its declared ranges by
``hyon.scenario.yaml_schema``; then ``yaml_load_typed`` builds the dataclasses, and the
checks that relate several keys run here. Checks that need the robot model
come when it is loaded (``hyon.model.loader``).

The loading result (``read_scenario``) carries the files it read, so that no
output may replace one of them (hyon.outputs), and which layer gave each key
(``hyon.scenario.errors.Where``), so that an error names the layer that gave the key.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from hyon.model.feet import check_distinct_points
from hyon.model.packages import check_model_sources, validate_robot_keys
from hyon.scenario.contacts import check_contact_faces
from hyon.scenario.errors import ScenarioError, Where
from hyon.scenario.limits import MAX_DURATION_S
from hyon.scenario.schema import Scenario
from hyon.scenario.yaml_schema import load_typed, parse_checked, require


def _absolute(folder: Path, path: str) -> str:
    """``path`` relative to ``folder``, symlinks resolved where they can be (a
    symlink loop, or a name with a NUL byte, stays as written and fails where
    the model is opened)."""
    try:
        return str((folder / path).resolve())
    except (OSError, RuntimeError, ValueError):
        return str(folder.absolute() / path)


def absolutize_paths(data: dict, folder: Path) -> dict:
    """Relative model paths in a layer are relative to that layer's file."""
    robot = data.get("robot")
    if isinstance(robot, dict):
        model = robot.get("model")
        if isinstance(model, str) and model and "://" not in model:
            robot["model"] = _absolute(folder, model)
        packages = robot.get("packages")
        if isinstance(packages, dict):
            robot["packages"] = {k: _absolute(folder, v) if isinstance(v, str) and v
                                 and "://" not in v else v for k, v in packages.items()}
        paths = robot.get("package_paths")
        if isinstance(paths, list):
            robot["package_paths"] = [_absolute(folder, p) if isinstance(p, str) else p
                                      for p in paths]
    return data


def read_text(path: Path, where: str) -> str:
    try:
        return path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(f"{where}: cannot read: {e}") from None


def _file_layers(path: Path, chain: tuple[Path, ...] = ()) -> list[tuple[dict, str, Path]]:
    """The file's YAML after the layers of its ``base_scenario`` chain, each
    with its name in messages and its path."""
    where = str(path)
    # an error in finding the file is the referring file's, at its key
    at = f"{chain[-1]}: key 'base_scenario': " if chain else f"{path}: "
    try:
        is_file, is_dir, exists = path.is_file(), path.is_dir(), path.exists()
        resolved = path.resolve()
    except (OSError, RuntimeError, ValueError) as e:  # a symlink loop, a NUL byte
        why = getattr(e, "strerror", None) or e  # the path once, not three times
        raise ScenarioError(f"{at}cannot open{f' {path}' if chain else ''}: {why}") from None
    if is_dir:
        raise ScenarioError(f"{at}{'' if chain else 'is '}a folder"
                            f"{f' ({path})' if chain else ''}, not a scenario file")
    if exists and not is_file:  # a FIFO or a device: never read (it could block)
        raise ScenarioError(f"{at}{'' if chain else 'is '}not a regular file"
                            f"{f' ({path})' if chain else ''}; give a scenario file")
    if not is_file:
        raise ScenarioError(f"{at}no such {'file' if chain else 'scenario file'}"
                            f"{f' {path}' if chain else ''}")
    if resolved in chain:
        raise ScenarioError(f"{at}{path} makes a cycle (it is already in the chain)")
    data = absolutize_paths(parse_checked(read_text(path, where), Scenario, where),
                            path.parent)
    layers = []
    base = data.pop("base_scenario", "")
    if base:
        layers = _file_layers(path.parent / base, (*chain, resolved))
    return [*layers, (data, where, path)]


def _origins(data: dict, where: str, origins: dict[str, str], prefix: str = "") -> None:
    """Records ``where`` as the origin of every value ``data`` gives (a
    mapping's entries one by one, as layers merge them; a list whole)."""
    for k, v in data.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and v:
            _origins(v, where, origins, f"{key}.")
        else:
            origins[key] = where


@dataclass(frozen=True)
class LoadedScenario:
    """A validated scenario, with ``where`` (its name in messages, knowing
    which layer gave each key) and ``inputs``: every file the loading read,
    the scenario file first, then its ``base_scenario`` chain, then the
    robot model."""

    scenario: Scenario
    where: Where
    inputs: tuple[Path, ...]


def read_scenario(filename: str | Path, scenario_text: str = "{}",
                  text_where: str = "--scenario-text") -> LoadedScenario:
    """The scenario in ``filename`` (after its ``base_scenario``, if any) with
    ``scenario_text`` (YAML) layered over it, validated. Raises ScenarioError
    on any bad input; ``text_where`` names the text in its messages."""
    if not str(filename):  # Path("") would be the current folder
        raise ScenarioError("the scenario path is empty; give a scenario file (.yaml)")
    path = Path(filename)
    layers = _file_layers(path)
    text_data = absolutize_paths(parse_checked(scenario_text, Scenario, text_where),
                                 Path.cwd())
    if text_data.get("base_scenario"):
        raise ScenarioError(f"{text_where}: key 'base_scenario': cannot be given here; "
                            "give it in the scenario file, or name the base file as the "
                            "scenario")
    text_data.pop("base_scenario", None)
    origins: dict[str, str] = {}
    scenario = Scenario()
    for data, where in [*((d, w) for d, w, _ in layers), (text_data, text_where)]:
        scenario = load_typed(Scenario, data, where, defaults=scenario)
        _origins(data, where, origins)
    where = Where(str(path), origins)
    validate_settings(scenario, where)
    validate_robot_keys(scenario.robot, where)
    model = check_model_sources(scenario.robot, path.parent, where)
    return LoadedScenario(scenario, where, (*(p for _, _, p in reversed(layers)), model))


def load_scenario(filename: str | Path, scenario_text: str = "{}",
                  text_where: str = "--scenario-text") -> Scenario:
    """The validated scenario alone (``read_scenario``)."""
    return read_scenario(filename, scenario_text, text_where).scenario


# The most steps of any one clock a run may take: the longest run (a day)
# at the default 1 kHz. A tiny step is a run that cannot finish, and its first
# progress chunk (and the wall-time estimate) would never come.
MAX_STEPS = MAX_DURATION_S / 0.001


def validate_settings(scenario: Scenario, where: str) -> None:
    """The checks that relate several keys or need a value given; each key's
    own range was checked as its layer was read. Each error names the layer
    that gave its key (``require``)."""
    robot = scenario.robot
    require(bool(robot.model), where, "robot.model",
            "is required (a URDF, SDFormat or MJCF file)")
    require(bool(robot.floating_base), where, "robot.floating_base",
            "is required (the name of the base body)")
    require(len(robot.contacts) > 0, where, "robot.contacts",
            "must list at least one contact body")
    for i, contact in enumerate(robot.contacts):
        key = f"robot.contacts[{i}]"
        require(bool(contact.body), where, f"{key}.body", "is required")
    labels = [c.name or c.body for c in robot.contacts]
    duplicates = sorted({label for label in labels if labels.count(label) > 1})
    require(not duplicates, where, "robot.contacts",
            f"names {duplicates[0] if duplicates else ''!r} twice: give each contact "
            "its own name")
    group_of: dict[str, str] = {}
    for name, group in robot.joint_groups.items():
        for joint in group.joints:
            require(joint not in group_of, where, f"robot.joint_groups.{name}.joints",
                    f"lists {joint!r}, which joint group {group_of.get(joint)!r} already has; "
                    "a joint belongs to one group")
            group_of[joint] = name
    for i, push in enumerate(scenario.pushes):
        require(bool(push.body), where, f"pushes[{i}].body", "is required")
    starts = [p.start for p in scenario.controller.support_schedule]
    require(starts == sorted(starts), where, "controller.support_schedule",
            f"phases must start in time order, got starts {starts}")
    for key, step in (("plant_config.time_step", scenario.plant_config.time_step),
                      ("controller.period", scenario.controller.period),
                      ("report.sample_period", scenario.report.sample_period)):
        steps = scenario.duration / step
        require(steps <= MAX_STEPS, where, key,
                f"is {step:g} s: {steps:.3g} steps of the {scenario.duration:g} s run; at most "
                f"{MAX_STEPS:.3g} (a day at 1 kHz): give a longer step or a shorter duration")
    for i, contact in enumerate(robot.contacts):
        names = [p.name for p in contact.points if p.name]
        twice = sorted({n for n in names if names.count(n) > 1})
        require(not twice, where, f"robot.contacts[{i}].points",
                f"names {twice[0] if twice else ''!r} twice; valid: one name per point")
    check_distinct_points(robot, where)
    names = [box.name for box in scenario.scene.boxes]
    for i, name in enumerate(names):
        require(bool(name.strip()), where, f"scene.boxes[{i}].name",
                "is required (it names the box in Meshcat and in messages)")
        require(name not in names[:i], where, f"scene.boxes[{i}].name",
                f"gives {name!r} to a second box; give each box a name of its own")
    check_contact_faces(scenario, where)
