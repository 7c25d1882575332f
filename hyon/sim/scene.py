"""The scene the robot stands in: the floor, its steps and the trapdoors,
welded to the world or on joints of their own, with the ground's friction,
and the scene's static boxes (a table, a wall, a rail), each with its own.
The faces contacts press on, as the controller's support sees them, are
hyon.sim.support's."""

from __future__ import annotations

import numpy as np
from pydrake.geometry import (
    AddContactMaterial,
    Box,
    CollisionFilterDeclaration,
    GeometrySet,
    ProximityProperties,
)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import CoulombFriction, MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame, PrismaticJoint, SpatialInertia, UnitInertia

from hyon.scenario.schema import GroundStep, SceneBox, Trapdoor
from systems.plant.pushes import PushSchedule


def add_ground(plant: MultibodyPlant, friction: float,
               steps: list[GroundStep] | None = None):
    """The floor and its steps; returns the floor's collision geometry."""
    props = ProximityProperties()
    AddContactMaterial(friction=CoulombFriction(friction, friction), properties=props)
    world = plant.world_body()
    # A thick box rather than a HalfSpace: same contact, and no warning from
    # the deformable-contact engine, which does not support half spaces.
    X_WG = RigidTransform([0.0, 0.0, -0.5])
    floor = plant.RegisterCollisionGeometry(world, X_WG, Box(20.0, 20.0, 1.0), "ground",
                                            props)
    plant.RegisterVisualGeometry(world, RigidTransform([0.0, 0.0, -0.005]),
                                 Box(4.0, 4.0, 0.01), "ground", [0.55, 0.55, 0.5, 1.0])
    for i, step in enumerate(steps or []):
        X_WStep, box = RigidTransform(np.array(step.center)), Box(*step.size)
        plant.RegisterCollisionGeometry(world, X_WStep, box, f"step_{i}", props)
        plant.RegisterVisualGeometry(world, X_WStep, box, f"step_{i}", [0.45, 0.4, 0.35, 1.0])
    return floor


TRAPDOOR_MASS = 5.0  # [kg]
TRAPDOOR_HOLD = 3000.0  # [N] upward while closed, far above the weight it carries


def add_trapdoors(plant: MultibodyPlant, scene_graph, trapdoors: list[Trapdoor],
                  friction: float, ground_id) -> list[PushSchedule]:
    """Each trapdoor is a box on a vertical prismatic joint, held against the
    joint's upper limit until its drop time and then free to fall ``depth``
    to its lower limit (it passes through the floor, which it does not touch).
    Returns the holding forces' schedules."""
    if not trapdoors:
        return []
    props = ProximityProperties()
    AddContactMaterial(friction=CoulombFriction(friction, friction), properties=props)
    instance = plant.AddModelInstance("trapdoors")
    holds, ids = [], []
    for i, door in enumerate(trapdoors):
        sx, sy, sz = door.size
        body = plant.AddRigidBody(f"trapdoor_{i}", instance, SpatialInertia(
            TRAPDOOR_MASS, np.zeros(3), UnitInertia.SolidBox(sx, sy, sz)))
        X_BG = RigidTransform([0.0, 0.0, -sz / 2])  # the body frame is on the top face
        box = Box(sx, sy, sz)
        ids.append(plant.RegisterCollisionGeometry(body, X_BG, box, f"trapdoor_{i}", props))
        plant.RegisterVisualGeometry(body, X_BG, box, f"trapdoor_{i}", [0.6, 0.35, 0.3, 1.0])
        rest = plant.AddFrame(FixedOffsetFrame(
            f"trapdoor_{i}_rest", plant.world_frame(), RigidTransform(np.array(door.top_center))))
        plant.AddJoint(PrismaticJoint(f"trapdoor_{i}_slide", rest, body.body_frame(),
                                      [0.0, 0.0, 1.0], -door.depth, 0.0))
        holds.append(PushSchedule(body.index(), np.zeros(3),
                                  np.array([0.0, 0.0, TRAPDOOR_HOLD]), 0.0, door.drop_time))
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeBetween(GeometrySet(ids), GeometrySet(ground_id)))
    return holds


def box_pose(box: SceneBox) -> RigidTransform:
    return RigidTransform(RollPitchYaw(np.array(box.rpy)), np.array(box.center))


def add_scene_boxes(plant: MultibodyPlant, boxes: list[SceneBox]) -> None:
    """Each box welded to the world, for collision (its friction) and drawing."""
    for box in boxes:
        props = ProximityProperties()
        AddContactMaterial(friction=CoulombFriction(box.friction, box.friction),
                           properties=props)
        X_WBox, shape = box_pose(box), Box(*box.size)
        plant.RegisterCollisionGeometry(plant.world_body(), X_WBox, shape,
                                        f"scene_{box.name}", props)
        plant.RegisterVisualGeometry(plant.world_body(), X_WBox, shape, f"scene_{box.name}",
                                     [0.5, 0.45, 0.4, 1.0])
