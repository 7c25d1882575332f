"""The feet: contact points read from a foot's own collision geometry, and
which bodies of a model are its feet (hyon robot).

A scenario may name a contact body without its points; the points are then
the lowest points of the body's primitive collision geometry: the four bottom
corners of a box sole, or the bottoms of the spheres a model places at its
sole's corners. Meshes are not read (their lowest points are not known before
Drake loads them), so a foot whose collision is a mesh needs explicit points.
Given or read, a point is one contact's, once (``check_distinct_points``).
A model's feet, before a scenario names them, are the lowest body of each
limb, the limbs counted from where they branch (``find_feet``).
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Box, Capsule, Cylinder, SceneGraphInspector, Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import RigidBody

from hyon.model.survey import inboard_joint, leg_branch
from hyon.scenario.errors import key_error
from hyon.scenario.schema import ContactPoint, Robot

# Points within this height of the lowest one belong to the sole [m].
SOLE_TOLERANCE = 1.0e-3
_RIM_POINTS = 8  # samples of a cylinder's bottom rim


def _shape_points(shape, down_G: np.ndarray) -> np.ndarray | None:
    """Candidate lowest points of one shape, in its own frame G."""
    if isinstance(shape, Box):
        half = 0.5 * np.array([shape.width(), shape.depth(), shape.height()])
        return np.array([half * s for s in itertools.product((-1, 1), repeat=3)])
    if isinstance(shape, Sphere):
        return (shape.radius() * down_G)[np.newaxis]
    if isinstance(shape, Capsule):
        ends = np.array([[0.0, 0.0, -0.5 * shape.length()], [0.0, 0.0, 0.5 * shape.length()]])
        return ends + shape.radius() * down_G
    if isinstance(shape, Cylinder):
        angles = np.linspace(0.0, 2 * np.pi, _RIM_POINTS, endpoint=False)
        rim = np.column_stack([shape.radius() * np.cos(angles), shape.radius() * np.sin(angles),
                               np.zeros(_RIM_POINTS)])
        return np.vstack([rim + [0.0, 0.0, z] for z in (-0.5 * shape.length(),
                                                         0.5 * shape.length())])
    return None  # meshes, convex hulls, half spaces: not read


def sole_points(plant: MultibodyPlant, body: RigidBody, inspector: SceneGraphInspector,
                down_B: np.ndarray | None = None) -> np.ndarray | None:
    """The lowest points p_BS (k x 3, body frame) of ``body``'s box, sphere,
    capsule and cylinder collision geometry along ``down_B`` (default: the
    body's -z axis, a sole's usual normal), or None where the body has none of
    those shapes (a mesh sole). Call it before the collision geometry is
    dropped (hyon.model.parsing reads it right after parsing)."""
    down_B = np.array([0.0, 0.0, -1.0]) if down_B is None else np.asarray(down_B, float)
    down_B = down_B / np.linalg.norm(down_B)
    candidates = []
    for geometry_id in plant.GetCollisionGeometriesForBody(body):
        X_BG = inspector.GetPoseInFrame(geometry_id)
        R_BG = X_BG.rotation().matrix()
        p_GQ = _shape_points(inspector.GetShape(geometry_id), R_BG.T @ down_B)
        if p_GQ is not None:
            candidates.append((R_BG @ p_GQ.T).T + X_BG.translation())
    if not candidates:
        return None
    p_BQ = np.vstack(candidates)
    depth = p_BQ @ down_B
    lowest = p_BQ[depth >= depth.max() - SOLE_TOLERANCE]
    # Rows in a stable order (front to back, left to right), rounded to
    # remove the parser's floating-point noise (and -0, which prints so).
    order = np.lexsort((-lowest[:, 1], -lowest[:, 0]))
    return np.round(lowest[order], 9) + 0.0


def fill_sole_points(plant: MultibodyPlant, robot: Robot, instance, where: str,
                      note: Callable[[str], None]) -> None:
    """Contacts given without points get their body's sole (``sole_points``),
    read before the collision geometry is dropped."""
    for i, contact in enumerate(robot.contacts):
        if contact.points:
            continue
        scene_graph = Parser(plant).scene_graph()
        if scene_graph is None:
            raise key_error(where, f"robot.contacts[{i}].points", "no points "
                            "given and no geometry to take them from")
        inspector = scene_graph.model_inspector()
        p_BS = sole_points(plant, plant.GetBodyByName(contact.body, instance), inspector)
        if p_BS is None:
            raise key_error(where,
                            f"robot.contacts[{i}].points", f"body {contact.body!r} has no box "
                            "or sphere collision geometry to take its sole from; give the points "
                            "(p_BS, body frame) of its sole's corners")
        contact.points = [ContactPoint(name=f"sole_{k}", p_BS=[float(x) for x in p])
                          for k, p in enumerate(p_BS)]
        note(f"{contact.name or contact.body}: contact points from its collision "
             f"geometry: {[[round(float(x), 4) + 0.0 for x in p] for p in p_BS]}")


def check_distinct_points(robot: Robot, where: str) -> None:
    """Two points of one body at the same place are one contact counted
    twice: it would carry twice the load and pull the CoM target (the
    points' centroid) toward it. A point's ``weight`` sets its share. Two
    contacts may share a body (a heel and a toe), not a point."""
    seen: dict[tuple[str, tuple[float, ...]], tuple[int, int]] = {}
    for i, contact in enumerate(robot.contacts):
        for j, point in enumerate(contact.points):
            at = (contact.body, tuple(float(x) for x in point.p_BS))
            if at in seen and seen[at][0] == i:
                raise key_error(where, f"robot.contacts[{i}].points",
                                f"points {seen[at][1]} and {j} are both at {list(at[1])} on "
                                f"body {contact.body!r}; give each point once (a point's "
                                "weight sets its share of the load)")
            if at in seen:
                other = robot.contacts[seen[at][0]]
                raise key_error(where, f"robot.contacts[{i}].points",
                                f"point {j} is at {list(at[1])} on body {contact.body!r}, as "
                                f"point {seen[at][1]} of contact {other.name or other.body!r} "
                                "is; a point belongs to one contact (two contacts on one body "
                                "need points of their own, e.g. a heel and a toe)")
            seen[at] = (i, j)


@dataclass
class Foot:
    label: str  # "left_foot" / "right_foot"
    body: str
    points: np.ndarray | None  # p_BS (k x 3) from the body's geometry; None: a mesh sole


def _limb_root(plant: MultibodyPlant, instance, body, base_index) -> str | None:
    """The first one-dof joint below body ``base_index`` on the path to ``body``."""
    first = None
    while body.index() != base_index:
        joint = inboard_joint(plant, instance, body)
        if joint is None:
            return None
        if joint.num_velocities() == 1:
            first = joint.name()
        body = joint.parent_body()
    return first


def _side(name: str) -> str | None:
    """"left" or "right" where a body name says so (left_foot, l_sole, LFoot)."""
    if re.search(r"left|^l_|_l$|_l_|^L[A-Z_]", name) and not re.search(r"right", name, re.I):
        return "left"
    if re.search(r"right|^r_|_r$|_r_|^R[A-Z_]", name) and not re.search(r"left", name, re.I):
        return "right"
    return None


def find_feet(plant: MultibodyPlant, instance, base: str,
              sole_points: dict[str, np.ndarray]) -> list[Foot]:
    """The lowest body of each limb in the zero posture (base upright at the
    origin), preferring bodies with sole geometry, then bodies named sole or
    foot; left (+y) first. A limb starts where it branches from the others
    (``leg_branch``): with a torso base and the legs on a pelvis below it,
    each leg is one limb, not both one waist."""
    context = plant.CreateDefaultContext()
    base_body = plant.GetBodyByName(base, instance)
    plant.SetFreeBodyPose(context, base_body, RigidTransform())
    W = plant.world_frame()
    lows = {}
    for b in plant.GetBodyIndices(instance):
        body = plant.get_body(b)
        if body.index() == base_body.index():
            continue
        points = sole_points.get(body.name())
        p = (plant.CalcPointsPositions(context, body.body_frame(), points.T, W).T
             if points is not None else body.EvalPoseInWorld(context).translation()[None])
        lows[body.name()] = p[np.argmin(p[:, 2])]
    if not lows:
        return []
    z_min = min(p[2] for p in lows.values())
    limbs: dict[str, list[str]] = {}
    for name, p in lows.items():
        if p[2] <= z_min + 0.1:
            body = plant.GetBodyByName(name, instance)
            branch = plant.GetBodyByName(leg_branch(plant, instance, base, name), instance)
            limb = _limb_root(plant, instance, body, branch.index())
            if limb is not None:
                limbs.setdefault(limb, []).append(name)

    def preference(name: str) -> tuple:
        return (name not in sole_points, not re.search(r"sole|foot", name, re.I),
                lows[name][2])

    chosen = [min(names, key=preference) for names in limbs.values()]
    chosen = [n for n in chosen if lows[n][2] <= z_min + 0.05]
    chosen.sort(key=lambda n: -lows[n][1])  # +y first, unless the names say otherwise
    if len(chosen) == 2 and [_side(n) for n in chosen] == ["right", "left"]:
        chosen.reverse()
    labels = (["left_foot", "right_foot"] if len(chosen) == 2
              else [f"foot_{i}" for i in range(len(chosen))])
    return [Foot(label, name, sole_points.get(name)) for label, name in zip(labels, chosen,
                                                                           strict=True)]
