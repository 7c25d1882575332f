"""The one loading sequence of a robot into a MultibodyPlant: ``hyon run``'s
(from the scenario) and ``hyon robot``'s (the survey), differing only by
explicit options (LoadOptions).

Everything robot-specific (file, packages, base, contact points, welds,
posture, joint groups) comes from the scenario; the model file is used as
its authors ship it (hyon.model.parsing), its packages found as
hyon.model.packages says, its file read and followed within the limits of
hyon.model.checks. In ``collision: contact_points`` mode the model's
collision geometry is dropped after parsing and a small sphere is put at
every contact point instead. Every driven joint gets an actuator
(hyon.model.joints); before the run the posture, the mass matrix and the
effort limits are checked (hyon.model.checks.standing).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.geometry import AddContactMaterial, ProximityProperties, Sphere
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.parsing import PackageMap, Parser
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import DiagramBuilder

from hyon.model.checks.content import check_actuated, check_model_content, check_parsed
from hyon.model.checks.files import read_model
from hyon.model.checks.includes import check_includes
from hyon.model.checks.standing import (
    check_clear_of_boxes,
    check_mass_matrix,
    check_posture_limits,
    check_static_torques,
    robot_points,
    static_torques,
)
from hyon.model.feet import check_distinct_points, fill_sole_points, sole_points
from hyon.model.joints import actuate_joints, group_effort_limits, weld_joints
from hyon.model.notes import hold_notes
from hyon.model.packages import (
    DIST_SCHEME,
    check_package_uris,
    discover_packages,
    found_packages_note,
    package_names,
    populate_packages,
    resolve_model_path,
)
from hyon.model.parsing import (
    PACKAGE_HINT,
    add_couplers,
    drop_collision_geometry,
    log_parser_warnings,
    parse_model,
    parse_notes,
)
from hyon.scenario.controller_config import ControllerConfig
from hyon.scenario.errors import key_error
from hyon.scenario.names import check_names
from hyon.scenario.schema import JointGroup, Robot, SceneBox
from systems.kinematics import ContactSet

log = logging.getLogger("hyon.model")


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
    position_indices: np.ndarray  # the same, of its position
    hold_stiffness: np.ndarray  # local position servo gains (P7)
    hold_damping: np.ndarray
    # Per contact body: it presses on a scene face (robot.contacts[i].face),
    # not the ground; the feet-only measures and checks leave it out.
    on_face: tuple[bool, ...]
    # The joints whose effort limit the scenario sets (robot.joint_groups: an
    # explicit limit or a hydraulic actuator): the static torque checks leave them out.
    scenario_limited: frozenset[str]

    @property
    def ground_sets(self) -> list[ContactSet]:
        """The contact sets of the ground feet (the contacts without a face)."""
        return [c for c, f in zip(self.contact_sets, self.on_face, strict=True) if not f]


# How the survey (hyon robot) maps a package nothing else maps.
SURVEY_PACKAGE_HINT = (f"give each as --package NAME=FOLDER (or "
                       f"NAME={DIST_SCHEME}DISTRIBUTION/PATH)")


@dataclass(frozen=True)
class LoadOptions:
    """What one load does differently from another; the sequence is one."""

    # The names the scenario gives exist in the model (the survey names no
    # floating base or feet yet).
    scenario_names: bool = True
    # Every body's sole points read before the collision is dropped (the
    # survey's candidate feet), not only those of contacts given without points.
    every_sole: bool = False
    # With ``collision: contact_points``: a sphere of this friction at every
    # contact point (None: none, as on the survey's and the controller's plants).
    friction: float | None = None
    # The notes logged to hyon.model as they come (hyon.model.notes), else
    # only returned; Drake's parser warnings are logged at DEBUG either way.
    log_notes: bool = True
    # How to map a package the model uses that nothing maps (the error's hint).
    package_hint: str = PACKAGE_HINT


SURVEY = LoadOptions(scenario_names=False, every_sole=True, log_notes=False,
                     package_hint=SURVEY_PACKAGE_HINT)


@dataclass
class LoadedRobot:
    """What a load put in its plant and found on the way."""

    plant: MultibodyPlant
    instance: ModelInstanceIndex
    path: Path  # the model file
    packages: dict[str, str]  # package name -> folder, as resolved
    package_names: list[str]  # the packages the model's URLs use, in order
    # Body -> p_BS of its box/sphere soles, or None (LoadOptions.every_sole).
    sole_points: dict[str, np.ndarray | None] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)  # what the loader changed or found


def _every_sole(plant: MultibodyPlant, instance) -> dict[str, np.ndarray | None]:
    inspector = Parser(plant).scene_graph().model_inspector()
    return {plant.get_body(b).name(): sole_points(plant, plant.get_body(b), inspector)
            for b in plant.GetBodyIndices(instance)}


def load_robot(plant: MultibodyPlant, robot: Robot, base_dir: Path, where: str,
               options: LoadOptions = LoadOptions()) -> LoadedRobot:
    """_load_robot, a failed Drake condition (pydrake raises SystemExit) one
    line naming the model."""
    try:
        return _load_robot(plant, robot, base_dir, where, options)
    except SystemExit as e:
        if not isinstance(e.code, str):
            raise
        raise key_error(where, "robot.model", f"Drake "
                        f"refused the model {robot.model}: "
                        f"{' '.join(e.code.split())[:300]}") from None


def _load_robot(plant: MultibodyPlant, robot: Robot, base_dir: Path, where: str,
                options: LoadOptions) -> LoadedRobot:
    """Loads ``robot`` into ``plant`` (not yet finalized), in this order: the
    model file's path and the package map from the scenario's side
    (hyon.model.packages), the file read within its limits
    (hyon.model.checks.files) and its content checked, the packages its URLs
    use checked and found (hyon.model.packages), its includes and meshes
    followed (hyon.model.checks.includes), the parse with its corrections
    (hyon.model.parsing), the scenario's names checked, the sole
    points of contacts given without points (filled into ``robot.contacts``)
    and of every body with ``options.every_sole``, the collision the mode
    drops, ``robot.welds``, the mimics as couplers, an actuator on every
    driven joint, the initial posture and, with ``options.friction``, the
    contact spheres. Each note is one line."""
    notes: list[str] = []

    def note(line: str | None) -> None:
        if line:
            notes.append(line)
            if options.log_notes:
                log.info(line)

    path = resolve_model_path(robot, base_dir, where)
    package_map = PackageMap.MakeEmpty()
    populate_packages(package_map, robot, base_dir, where, path)
    resolved = {name: package_map.GetPath(name) for name in package_map.GetPackageNames()}
    model = read_model(path, where)
    check_model_content(model.tree, model.fmt, path, where)
    uris = [robot.model, *model.uris]
    check_package_uris(model.uris, path, where)
    found = discover_packages(package_map, uris, path)
    names = package_names(uris)
    note(found_packages_note(found))
    check_includes(model.tree, model.fmt, path, package_map, where)
    collision = robot.collision == "contact_points"
    parsed = parse_model(plant, package_map, model, where, drop_collision=collision,
                         welds=robot.welds, package_hint=options.package_hint)
    for line in parse_notes(parsed, path):
        note(line)
    log_parser_warnings(parsed)
    instance = parsed.instance
    check_parsed(plant, instance, path, where)
    if options.scenario_names:
        check_names(plant, robot, instance, where)
    fill_sole_points(plant, robot, instance, where, note)
    check_distinct_points(robot, where)  # the points taken from geometry too
    soles = _every_sole(plant, instance) if options.every_sole else {}
    drop_collision_geometry(plant, parsed, world_only=not collision)
    welded = weld_joints(plant, robot, instance, where)
    add_couplers(plant, parsed)
    added = actuate_joints(plant, robot, instance, parsed.efforts)
    check_actuated(plant, instance, where, welded)
    if welded:
        note(f"welded {len(welded)} joints: {', '.join(welded)}")
    if added:
        note(f"added actuators to {len(added)} joints the model declares none for (effort "
             f"limit: the model's, else {robot.default_effort_limit:g} N m): "
             f"{', '.join(added)}")
    for name, angle in robot.initial_posture.items():
        if name not in welded:
            plant.GetJointByName(name, instance).set_default_positions([angle])
    if options.friction is not None and collision:  # a sphere at every contact point
        props = ProximityProperties()
        friction = CoulombFriction(options.friction, options.friction)
        AddContactMaterial(friction=friction, properties=props)
        for contact in robot.contacts:
            body = plant.GetBodyByName(contact.body, instance)
            for i, point in enumerate(contact.points):
                plant.RegisterCollisionGeometry(
                    body, RigidTransform(np.array(point.p_BS)),
                    Sphere(robot.contact_sphere_radius),
                    f"contact_{contact.name or contact.body}_{point.name or i}", props)
    packages = {**resolved, **{name: package_map.GetPath(name) for name in found}}
    return LoadedRobot(plant, instance, path, packages, names, soles, notes)


def add_robot(plant: MultibodyPlant, robot: Robot, base_dir: Path, where: str,
              friction: float | None = None, notes: bool = True) -> ModelInstanceIndex:
    """``load_robot`` for a run: parses the robot into ``plant`` (not yet
    finalized), fills contact points taken from geometry into
    ``robot.contacts`` and, with ``friction`` given and ``collision:
    contact_points``, registers the contact spheres. ``notes``: log what was
    dropped, added or found (once per run), held until the whole diagram is
    built (hyon.sim.build releases them): a check there after the load, such
    as the initial support's, then prints its error alone."""
    if notes:
        hold_notes()
    options = LoadOptions(friction=friction, log_notes=notes)
    return load_robot(plant, robot, base_dir, where, options).instance


