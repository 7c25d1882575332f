"""The robot's joints before the plant is finalized: welds, actuators and
their effort limits.

Every one-degree-of-freedom joint that is not welded is a joint the
controller drives, so each gets an actuator if the model declares none for
it. Its effort limit is, in this order: the scenario's joint group
``effort_limit``, the model's own limit (a URDF or SDFormat joint's
``<limit effort>``, an MJCF actuator's ``ctrlrange`` times ``gear`` or its
``forcerange``), Drake's actuator limit, ``robot.default_effort_limit``. A zero limit in the model
means "not given".
"""

from __future__ import annotations

import fnmatch
import math

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    JointActuatorIndex,
    ModelInstanceIndex,
    PrismaticJoint,
    RevoluteJoint,
)

from hyon.scenario.errors import key_error
from hyon.scenario.schema import Robot


def _joints(plant: MultibodyPlant, instance: ModelInstanceIndex) -> list:
    return [plant.get_joint(j) for j in plant.GetJointIndices(instance)]


def _actuator_indices(plant: MultibodyPlant, instance: ModelInstanceIndex) -> list:
    """The instance's actuators: the plant's, by their indices (a removed
    actuator leaves a gap; the per-instance list is empty before Finalize)."""
    return [JointActuatorIndex(k) for k in plant.GetJointActuatorIndices()
            if plant.get_joint_actuator(JointActuatorIndex(k)).model_instance() == instance]


def welded_joint_names(plant: MultibodyPlant, robot: Robot, instance: ModelInstanceIndex,
                       where: str) -> list[str]:
    """The movable joints ``robot.welds`` names (each pattern must match)."""
    movable = [j.name() for j in _joints(plant, instance) if j.num_velocities() > 0]
    names = []
    for i, pattern in enumerate(robot.welds):
        matched = [n for n in movable if fnmatch.fnmatchcase(n, pattern)]
        if not matched:
            raise key_error(where, f"robot.welds[{i}]", f"{pattern!r} matches no "
                            f"movable joint of the model ({len(movable)} joints)")
        names += [n for n in matched if n not in names]
    return names


def _mobilizer_pose(joint, angle: float) -> RigidTransform:
    """The joint's mobilizer pose at ``angle`` (revolute or prismatic)."""
    axis = np.asarray(joint.revolute_axis() if isinstance(joint, RevoluteJoint)
                      else joint.translation_axis(), dtype=float)
    if isinstance(joint, RevoluteJoint):
        return RigidTransform(RotationMatrix(AngleAxis(angle, axis / np.linalg.norm(axis))),
                              np.zeros(3))
    return RigidTransform(angle * axis)


def weld_joints(plant: MultibodyPlant, robot: Robot, instance: ModelInstanceIndex,
                where: str) -> list[str]:
    """Replaces each joint ``robot.welds`` names by a weld at its initial
    angle (``robot.initial_posture``, else 0 brought within the joint's
    limits). Returns the welded names."""
    names = welded_joint_names(plant, robot, instance, where)
    actuators = {plant.get_joint_actuator(a).joint().name(): a
                 for a in _actuator_indices(plant, instance)}
    for name in names:
        joint = plant.GetJointByName(name, instance)
        if not isinstance(joint, RevoluteJoint | PrismaticJoint):
            raise key_error(where, "robot.welds", f"joint {name!r} is a "
                            f"{joint.type_name()} joint; only revolute and prismatic "
                            "joints can be welded")
        low, high = joint.position_lower_limits()[0], joint.position_upper_limits()[0]
        angle = robot.initial_posture.get(name, float(np.clip(0.0, low, high)))
        if not low <= angle <= high:  # no real robot holds the joint there
            key = f"robot.initial_posture.{name}"
            raise key_error(where, key, f"{angle:g} is outside the "
                            f"limits [{low:g}, {high:g}] of the welded joint; weld it at "
                            "an angle within them")
        parent, child = joint.frame_on_parent(), joint.frame_on_child()
        if name in actuators:
            plant.RemoveJointActuator(plant.get_joint_actuator(actuators[name]))
        plant.RemoveJoint(joint)
        plant.WeldFrames(parent, child, _mobilizer_pose(joint, angle))
    return names


def effort_limit(actuator_limit: float, model_effort: float, robot: Robot,
                 group_limit: float) -> float:
    """The effort limit by the order in the module doc (0 or inf: not given)."""
    for value in (group_limit, model_effort, actuator_limit):
        if value > 0.0 and math.isfinite(value):
            return value
    return robot.default_effort_limit


def group_effort_limits(robot: Robot) -> dict[str, float]:
    """Joint name -> the scenario's effort limit (explicit or a hydraulic
    actuator: then the plant does not clamp, the torque servo does)."""
    limits = {}
    for group in robot.joint_groups.values():
        lever = group.actuator.piston_area * group.actuator.moment_arm
        for name in group.joints:
            if lever > 0.0:
                limits[name] = math.inf
            elif group.effort_limit > 0.0:
                limits[name] = group.effort_limit
    return limits


def actuate_joints(plant: MultibodyPlant, robot: Robot, instance: ModelInstanceIndex,
                   efforts: dict[str, float]) -> list[str]:
    """Adds an actuator to every movable one-dof joint without one and sets
    every actuator's effort limit. Returns the names of the joints that got
    an actuator."""
    existing = [plant.get_joint_actuator(a) for a in _actuator_indices(plant, instance)]
    declared = {a.joint().index() for a in existing}
    names = {a.name() for a in existing}
    added = []
    for joint in _joints(plant, instance):
        if joint.num_velocities() == 1 and joint.index() not in declared:
            name, k = f"{joint.name()}_actuator", 2
            while name in names:  # the model gave the name to another joint's actuator
                name, k = f"{joint.name()}_actuator_{k}", k + 1
            names.add(name)
            plant.AddJointActuator(name, joint, math.inf)
            added.append(joint.name())
    overrides = group_effort_limits(robot)
    for index in _actuator_indices(plant, instance):
        actuator = plant.get_mutable_joint_actuator(index)
        name = actuator.joint().name()
        override = overrides.get(name, 0.0)
        if math.isinf(override):  # hydraulic: limited by the torque servo
            actuator.set_effort_limit(math.inf)
            continue
        actuator.set_effort_limit(effort_limit(actuator.effort_limit(), efforts.get(name, 0.0),
                                               robot, override))
    return added
