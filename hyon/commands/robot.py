"""``hyon robot MODEL``: what a user needs to write a scenario for a model,
and with ``-o`` a starter scenario that stands.

The model is loaded the way a scenario loads it (packages, mimic joints,
actuators, sole geometry) and analysed on the finalized plant
(``hyon.model.survey``): mass, height, free root bodies, joints with their
limits and effort limits, feet and their sole points, and a slightly bent
standing posture whose CoM is over the centre of the feet.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import math
import os
import re
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import PackageMap
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant, MultibodyPlantConfig
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import DiagramBuilder

from hyon import outputs
from hyon.model.feet import sole_points
from hyon.model.joints import actuate_joints
from hyon.model.packages import (
    DIST_SCHEME,
    discover_by_folder_name,
    populate_packages,
    resolve_model_path,
)
from hyon.model.parsing import add_couplers, parse_model
from hyon.model.standing_checks import STATIC_TORQUE_MARGIN, static_torques
from hyon.model.survey import (
    KNEE_BEND,
    Foot,
    com_offset,
    find_feet,
    find_leg,
    joint_groups,
    outside_limits,
    posture_within_limits,
    standing_posture,
    survey,
)
from hyon.scenario.errors import ScenarioError
from hyon.scenario.loading import read_scenario
from hyon.scenario.schema import ContactBody, ControllerConfig, Robot
from systems.kinematics import ContactSet

GRAVITY = 9.81  # [m/s^2] for omega in the summary
SCENARIO_SUFFIXES = (".yaml", ".yml")


@dataclass
class LoadedModel:
    plant: MultibodyPlant  # finalized
    instance: ModelInstanceIndex
    path: Path
    packages: dict[str, str]  # package name -> folder, as resolved
    sole_points: dict[str, np.ndarray | None]  # body -> p_BS of its box/sphere soles
    notes: list[str] = field(default_factory=list)  # what the loader changed
    package_names: list[str] = field(default_factory=list)  # used by the model's URLs


def _package_names(path: Path) -> list[str]:
    """The package names the model's package:// URLs use, in order."""
    text = path.read_text(errors="replace")
    return list(dict.fromkeys(re.findall(r"package://([^/\s\"'<>]+)/", text)))


def distribution_package(name: str, rest: str) -> str | None:
    """``dist://NAME/PATH`` for the shallowest folder called ``name`` holding
    the file ``rest`` that an installed Python distribution of the same name
    installed, else None."""
    try:
        files = importlib.metadata.distribution(name).files or []
    except importlib.metadata.PackageNotFoundError:
        return None
    paths = {f.as_posix() for f in files}
    folders = [Path(*f.parts[:i + 1]) for f in files for i, part in enumerate(f.parts[:-1])
               if part == name and f"{Path(*f.parts[:i + 1]).as_posix()}/{rest}" in paths]
    if not folders:
        return None
    return f"{DIST_SCHEME}{name}/{min(folders, key=lambda f: len(f.parts)).as_posix()}"


def load_model(model: str, packages: dict[str, str], base_dir: Path) -> LoadedModel:
    """Parses MODEL as a scenario would (collision meshes Drake cannot load
    dropped, actuators added with the model's effort limits) and finalizes.
    ``packages`` gains the package of a package:// MODEL found installed."""
    if model.startswith("package://"):
        name, _, rest = model[len("package://"):].partition("/")
        if name not in packages and (found := distribution_package(name, rest)) is not None:
            packages[name] = found
    robot = Robot(model=model, packages=dict(packages))
    path = resolve_model_path(robot, base_dir, model)
    package_map = PackageMap.MakeEmpty()
    populate_packages(package_map, robot, base_dir, "--package", path)
    resolved = {name: package_map.GetPath(name) for name in package_map.GetPackageNames()}
    discover_by_folder_name(package_map, set(_package_names(path)), path)
    discovered = {name: package_map.GetPath(name) for name in package_map.GetPackageNames()
                  if name not in resolved}
    missing = [n for n in _package_names(path) if not package_map.Contains(n)]
    if missing:
        raise ScenarioError(f"{model}: unknown packages {', '.join(missing)}; give each as "
                            "--package NAME=FOLDER (or NAME=dist://DISTRIBUTION/PATH)")
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(MultibodyPlantConfig(time_step=0.001), builder)
    parsed = parse_model(plant, package_map, path, model, drop_collision=True, welds=[])
    inspector = scene_graph.model_inspector()
    soles = {plant.get_body(b).name(): sole_points(plant, plant.get_body(b), inspector)
             for b in plant.GetBodyIndices(parsed.instance)}
    add_couplers(plant, parsed)
    added = actuate_joints(plant, robot, parsed.instance, parsed.efforts)
    plant.Finalize()
    notes = list(parsed.dropped)  # one phrase per correction the loader made
    if parsed.warnings:
        notes.append(f"Drake's parser gave {len(parsed.warnings)} warnings")
    if added:
        notes.append(f"added actuators to {len(added)} joints the model declares none for "
                     f"(effort limit: the model's <limit effort>, else "
                     f"{robot.default_effort_limit:g} N m)")
    for name, folder in discovered.items():
        notes.append(f"package {name}: the folder above the model named so ({folder})")
    return LoadedModel(plant, parsed.instance, path, {**resolved, **discovered}, soles, notes,
                       _package_names(path))


