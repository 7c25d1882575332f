"""The scenario's names checked against the model's; errors for names the
model does not have give the closest names, not all."""

from __future__ import annotations

import difflib

from hyon.scenario.errors import ScenarioError, choices, key_error

CLOSEST = 5


def unknown_name(where: str, key: str, kind: str, name: str, names,
                 also: str = "") -> ScenarioError:
    """``where: key 'key': unknown body 'x'; closest of the model's N bodies: ...``"""
    names = sorted(set(names))
    plural = "bodies" if kind == "body" else f"{kind}s"
    close = difflib.get_close_matches(name, names, n=CLOSEST, cutoff=0.0)
    return key_error(where, key, f"unknown {kind} {name!r}; closest of the "
                     f"model's {len(names)} {plural}: {', '.join(close) or '(none)'}{also}")


def check_names(plant, robot, instance, where: str) -> None:
    """Bodies and joints the scenario names exist in the model."""
    bodies = [plant.get_body(i).name() for i in plant.GetBodyIndices(instance)]
    joints = [plant.get_joint(i).name() for i in plant.GetJointIndices(instance)]
    movable = [plant.get_joint(i).name() for i in plant.GetJointIndices(instance)
               if plant.get_joint(i).num_velocities() == 1]
    if robot.floating_base not in bodies:
        children = {plant.get_joint(i).child_body().name() for i in plant.GetJointIndices(instance)}
        roots = [b for b in bodies if b not in children]
        raise unknown_name(where, "robot.floating_base", "body", robot.floating_base, bodies,
                           f"; root bodies (not moved by a joint): {', '.join(roots)}")
    for i, contact in enumerate(robot.contacts):
        if contact.body not in bodies:
            raise unknown_name(where, f"robot.contacts[{i}].body", "body", contact.body, bodies)
    for name in robot.initial_posture:
        if name in joints and name not in movable:
            joint = plant.GetJointByName(name, instance)
            raise key_error(where, f"robot.initial_posture.{name}", f"joint {name!r} is a "
                            f"{joint.type_name()} joint with {joint.num_positions()} positions; "
                            "an initial posture gives one angle per one-dof joint (leave it "
                            "out, or weld it)")
        if name not in movable:
            raise unknown_name(where, f"robot.initial_posture.{name}", "joint", name, movable)
    for group_name, group in robot.joint_groups.items():
        for name in group.joints:
            if name not in joints:
                raise unknown_name(where, f"robot.joint_groups.{group_name}.joints", "joint",
                                   name, movable)


def check_actuated_names(plant, instance, robot, pushes, plot, where: str,
                         imu_body: str = "") -> None:
    """After Finalize: the joint groups' and the plot's joints are actuated
    joints of the model (welds and fixed joints have no actuator), and every
    push, and the IMU if there is one, is on one of its bodies."""
    actuated = [plant.get_joint_actuator(i).joint().name()
                for i in plant.GetJointActuatorIndices(instance)]
    for group_name, group in robot.joint_groups.items():
        for name in group.joints:
            if name not in actuated:  # welded, or not a one-dof joint
                key = f"robot.joint_groups.{group_name}.joints"
                error = unknown_name(where, key, "actuated joint", name, actuated)
                raise ScenarioError(f"{error} (welds and fixed joints have no actuator)")
    for key in ("torso_joints", "hip_joints"):
        for name in getattr(plot, key):
            if name not in actuated:
                raise key_error(where, f"plot.{key}", f"unknown joint {name!r}; "
                                f"valid choices: {choices(actuated)}")
    bodies = [plant.get_body(i).name() for i in plant.GetBodyIndices(instance)]
    for i, push in enumerate(pushes):
        if push.body not in bodies:
            raise unknown_name(where, f"pushes[{i}].body", "body", push.body, bodies)
    if imu_body and imu_body not in bodies:
        raise unknown_name(where, "controller.imu.body", "body", imu_body, bodies)
