"""Contact points read from a foot's own collision geometry.

A scenario may name a contact body without its points; the points are then
the lowest points of the body's primitive collision geometry: the four bottom
corners of a box sole, or the bottoms of the spheres a model places at its
sole's corners. Meshes are not read (their lowest points are not known before
Drake loads them), so a foot whose collision is a mesh needs explicit points.
"""

from __future__ import annotations

import itertools

import numpy as np
from pydrake.geometry import Box, Capsule, Cylinder, SceneGraphInspector, Sphere
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import RigidBody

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
    # remove the parser's floating-point noise.
    order = np.lexsort((-lowest[:, 1], -lowest[:, 0]))
    return np.round(lowest[order], 9)
