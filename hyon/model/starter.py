"""The starter scenario ``hyon robot MODEL -o FILE`` writes: the model, its
feet and sole points, the welds, joint groups by name and a bent standing
posture whose CoM is over the centre of the feet (see hyon.model.survey)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from hyon.model.checks.gains import damping_limit, joint_inertias, round_down, stiffness_limit
from hyon.model.packages import DIST_SCHEME, distribution_uri
from hyon.model.survey import GROUP_SETTINGS
from hyon.scenario.controller_config import ControllerConfig

DURATION = 5.0  # [s] the starter's run
PERIOD = ControllerConfig().period  # the control tick the starter's gains are for


def _q(text: str) -> str:
    """A YAML scalar for a name (JSON strings are valid YAML)."""
    return json.dumps(text)


def _relative_to(path: str, output: Path) -> str:
    """Plain paths are written relative to the starter file, as scenarios read them."""
    if "://" in path:
        return path
    return os.path.relpath(Path(path).resolve(), output.resolve().parent)


def model_and_packages(loaded, model: str, given: dict[str, str],
                       output: Path) -> tuple[str, dict[str, str]]:
    """``robot.model`` and ``robot.packages`` as the starter writes them: the
    model as a package:// URL where it lies in a package it uses, each package
    as given, else as an installed distribution's folder, else relative."""
    hint = [model[len(DIST_SCHEME):].partition("/")[0]] if model.startswith(DIST_SCHEME) else []
    used = [n for n in loaded.package_names if n in loaded.packages]
    packages = {}
    for name in used:
        if name in given:
            packages[name] = _relative_to(given[name], output)
        else:
            folder = Path(loaded.packages[name])
            packages[name] = distribution_uri(folder, [*hint, name]) \
                or _relative_to(str(folder), output)
    written = _relative_to(str(loaded.path), output)
    for name in used:
        folder = Path(loaded.packages[name]).resolve()
        if loaded.path.resolve().is_relative_to(folder):
            written = f"package://{name}/{loaded.path.resolve().relative_to(folder).as_posix()}"
            break
    return written, packages


def _vector(values) -> str:
    return "[" + ", ".join(f"{float(v):.4f}" for v in values) + "]"


def _point_names(points) -> list[str]:
    """front/back and outer/inner where the points are a sole's four corners."""
    if len(points) != 4:
        return [f"p{i}" for i in range(len(points))]
    names = []
    x_mid = sum(p[0] for p in points) / 4
    y_mid = sum(p[1] for p in points) / 4
    for p in points:
        names.append(("front" if p[0] > x_mid else "back") + "_"
                     + ("left" if p[1] > y_mid else "right"))
    return names if len(set(names)) == 4 else [f"p{i}" for i in range(4)]


def starter_text(analysis, model: str, packages: dict[str, str], output: Path) -> str:
    """The YAML text of the starter scenario (comments say what to check)."""
    survey, posture = analysis.survey, analysis.posture
    written_model, written_packages = model_and_packages(analysis.loaded, model, packages,
                                                         output)
    lines = [
        f"# Starter scenario for {Path(model.split('://')[-1]).name}, written by hyon robot.",
        f"# Mass {survey.mass:.2f} kg. Check the feet, the welds and the joint groups, then:",
        f"#   hyon run {output.name}",
        f"duration: {DURATION}",
        "robot:",
        f"  model: {_q(written_model)}",
    ]
    if written_packages:
        lines.append("  packages:")
        lines.extend(f"    {_q(name)}: {_q(value)}" for name, value in written_packages.items())
    lines.append(f"  floating_base: {_q(analysis.base or '')}")
    if not survey.floating_bases:
        lines.append("  # the model has no free root body: name the body that should float")
    if survey.welds:
        lines.append("  # hands, fingers and massless links, held at their initial angles")
        lines.append("  welds: [" + ", ".join(_q(n) for n in survey.welds) + "]")
    lines.append("  contacts:")
    for foot in analysis.feet:
        lines.append(f"    - name: {_q(foot.label)}")
        lines.append(f"      body: {_q(foot.body)}")
        if foot.points is None:
            lines.append(f"      # {foot.body}'s collision is not a box or spheres: add the")
            lines.append(f"      # sole's corner points, in the {foot.body} frame [m]:")
            lines.append("      # points:")
            lines.append("      #   - {name: front_left, p_BS: [x, y, z]}  # one per corner")
        else:
            lines.append("      # from its collision geometry's lowest points")
            lines.append("      points:")
            for name, p in zip(_point_names(foot.points), foot.points, strict=True):
                lines.append(f"        - {{name: {name}, p_BS: {_vector(p)}}}")
    if not analysis.feet:
        lines.append("    []  # no feet found: give each foot body and its sole's corners")
    if posture is not None:
        lines.append(f"  # knees bent, CoM over the feet's centre (offset "
                     f"{1e3 * posture.com_offset[0]:.2f}, {1e3 * posture.com_offset[1]:.2f} mm)")
        lines.append("  initial_posture:")
        lines.extend(f"    {_q(name)}: {angle:.4f}" for name, angle in posture.angles.items())
    lines.append("  joint_groups:")
    for group, names, damping, stiffness in tick_carried_groups(analysis):
        lines.append(f"    {group}:")
        if group.endswith(LIGHT):
            lines.append("      # the group's gains are more than the 1 ms control tick carries on")
            lines.append("      # these joints' inertia: the most it carries "
                         "(hyon/model/checks/gains.py)")
        lines.append("      joints: [" + ", ".join(_q(n) for n in names) + "]")
        lines.append(f"      damping: {damping}")
        lines.append(f"      posture_stiffness: {stiffness}")
    return "\n".join(lines) + "\n"


LIGHT = "_light"


def tick_carried_groups(analysis) -> list[tuple[str, list[str], str, str]]:
    """(group, joints, damping, posture stiffness) by name pattern, with the
    joints whose inertia in the standing posture cannot carry their group's
    gains at the default control tick moved to ``GROUP_light``, at the least
    their inertias carry."""
    loaded, posture = analysis.loaded, analysis.posture
    names = [n for group in analysis.groups.values() for n in group]
    inertia = dict(zip(names, joint_inertias(
        loaded.plant, loaded.instance, names, posture.angles if posture else None),
        strict=True))
    out = []
    for group, joints in analysis.groups.items():
        settings = GROUP_SETTINGS.get(group, GROUP_SETTINGS["other"])
        D, K = settings["damping"], settings["posture_stiffness"]
        inertias = np.array([inertia[n] for n in joints])
        D_max = damping_limit(inertias, PERIOD, np.zeros_like(inertias))
        K_max = stiffness_limit(inertias, PERIOD, np.minimum(D, D_max),
                                np.zeros_like(inertias))
        light = (D > D_max) | (K > K_max)
        heavy = [n for n, is_light in zip(joints, light, strict=True) if not is_light]
        if heavy:
            out.append((group, heavy, str(D), str(K)))
        if light.any():
            D_light = min(D, float(D_max[light].min()))
            K_light = min(K, float(stiffness_limit(inertias[light], PERIOD, D_light, 0.0).min()))
            out.append((f"{group}{LIGHT}", [n for n, is_light in zip(joints, light, strict=True)
                                            if is_light],
                        round_down(D_light) if D_light < D else str(D),
                        round_down(K_light) if K_light < K else str(K)))
    return out
