"""``hyon robot MODEL``: what a user needs to write a scenario for a model,
and with ``-o`` a starter scenario that stands.

The model is loaded by the one loader ``hyon run`` uses
(``hyon.model.loader.survey_robot``: packages, corrections, mimic joints,
actuators, sole geometry) and analysed on the finalized plant
(``hyon.model.survey``): mass, height, free root bodies, joints with their
limits and effort limits, feet and their sole points, and a slightly bent
standing posture whose CoM is over the centre of the feet.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform

from hyon import outputs
from hyon.model.checks.standing import STATIC_TORQUE_MARGIN, static_torques
from hyon.model.feet import Foot, find_feet
from hyon.model.loader import LoadedRobot, survey_robot
from hyon.model.starter import LIGHT, starter_text, tick_carried_groups
from hyon.model.survey import (
    KNEE_BEND,
    com_offset,
    find_leg,
    joint_groups,
    outside_limits,
    posture_within_limits,
    standing_posture,
    survey,
)
from hyon.scenario.controller_config import ControllerConfig
from hyon.scenario.errors import ScenarioError, Where
from hyon.scenario.loading import read_scenario
from hyon.scenario.schema import ContactBody, Robot
from systems.kinematics import ContactSet

GRAVITY = 9.81  # [m/s^2] for omega in the summary
SCENARIO_SUFFIXES = (".yaml", ".yml")
STARTER_FORMATS = tuple(s.lstrip(".") for s in SCENARIO_SUFFIXES)


def _fmt_limit(value: float) -> str:
    return "-" if not math.isfinite(value) else f"{value:.3f}"


def _fmt_effort(value: float | None) -> str:
    if value is None:
        return "none"
    return "inf" if not math.isfinite(value) else f"{value:g}"


class Analysis:
    """The survey, the legs, the feet and the starter's posture of one model."""

    def __init__(self, loaded: LoadedRobot, contacts: list[ContactBody] | None = None,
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
        contact forces that carry the weight (hyon.model.checks.standing, eq 25)."""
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
    if analysis.posture is None:
        lines.extend(f"group {group}: {len(names)} joints"
                     for group, names in analysis.groups.items())
        return "\n".join(lines)
    for group, names, damping, _ in tick_carried_groups(analysis):
        light = (f" ({', '.join(names)}: the 1 ms control tick carries at most {damping} "
                 "N m s/rad of damping on their inertia)" if group.endswith(LIGHT) else "")
        lines.append(f"group {group}: {len(names)} joints{light}")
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
    parser.add_argument("--verbose", action="store_true", help="show every Drake parser warning")
    parser.set_defaults(func=cmd_robot)


def _packages(items: list[str]) -> dict[str, str]:
    packages = {}
    for item in items:
        name, sep, folder = item.partition("=")
        if not sep or not name or not folder:
            raise ScenarioError(f"--package {item}: expected NAME=FOLDER")
        packages[name] = folder
    return packages


def _load(robot: Robot, base_dir: Path) -> LoadedRobot:
    """The survey's load; errors name the model, and --package for a package."""
    return survey_robot(robot, base_dir, Where(robot.model, {"robot.packages": "--package"}))


def cmd_robot(args: argparse.Namespace) -> int:
    if not args.model:
        raise ScenarioError("the model path is empty; give a URDF, SDFormat or MJCF file, "
                            "package://NAME/PATH, dist://DISTRIBUTION/PATH or a scenario .yaml")

    def check(inputs=()) -> Path:
        return outputs.check_new_output(args.output, "-o", STARTER_FORMATS, inputs, args.force)

    output = check() if args.output else None
    packages = _packages(args.package)
    model = args.model
    if Path(model).suffix.lower() in SCENARIO_SUFFIXES:
        # A scenario: its model and packages, and its feet with their points.
        scenario = read_scenario(model)
        # its bases and its model are never replaced; the scenario itself is,
        # with --force (a starter written again from itself)
        inputs = list(scenario.inputs[1:])
        if output is not None:
            check(inputs)
        robot = scenario.scenario.robot
        model, packages = robot.model, {**robot.packages, **packages}
        loaded = _load(Robot(model=model, packages=packages, package_paths=robot.package_paths),
                       Path(args.model).resolve().parent)
    else:
        inputs = [Path(model)] if "://" not in model else []
        if output is not None:  # a local model before it is parsed
            check(inputs)
        loaded = _load(Robot(model=model, packages=packages), Path.cwd())
        robot = None
    if output is not None:  # and the file a package:// or dist:// model names
        check([*inputs, loaded.path])
    analysis = Analysis(loaded, robot.contacts, robot.initial_posture) if robot else \
        Analysis(loaded)
    print(summary(analysis))
    if output is not None:

        text = starter_text(analysis, model, packages, output)
        outputs.write_new_output(output, text, "-o", args.force)
        print(f"wrote {output}")
        for foot in analysis.feet_without_points:
            print(f"{output}: add the sole's corner points of {foot.body} under "
                  f"robot.contacts ({foot.label}): its collision is not a box or spheres")
    return 0
