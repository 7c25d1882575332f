"""Loading the user's robot into a MultibodyPlant from the scenario alone.

Everything robot-specific (file, base, contact points, posture, joint
groups) comes from the scenario. Models whose collision geometry Drake cannot
load still work: in ``collision: contact_points`` mode the model's collision
elements are dropped before parsing, and a small sphere is put at every preset
contact point instead. Models that declare no actuators get one per joint.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.geometry import AddContactMaterial, ProximityProperties, Sphere
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    CoulombFriction,
    MultibodyPlant,
)
from pydrake.multibody.tree import JointActuatorIndex, ModelInstanceIndex

from hyon.errors import ScenarioError, choices
from hyon.scenario import Robot
from systems.kinematics import ContactSet


@dataclass
class RobotInfo:
    """What the application knows about the loaded robot (actuator order)."""

    instance: ModelInstanceIndex
    joint_names: list[str]
    contact_sets: list[ContactSet]
    contact_labels: list[str]  # one per contact body ("left_foot")
    point_labels: list[str]  # one per contact point ("left_foot/front_outer")
    q0: np.ndarray
    damping: np.ndarray
    posture_stiffness: np.ndarray
    tau_max: np.ndarray  # stall torque of each actuator [N m]
    qdot_max: np.ndarray  # no-load speed [rad/s] (inf: not limited)
    friction: np.ndarray  # actuator viscous friction [N m s/rad]
    velocity_indices: np.ndarray  # of each actuated joint in the robot state [q; v]
    hold_stiffness: np.ndarray  # local position servo gains (P7)
    hold_damping: np.ndarray


def resolve_model_path(robot: Robot, base_dir: Path, where: str) -> Path:
    if robot.model.startswith("package://"):
        parser = Parser(MultibodyPlant(0.0))
        _populate_packages(parser, robot, base_dir)
        package, _, rest = robot.model[len("package://"):].partition("/")
        if not parser.package_map().Contains(package):
            raise ScenarioError(
                f"{where}: key 'robot.model': unknown package {package!r}; known packages: "
                f"{choices(parser.package_map().GetPackageNames())}")
        path = Path(parser.package_map().GetPath(package)) / rest
    else:
        path = (base_dir / robot.model).resolve()
    if not path.is_file():
        raise ScenarioError(f"{where}: key 'robot.model': no such file {path}")
    if path.suffix.lower() not in (".urdf", ".sdf", ".xml"):
        raise ScenarioError(f"{where}: key 'robot.model': {path.name} is not a model file; "
                            "valid choices: .urdf, .sdf")
    return path


def _populate_packages(parser: Parser, robot: Robot, base_dir: Path,
                       model_path: Path | None = None) -> None:
    """Packages from ``package_paths`` and every package.xml found in the
    folders above the scenario and the model file."""
    package_map = parser.package_map()
    for folder in robot.package_paths:
        package_map.PopulateFromFolder(str((base_dir / folder).resolve()))
    starts = [base_dir.resolve()] + ([model_path.parent] if model_path else [])
    for start in starts:
        for folder in [start, *start.parents]:
            xml = folder / "package.xml"
            if xml.is_file():
                name = _package_name(xml)
                if name and not package_map.Contains(name):
                    package_map.AddPackageXml(str(xml))


def _package_name(package_xml: Path) -> str | None:
    try:
        return ET.parse(package_xml).getroot().findtext("name")
    except ET.ParseError:
        return None


def model_text_without_collision(path: Path) -> str:
    """The model file's XML with every <collision> element removed and
    relative file references made absolute, so it can be parsed from a string."""
    try:
        tree = ET.parse(path)
    except ET.ParseError as e:
        raise ScenarioError(f"{path}: not valid XML: {e}") from None
    for parent in tree.iter():
        for child in list(parent):
            if child.tag == "collision":
                parent.remove(child)
    for element in tree.iter():
        if element.tag == "mesh" and "filename" in element.attrib:  # URDF
            element.attrib["filename"] = _absolute(element.attrib["filename"], path)
        if element.tag == "uri" and element.text:  # SDFormat
            element.text = _absolute(element.text.strip(), path)
    return ET.tostring(tree.getroot(), encoding="unicode")


def _absolute(uri: str, model_path: Path) -> str:
    if "://" in uri or uri.startswith("/"):
        return uri
    return str((model_path.parent / uri).resolve())


def add_robot(plant: MultibodyPlant, robot: Robot, base_dir: Path, where: str,
              friction: float | None = None) -> ModelInstanceIndex:
    """Parses the robot into ``plant`` (not yet finalized). With ``friction``
    given and ``collision: contact_points``, registers the contact spheres."""
    path = resolve_model_path(robot, base_dir, where)
    parser = Parser(plant)
    _populate_packages(parser, robot, base_dir, path)
    try:
        if robot.collision == "contact_points":
            instances = parser.AddModelsFromString(
                model_text_without_collision(path), path.suffix.lower().lstrip("."))
        else:
            instances = parser.AddModels(str(path))
    except ScenarioError:
        raise
    except Exception as e:
        raise ScenarioError(f"{where}: key 'robot.model': Drake cannot parse {path}: "
                            f"{' '.join(str(e).split())[:300]}") from None
    if len(instances) != 1:
        raise ScenarioError(f"{where}: key 'robot.model': {path} holds {len(instances)} "
                            "models; exactly one robot is expected")
    instance = instances[0]
    _check_names(plant, robot, instance, where)
    actuated = {plant.get_joint_actuator(JointActuatorIndex(k)).joint().index()
                for k in range(plant.num_actuators())}
    if not any(plant.get_joint(j).index() in actuated
               for j in plant.GetJointIndices(instance)):
        for joint_index in plant.GetJointIndices(instance):
            joint = plant.get_joint(joint_index)
            if joint.num_velocities() == 1:
                plant.AddJointActuator(f"{joint.name()}_actuator", joint,
                                       robot.default_effort_limit)
    for name, angle in robot.initial_posture.items():
        plant.GetJointByName(name, instance).set_default_positions([angle])
    if friction is not None and robot.collision == "contact_points":
        props = ProximityProperties()
        AddContactMaterial(friction=CoulombFriction(friction, friction), properties=props)
        for contact in robot.contacts:
            body = plant.GetBodyByName(contact.body, instance)
            for i, point in enumerate(contact.points):
                plant.RegisterCollisionGeometry(
                    body, RigidTransform(np.array(point.p_BS)),
                    Sphere(robot.contact_sphere_radius),
                    f"contact_{contact.name or contact.body}_{point.name or i}", props)
    return instance


def _check_names(plant: MultibodyPlant, robot: Robot, instance, where: str) -> None:
    bodies = {plant.get_body(i).name() for i in plant.GetBodyIndices(instance)}
    joints = {plant.get_joint(i).name() for i in plant.GetJointIndices(instance)}
    movable = {plant.get_joint(i).name() for i in plant.GetJointIndices(instance)
               if plant.get_joint(i).num_velocities() == 1}

    def body(key: str, name: str) -> None:
        if name not in bodies:
            raise ScenarioError(f"{where}: key '{key}': unknown body {name!r}; "
                                f"valid choices: {choices(bodies)}")

    body("robot.floating_base", robot.floating_base)
    for i, contact in enumerate(robot.contacts):
        body(f"robot.contacts[{i}].body", contact.body)
    for name in robot.initial_posture:
        if name not in movable:
            raise ScenarioError(f"{where}: key 'robot.initial_posture.{name}': unknown joint; "
                                f"valid choices: {choices(movable)}")
    for group_name, group in robot.joint_groups.items():
        for name in group.joints:
            if name not in joints:
                raise ScenarioError(
                    f"{where}: key 'robot.joint_groups.{group_name}.joints': unknown joint "
                    f"{name!r}; valid choices: {choices(movable)}")


def check_push_bodies(plant: MultibodyPlant, instance, pushes, where: str) -> None:
    bodies = {plant.get_body(i).name() for i in plant.GetBodyIndices(instance)}
    for i, push in enumerate(pushes):
        if push.body not in bodies:
            raise ScenarioError(f"{where}: key 'pushes[{i}].body': unknown body "
                                f"{push.body!r}; valid choices: {choices(bodies)}")


def finalize_robot(plant: MultibodyPlant, robot: Robot, instance, where: str,
                   supply_pressure: float = 21.0e6) -> RobotInfo:
    """After Finalize: the floating base's default pose (feet on the ground)
    and the robot's actuator-ordered tables."""
    base = plant.GetBodyByName(robot.floating_base, instance)
    if not base.is_floating_base_body():
        raise ScenarioError(f"{where}: key 'robot.floating_base': body {base.name()!r} is "
                            "not free (it is attached by a joint); name the root body")
    contact_sets = [ContactSet(c.body, np.array([p.p_BS for p in c.points], dtype=float))
                    for c in robot.contacts]
    X_WB = _standing_base_pose(plant, robot, instance, base, contact_sets)
    plant.SetDefaultFloatingBaseBodyPose(base, X_WB)

    actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices(instance)]
    joint_names = [a.joint().name() for a in actuators]
    n = len(actuators)
    damping, stiffness, friction = np.zeros(n), np.zeros(n), np.zeros(n)
    hold_kp, hold_kd = np.full(n, 300.0), np.full(n, 10.0)
    tau_max = np.array([a.effort_limit() for a in actuators])
    tau_max[~np.isfinite(tau_max)] = robot.default_effort_limit
    qdot_max = np.full(n, np.inf)
    index = {name: i for i, name in enumerate(joint_names)}
    for group_name, group in robot.joint_groups.items():
        for name in group.joints:
            if name not in index:
                raise ScenarioError(
                    f"{where}: key 'robot.joint_groups.{group_name}.joints': joint {name!r} "
                    f"has no actuator; valid choices: {choices(joint_names)}")
            i = index[name]
            damping[i] = group.damping
            stiffness[i] = group.posture_stiffness
            cylinder = group.actuator
            lever = cylinder.piston_area * cylinder.moment_arm  # [m^3]
            if lever > 0.0:
                tau_max[i] = supply_pressure * lever
                if cylinder.valve_flow > 0.0:
                    qdot_max[i] = cylinder.valve_flow / lever
            friction[i] = cylinder.viscous_friction
            hold_kp[i], hold_kd[i] = group.hold_stiffness, group.hold_damping
    q0 = np.array([a.joint().default_positions()[0] for a in actuators])
    velocities = sorted(v for j in plant.GetJointIndices(instance)
                        for v in range(plant.get_joint(j).velocity_start(),
                                       plant.get_joint(j).velocity_start()
                                       + plant.get_joint(j).num_velocities()))
    in_state = {v: plant.num_positions(instance) + i for i, v in enumerate(velocities)}
    velocity_indices = np.array([in_state[a.joint().velocity_start()] for a in actuators])
    labels = [c.name or c.body for c in robot.contacts]
    point_labels = [f"{label}/{p.name or i}" for label, c in zip(labels, robot.contacts,
                                                                 strict=True)
                    for i, p in enumerate(c.points)]
    return RobotInfo(instance, joint_names, contact_sets, labels, point_labels, q0,
                     damping, stiffness, tau_max, qdot_max, friction, velocity_indices,
                     hold_kp, hold_kd)


def _standing_base_pose(plant, robot: Robot, instance, base, contact_sets) -> RigidTransform:
    """Base pose with the contact points' lowest sphere just touching z = 0."""
    context = plant.CreateDefaultContext()
    X_WB = RigidTransform(RollPitchYaw(0.0, 0.0, robot.base_yaw),
                          [robot.base_xy[0], robot.base_xy[1], 0.0])
    plant.SetFreeBodyPose(context, base, X_WB)
    z_min = math.inf
    W = plant.world_frame()
    for contact in contact_sets:
        frame = plant.GetBodyByName(contact.body, instance).body_frame()
        p_WS = plant.CalcPointsPositions(context, frame, contact.p_BS.T, W)
        z_min = min(z_min, float(p_WS[2].min()))
    lift = robot.contact_sphere_radius if robot.collision == "contact_points" else 0.0
    return RigidTransform(X_WB.rotation(), X_WB.translation() + [0.0, 0.0, lift - z_min])