def survey_robot(robot: Robot, base_dir: Path, where: str) -> LoadedRobot:
    """``load_robot`` for the survey (hyon robot) on a plant of its own,
    finalized: every body's sole points read, then all of the model's
    collision dropped; no contact spheres, no names checked."""
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(time_step=0.001), builder)
    robot = dataclasses.replace(robot, collision="contact_points")
    loaded = load_robot(plant, robot, base_dir, where, SURVEY)
    plant.Finalize()
    return loaded


def finalize_robot(plant: MultibodyPlant, robot: Robot, instance, where: str,
                   controller: ControllerConfig | None = None,
                   boxes: Sequence[SceneBox] = ()) -> RobotInfo:
    """After Finalize: the floating base's default pose (feet on the ground),
    the robot's actuator-ordered tables and the checks before a run (the
    static torques only with ``controller`` given; nothing of the robot
    inside one of the scene's ``boxes``)."""
    supply_pressure = (controller or ControllerConfig()).torque_servo.supply_pressure
    base = plant.GetBodyByName(robot.floating_base, instance)
    if not base.is_floating_base_body():
        raise key_error(where, "robot.floating_base", f"body {base.name()!r} is "
                        "not free (it is attached by a joint); name the root body")
    contact_sets = [ContactSet(c.body, np.array([p.p_BS for p in c.points], dtype=float))
                    for c in robot.contacts]
    X_WB = _standing_base_pose(plant, robot, instance, base, contact_sets)
    plant.SetDefaultFloatingBaseBodyPose(base, X_WB)
    _check_above_ground(plant, instance, where)

    actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices(instance)]
    joint_names = [a.joint().name() for a in actuators]
    n = len(actuators)
    damping, stiffness, friction = np.zeros(n), np.zeros(n), np.zeros(n)
    ungrouped = JointGroup()  # joints in no group: the group defaults
    hold_kp = np.full(n, ungrouped.hold_stiffness)
    hold_kd = np.full(n, ungrouped.hold_damping)
    tau_max = np.array([a.effort_limit() for a in actuators])  # hyon.model.joints set them
    qdot_max = np.full(n, np.inf)
    index = {name: i for i, name in enumerate(joint_names)}
    for group in robot.joint_groups.values():  # actuated (names.check_actuated_names)
        for name in group.joints:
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
    # Other instances' dofs (the trapdoors') may come first in the plant's q.
    q_row = {int(k): i for i, k in enumerate(plant.GetPositionsFromArray(
        instance, np.arange(plant.num_positions(), dtype=float)))}
    position_indices = np.array([q_row[a.joint().position_start()] for a in actuators])
    labels = [c.name or c.body for c in robot.contacts]
    point_labels = [f"{label}/{p.name or i}" for label, c in zip(labels, robot.contacts,
                                                                 strict=True)
                    for i, p in enumerate(c.points)]
    check_posture_limits(plant, robot, joint_names, instance, where)
    limited = frozenset(group_effort_limits(robot))  # the scenario's (hyon.model.joints)
    context = plant.CreateDefaultContext()
    check_mass_matrix(plant, context, instance, where)
    if controller is not None:
        # The feet's forces alone bound what standing needs: a face contact
        # (a hand on a table) only unloads them.
        feet = [c for c, f in zip(contact_sets, robot.contacts, strict=True) if f.face is None]
        tau = static_torques(plant, context, instance, feet or contact_sets, joint_names,
                             controller)
        check_static_torques(tau, tau_max, joint_names, limited, where)
    if boxes:
        check_clear_of_boxes(boxes, robot_points(plant, instance, contact_sets, labels,
                                                 robot.contact_sphere_radius), where)
    return RobotInfo(instance, joint_names, contact_sets, labels, point_labels, q0,
                     damping, stiffness, tau_max, qdot_max, friction, velocity_indices,
                     position_indices, hold_kp, hold_kd,
                     tuple(c.face is not None for c in robot.contacts), limited)


# A body origin this far below the ground the contact points stand on means
# the contacts are not the robot's lowest parts [m].
BELOW_GROUND = 0.02


def _check_above_ground(plant: MultibodyPlant, instance, where: str) -> None:
    """With the contact points on the ground, no body starts under it."""
    context = plant.CreateDefaultContext()
    depth, name = min((plant.get_body(b).EvalPoseInWorld(context).translation()[2],
                       plant.get_body(b).name()) for b in plant.GetBodyIndices(instance))
    if depth < -BELOW_GROUND:
        raise key_error(where, "robot.contacts", f"with the contact points on the ground, "
                        f"body {name!r} starts {-depth:.3g} m below it: the contacts are not "
                        "the robot's lowest parts; list the bodies it stands on (its feet)")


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
