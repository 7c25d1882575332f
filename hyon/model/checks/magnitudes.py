"""The sizes a parsed model holds, checked against what any robot could be.

A number the file writes can be finite yet absurd (a link 1e308 m away, a
mass of 1e308 kg): Drake takes it, and the survey, the support polygon or
the inertia's eigenvalues then overflow far from the file. Every length
the plant holds (a joint's frames, a centre of mass, a geometry's pose and
size) must be finite and within MAX_LENGTH, every mass within MAX_MASS,
every inertia and joint damping finite; each failure is one line naming
the link or joint. Formats differ in how they write these; the plant does
not, so the check is made once there, after the parse.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from pydrake.geometry import Box, Capsule, Cylinder, Ellipsoid, Sphere
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

from hyon.scenario.errors import model_error

# The largest humanoids are a few metres tall and a few hundred kg: these
# bounds refuse only what no robot is.
MAX_LENGTH = 100.0  # [m]
MAX_MASS = 1.0e5  # [kg]
MAX_DAMPING = 1.0e6  # [N m s/rad], [N s/m]


def _length_fault(values, what: str) -> str | None:
    values = np.asarray(values, dtype=float).ravel()
    if not np.all(np.isfinite(values)):
        return f"{what} is not finite ({' '.join(f'{v:g}' for v in values)})"
    largest = float(np.max(np.abs(values), initial=0.0))
    if largest > MAX_LENGTH:
        return (f"{what} is {largest:g} m, above the {MAX_LENGTH:g} m any robot's "
                "parts are within")
    return None


def _shape_sizes(shape) -> list[float]:
    if isinstance(shape, Box):
        return list(shape.size())
    if isinstance(shape, Sphere):
        return [shape.radius()]
    if isinstance(shape, Cylinder | Capsule):
        return [shape.radius(), shape.length()]
    if isinstance(shape, Ellipsoid):
        return [shape.a(), shape.b(), shape.c()]
    return []  # meshes: their vertices are the mesh file's


def _body_fault(plant: MultibodyPlant, body, inspector) -> str | None:
    mass = body.default_mass()
    if not math.isfinite(mass) or mass > MAX_MASS:
        return f"mass {mass:g} kg is not a robot link's (at most {MAX_MASS:g} kg)"
    inertia = body.default_spatial_inertia()
    fault = _length_fault(inertia.get_com(), "its centre of mass")
    if fault:
        return fault
    if not np.all(np.isfinite(inertia.CalcRotationalInertia().CopyToFullMatrix3())):
        return "its rotational inertia is not finite"
    if inspector is None:
        return None
    frame = plant.GetBodyFrameIdIfExists(body.index())
    for geometry in inspector.GetGeometries(frame) if frame is not None else []:
        name = inspector.GetName(geometry)
        fault = (_length_fault(inspector.GetPoseInFrame(geometry).translation(),
                               f"the position of its geometry {name!r}")
                 or _length_fault(_shape_sizes(inspector.GetShape(geometry)),
                                  f"the size of its geometry {name!r}"))
        if fault:
            return fault
    return None


def check_magnitudes(plant: MultibodyPlant, instance: ModelInstanceIndex, model_path: Path,
                     where: str) -> None:
    """The bounds of the module doc on every body and joint of ``instance``."""
    scene_graph = Parser(plant).scene_graph()
    inspector = scene_graph.model_inspector() if scene_graph is not None else None
    for index in plant.GetBodyIndices(instance):
        body = plant.get_body(index)
        fault = _body_fault(plant, body, inspector)
        if fault:
            raise model_error(model_path, where, f"link {body.name()!r}: {fault}; give its "
                              "real mass, inertia and geometry (in kg and m)")
    for index in plant.GetJointIndices(instance):
        joint = plant.get_joint(index)
        fault = None
        for side, frame in (("parent", joint.frame_on_parent()), ("child", joint.frame_on_child())):
            fault = fault or _length_fault(frame.GetFixedPoseInBodyFrame().translation(),
                                           f"its origin in the {side} link")
        damping = np.asarray(joint.default_damping_vector(), dtype=float)
        if fault is None and not np.all(np.isfinite(damping) & (damping <= MAX_DAMPING)):
            shown = " ".join(f"{d:g}" for d in damping)
            fault = f"damping {shown} is not a joint's (at most {MAX_DAMPING:g})"
        if fault:
            raise model_error(model_path, where, f"joint {joint.name()!r}: {fault}; give "
                              "the joint's real origin and dynamics (in m and N m s/rad)")