def check_output(output: str, force: bool, inputs=()) -> Path:
    """The starter's path: refused if it is a folder, if its folder does not
    exist, if it exists and ``force`` is not given, and as hyon.outputs
    refuses an output (a device, a FIFO, one of ``inputs``, a suffix other
    than .yaml); checked before any work."""
    path = Path(output)
    if path.is_dir():
        raise ScenarioError(f"-o {output}: is a folder; give a file name, e.g. starter.yaml")
    if not path.resolve().parent.is_dir():
        raise ScenarioError(f"-o {output}: the folder does not exist")
    if path.exists() and not force:
        raise ScenarioError(f"-o {output}: the file exists; add --force to replace it")
    outputs.check_output(output, "-o", tuple(s.lstrip(".") for s in SCENARIO_SUFFIXES),
                         inputs, allow_empty=False)
    return path


def write_new(path: Path, text: str, force: bool) -> None:
    """Writes atomically; with ``force`` through hyon.outputs (through a
    symbolic link, never over a device or FIFO), without it never replacing
    a file that appeared meanwhile (the complete file is linked into place)."""
    if force:
        outputs.write_output(path, text, "-o")
        return
    fd, tmp = tempfile.mkstemp(dir=path.resolve().parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.chmod(tmp, outputs.new_file_mode())
        try:
            os.link(tmp, path)
        except FileExistsError:
            raise ScenarioError(f"-o {path}: the file exists; add --force to replace "
                                "it") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _fmt_limit(value: float) -> str:
    return "-" if not math.isfinite(value) else f"{value:.3f}"


def _fmt_effort(value: float | None) -> str:
    if value is None:
        return "none"
    return "inf" if not math.isfinite(value) else f"{value:g}"


class Analysis:
    """The survey, the legs, the feet and the starter's posture of one model."""

    def __init__(self, loaded: LoadedModel, contacts: list[ContactBody] | None = None,
                 scenario_posture: dict[str, float] | None = None):
        """``contacts``: a scenario's feet (points given or from geometry)
        instead of the lowest bodies; ``scenario_posture``: its
        initial_posture, whose CoM offset is reported beside the one found."""
        plant, instance = loaded.plant, loaded.instance
        self.loaded = loaded
        soles = {name: p for name, p in loaded.sole_points.items() if p is not None}
        self.feet: list[Foot] = []
        self.scenario_offset = None
        self.survey = survey(plant, instance, soles)
        bases = self.survey.floating_bases
        self.base = bases[0] if bases else None
        self.legs = []
        self.posture = None
        self.points = {}
        self.torques: dict[str, tuple[float, float]] = {}
        if self.base is None:
            self.groups = joint_groups(plant, instance, [], self.survey.welds)
            return
        if contacts is None:
            self.feet = find_feet(plant, instance, self.base, soles)
        else:
            self.feet = [Foot(c.name or c.body, c.body,
                              np.array([p.p_BS for p in c.points], dtype=float) if c.points
                              else soles.get(c.body)) for c in contacts]
        self.legs = [leg for leg in (find_leg(plant, instance, self.base, f.body)
                                     for f in self.feet) if leg is not None]
        self.groups = joint_groups(plant, instance, self.legs, self.survey.welds)
        # Where a sole has no geometry, the posture is searched with the foot
        # body's origin as its one point.
        self.points = {f.body: f.points if f.points is not None else np.zeros((1, 3))
                       for f in self.feet}
        if len(self.legs) == len(self.feet) >= 2:
            fixed = posture_within_limits(plant, instance, self.survey.welds)
            self.posture = standing_posture(plant, instance, self.base, self.legs,
                                            self.points, KNEE_BEND, fixed)
            if not self.feet_without_points:
                self.torques = self._static_torques()
                if scenario_posture:
                    self.scenario_offset = com_offset(plant, instance, self.base,
                                                      scenario_posture, self.points)

    def _static_torques(self) -> dict[str, tuple[float, float]]:
        """Joint -> (|tau|, effort limit) holding the standing posture on the
        contact forces that carry the weight (hyon.model.standing_checks, eq 25)."""
        plant, instance = self.loaded.plant, self.loaded.instance
        context = plant.CreateDefaultContext()
        plant.SetFreeBodyPose(context, plant.GetBodyByName(self.base, instance),
                              RigidTransform())
        for name, angle in self.posture.angles.items():
            plant.GetJointByName(name, instance).set_angle(context, angle)
        limits = {j.name: j.effort_limit for j in self.survey.joints}
        driven = [n for n, limit in limits.items()
                  if limit is not None and n not in self.survey.welds]
        contact_sets = [ContactSet(f.body, f.points) for f in self.feet]
        tau = static_torques(plant, context, instance, contact_sets, driven, ControllerConfig())
        return {n: (abs(float(x)), limits[n]) for n, x in zip(driven, tau, strict=True)}

    @property
    def feet_without_points(self) -> list[Foot]:
        return [f for f in self.feet if f.points is None]


def summary(analysis: Analysis) -> str:
    s, loaded = analysis.survey, analysis.loaded
    lines = [f"model: {loaded.path}"]
    for name, folder in loaded.packages.items():
        lines.append(f"package {name}: {folder}")
    lines.append(f"mass: {s.mass:.2f} kg; height: {s.height:.3f} m "
                 "(highest body origin above the lowest sole point, zero posture)")
    lines.append("floating base candidates (free root bodies): "
                 + (", ".join(s.floating_bases) or "none: the model has no free root body"))
    actuated = sum(j.effort_limit is not None for j in s.joints)
    lines.append(f"joints: {len(s.joints)} with one degree of freedom, {actuated} actuated")
    width = max((len(j.name) for j in s.joints), default=4)
    lines.append(f"  {'name':<{width}}  {'type':<9} {'lower':>8} {'upper':>8} {'effort':>8}")
    for j in s.joints:
        lines.append(f"  {j.name:<{width}}  {j.type:<9} {_fmt_limit(j.lower):>8} "
                     f"{_fmt_limit(j.upper):>8} {_fmt_effort(j.effort_limit):>8}")
    if loaded.notes:
        lines.extend(f"loader: {note}" for note in loaded.notes)
    lines.append("weld candidates (hands, fingers, massless links): "
                 + (", ".join(s.welds) or "none"))
    geometry_bodies = sorted(n for n, p in loaded.sole_points.items() if p is not None)
    lines.append("bodies with box, sphere, capsule or cylinder collision geometry: "
                 + (", ".join(geometry_bodies) or "none"))
    for foot in analysis.feet:
        if foot.points is None:
            lines.append(f"{foot.label}: {foot.body} has no box or sphere collision geometry: "
                         "give its sole's corner points (p_BS in its frame)")
        else:
            corners = ", ".join(f"[{x:.4f}, {y:.4f}, {z:.4f}]" for x, y, z in foot.points)
            lines.append(f"{foot.label}: {foot.body}, sole points {corners}")
    for leg in analysis.legs:
        lines.append(f"leg to {leg.foot}: hip {leg.hip}, knee {leg.knee}, ankle {leg.ankle}")
    p = analysis.posture
    if p is None:
        lines.append("standing posture: not found (needs a free root body and two legs with "
                     "hip, knee and ankle pitch joints)")
    elif p.com_height <= 0.0:
        lines.append(f"standing posture: not found (the CoM ends {-p.com_height:.3f} m below "
                     "the soles: check the feet and the floating base)")
    else:
        omega = math.sqrt(GRAVITY / p.com_height)
        lines.append(f"standing posture: knees bent {KNEE_BEND:.2f} rad, CoM {p.com_height:.3f} m"
                     f" above the soles (omega {omega:.2f} rad/s), CoM offset from the feet's "
                     f"centre [{1e3 * p.com_offset[0]:.2f}, {1e3 * p.com_offset[1]:.2f}] mm"
                     + ("" if p.converged else " (search did not converge)"))
        for line in outside_limits(loaded.plant, loaded.instance, p.angles):
            lines.append(f"standing posture: {line}")
    if analysis.scenario_offset is not None:
        dx, dy = 1e3 * analysis.scenario_offset
        lines.append(f"the scenario's initial_posture: CoM offset from the feet's centre "
                     f"[{dx:.2f}, {dy:.2f}] mm")
    if analysis.torques:
        share = sorted(analysis.torques.items(), key=lambda kv: -kv[1][0] / kv[1][1])
        lines.append("static torques standing (eq 25), largest shares of the "
                     "effort limit: " + ", ".join(f"{n} {tau:.1f}/{limit:g} N m"
                                                  for n, (tau, limit) in share[:3]))
        for name, (tau, limit) in share:
            if limit < STATIC_TORQUE_MARGIN * tau:
                lines.append(f"static torque: {name} needs {STATIC_TORQUE_MARGIN} x {tau:.1f} "
                             f"N m, above its effort limit {limit:g} N m: set its joint "
                             "group's effort_limit")
    for group, names in analysis.groups.items():
        lines.append(f"group {group}: {len(names)} joints")
    return "\n".join(lines)


def register(sub) -> None:
    parser = sub.add_parser("robot", help="summarise a robot model; -o writes a starter scenario")
    parser.add_argument("model", help="URDF, SDFormat or MJCF file, package://NAME/PATH, "
                        "dist://DISTRIBUTION/PATH (an installed Python distribution's file), "
                        "or a scenario .yaml: its model, packages and feet")
    parser.add_argument("--package", action="append", default=[], metavar="NAME=FOLDER",
                        help="a package:// name and its folder (or dist://...); may be repeated")
    parser.add_argument("-o", "--output", metavar="FILE.yaml", help="write a starter scenario")
    parser.add_argument("--force", action="store_true", help="replace an existing -o file")
    parser.set_defaults(func=cmd_robot)


def _packages(items: list[str]) -> dict[str, str]:
    packages = {}
    for item in items:
        name, sep, folder = item.partition("=")
        if not sep or not name or not folder:
            raise ScenarioError(f"--package {item}: expected NAME=FOLDER")
        packages[name] = folder
    return packages


def cmd_robot(args: argparse.Namespace) -> int:
    if not args.model:
        raise ScenarioError("the model path is empty; give a URDF, SDFormat or MJCF file, "
                            "package://NAME/PATH, dist://DISTRIBUTION/PATH or a scenario .yaml")
    output = check_output(args.output, args.force) if args.output else None
    packages = _packages(args.package)
    model = args.model
    if Path(model).suffix.lower() in SCENARIO_SUFFIXES:
        # A scenario: its model and packages, and its feet with their points.
        scenario = read_scenario(model)
        # its bases and its model are never replaced; the scenario itself is,
        # with --force (a starter written again from itself)
        inputs = list(scenario.inputs[1:])
        if output is not None:
            check_output(args.output, args.force, inputs)
        robot = scenario.scenario.robot
        model, packages = robot.model, {**robot.packages, **packages}
        loaded = load_model(model, packages, Path(args.model).resolve().parent)
    else:
        inputs = [Path(model)] if "://" not in model else []
        if output is not None:  # a local model before it is parsed
            check_output(args.output, args.force, inputs)
        loaded = load_model(model, packages, Path.cwd())
        robot = None
    if output is not None:  # and the file a package:// or dist:// model names
        check_output(args.output, args.force, [*inputs, loaded.path])
    analysis = Analysis(loaded, robot.contacts, robot.initial_posture) if robot else \
        Analysis(loaded)
    print(summary(analysis))
    if output is not None:
        from hyon.model.starter import starter_text

        text = starter_text(analysis, model, packages, output)
        write_new(output, text, args.force)
        print(f"wrote {output}")
        for foot in analysis.feet_without_points:
            print(f"{output}: add the sole's corner points of {foot.body} under "
                  f"robot.contacts ({foot.label}): its collision is not a box or spheres")
    return 0
