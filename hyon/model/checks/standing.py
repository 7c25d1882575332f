"""Checks on the finalized plant in its initial posture, before any run.

- every driven joint starts within its position limits;
- the mass matrix is positive definite (Drake cannot step a body of zero
  inertia on a revolute joint): the joints whose own inertia is zero are
  named, with ``robot.welds`` as the remedy;
- each actuator's effort limit covers 1.2 times its static standing torque
  (eq 25 with the contact forces that carry the weight, computed by the
  stages' own laws), unless the scenario sets it;
- nothing of the robot starts inside a scene box.
"""

from __future__ import annotations

import math
from collections.abc import Set

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable, ModelInstanceIndex

from hyon.scenario.controller_config import ControllerConfig
from hyon.scenario.errors import key_error
from hyon.scenario.schema import Robot, SceneBox
from systems.allocation.allocator import allocate
from systems.allocation.wrench.request import allocate_any_normals
from systems.allocation.wrench.whole_wrench import LoadShare, Pyramids
from systems.cop_clamp import desired_gaf_and_cop
from systems.kinematics import ContactSet, multi_contact_jacobian
from systems.torque_mapping import contact_torques

STATIC_TORQUE_MARGIN = 1.2
# A joint whose velocity's diagonal mass-matrix entry is below this fraction
# of the largest one moves no inertia.
ZERO_INERTIA = 1.0e-12


def check_posture_limits(plant: MultibodyPlant, robot: Robot, joint_names: list[str],
                         instance: ModelInstanceIndex, where: str) -> None:
    for name in joint_names:
        joint = plant.GetJointByName(name, instance)
        q = float(joint.default_positions()[0])
        low, high = float(joint.position_lower_limits()[0]), \
            float(joint.position_upper_limits()[0])
        if low <= q <= high:
            continue
        key = f"robot.initial_posture.{name}"
        given = "" if name in robot.initial_posture else " (not given, so 0)"
        raise key_error(where, key, f"{q:g} rad{given} is outside the joint's "
                        f"limits [{low:g}, {high:g}]; give an angle within them")


def check_mass_matrix(plant: MultibodyPlant, context, instance: ModelInstanceIndex,
                      where: str) -> None:
    """A one-line error naming the joints that move no inertia: those whose
    own mass-matrix diagonal is zero, else those spanning its null space."""
    M = plant.CalcMassMatrix(context)
    try:
        np.linalg.cholesky(M)
        return
    except np.linalg.LinAlgError:
        pass
    scale = float(np.max(np.diag(M)))
    joints = [plant.get_joint(j) for j in plant.GetJointIndices(instance)
              if plant.get_joint(j).num_velocities() > 0]

    def rows(joint) -> range:
        return range(joint.velocity_start(), joint.velocity_start() + joint.num_velocities())

    singular = [j for j in joints if any(M[v, v] <= ZERO_INERTIA * scale for v in rows(j))]
    if not singular:
        values, vectors = np.linalg.eigh(M)
        weight = np.abs(vectors[:, values <= ZERO_INERTIA * scale]).max(axis=1, initial=0.0)
        singular = [j for j in joints if any(weight[v] > 0.1 for v in rows(j))]
    names = [j.name() for j in singular] or ["(a combination of joints)"]
    weldable = [j.name() for j in singular if j.num_velocities() == 1][:8] \
        or ["*finger*", "*hand*"]
    raise key_error(where, "robot.welds", f"the mass matrix is not positive definite in the "
                    f"initial posture: joints moving no inertia: {', '.join(names)}; weld them, "
                    f"e.g. robot.welds: {weldable}")


def static_torques(plant: MultibodyPlant, context, instance: ModelInstanceIndex,
                   contact_sets: list[ContactSet], actuated_joints: list[str],
                   controller: ControllerConfig, faces: tuple | None = None) -> np.ndarray:
    """tau = J_S^T f_S (25) at rest in the initial posture, with the contact
    forces the CoP clamp and the allocator give the robot's weight: the
    torques that hold it statically on those forces (what the controller
    commands once the CoM has settled over its target). ``faces``:
    (pyramids, ground, shares, tangential weights) of every point, for
    contacts on scene faces: the CoP over the ground feet, the forces the
    whole wrench's, as the controller has them."""
    W = plant.world_frame()
    p_WS, J_WS = [], []
    for contact in contact_sets:
        frame = plant.GetBodyByName(contact.body, instance).body_frame()
        p_WS.append(plant.CalcPointsPositions(context, frame, contact.p_BS.T, W).T)
        J_WS.append(plant.CalcJacobianTranslationalVelocity(
            context, JacobianWrtVariable.kV, frame, contact.p_BS.T, W, W))
    p_WS, J_WS = np.vstack(p_WS), np.vstack(J_WS)
    J_WCm = plant.CalcJacobianCenterOfMassTranslationalVelocity(
        context, [instance], JacobianWrtVariable.kV, W, W)
    columns = np.array([plant.GetJointByName(n, instance).velocity_start()
                        for n in actuated_joints])
    J_S = multi_contact_jacobian(J_WS, J_WCm, columns)
    p_WCm = plant.CalcCenterOfMassPositionInWorld(context, [instance])
    mass = plant.CalcTotalMass(context, [instance]) * controller.model_error.mass_scale
    gravity = plant.gravity_field().gravity_vector()
    # At rest with no CoM error the balancer's force is zero (D.7-D.8): the
    # GAF is the weight and the CoP the CoM's projection (P3, D.6).
    f_u = np.zeros(3)
    if faces is None:
        f_P, r_P, _ = desired_gaf_and_cop(f_u, p_WCm, p_WS, mass, gravity,
                                          controller.cop_margin)
        f_S = allocate(controller.allocation, p_WS, f_P, r_P, controller.friction_coefficient)[0]
    else:
        f_S = _face_forces(p_WS, p_WCm, mass, gravity, controller, *faces)
    n = len(actuated_joints)
    q0 = np.zeros(n)
    return contact_torques(J_S, f_S.reshape(-1), q0, q0, np.zeros(n), np.zeros(n), q0)


def _face_forces(p_WS: np.ndarray, p_WCm: np.ndarray, mass: float, gravity: np.ndarray,
                 controller: ControllerConfig, pyramids: Pyramids, ground: np.ndarray,
                 shares: list[LoadShare], tangential: np.ndarray | None) -> np.ndarray:
    """The weight's forces with face contacts: D.6 over the feet, the whole
    wrench over every point."""
    f_P, r_P, _ = desired_gaf_and_cop(np.zeros(3), p_WCm, p_WS[ground], mass, gravity,
                                      controller.cop_margin)
    return allocate_any_normals(p_WS, pyramids, p_WCm, f_P, r_P, shares=shares,
                                tangential_weights=tangential)[0]


def check_static_torques(tau: np.ndarray, tau_max: np.ndarray, joint_names: list[str],
                         overridden: Set[str], where: str) -> None:
    for name, torque, limit in zip(joint_names, tau, tau_max, strict=True):
        if name in overridden or not math.isfinite(limit):
            continue
        if limit < STATIC_TORQUE_MARGIN * abs(torque):
            raise key_error(
                where, "robot.joint_groups",
                f"joint {name!r} has an effort limit of {limit:.3g} N m, below "
                f"{STATIC_TORQUE_MARGIN} x its static standing torque {abs(torque):.3g} N m; "
                "set the limit of its joint group "
                "(robot.joint_groups.NAME.effort_limit or a hydraulic actuator)")


# A preset point or a body origin deeper than this inside a box at the start
# is the robot intersecting it (a point resting on a face is not) [m].
INSIDE_TOLERANCE = 1e-3


def depth_inside(box: SceneBox, p_W: np.ndarray) -> np.ndarray:
    """How deep each point (rows of ``p_W``) is inside the box [m] (<= 0: outside)."""
    X_BoxW = RigidTransform(RollPitchYaw(np.array(box.rpy)), np.array(box.center)).inverse()
    p_Box = (X_BoxW.rotation().matrix() @ p_W.T).T + X_BoxW.translation()
    return (np.array(box.size) / 2 - np.abs(p_Box)).min(axis=1)


def check_clear_of_boxes(boxes: list[SceneBox], points: dict[str, tuple[np.ndarray, float]],
                         where: str) -> None:
    """Nothing the robot starts with inside a box: ``points`` names each body
    origin and contact sphere, with its position and radius (0 for an origin)."""
    if not points:
        return
    names = list(points)
    p_W = np.array([points[n][0] for n in names])
    radius = np.array([points[n][1] for n in names])
    for i, box in enumerate(boxes):
        depth = depth_inside(box, p_W) + radius
        deepest = int(np.argmax(depth))
        if depth[deepest] > INSIDE_TOLERANCE:
            raise key_error(where, f"scene.boxes[{i}]", f"box {box.name!r} holds the "
                            f"robot's {names[deepest]} at the start ({1e3 * depth[deepest]:.0f} "
                            "mm inside); move the box or the robot (robot.base_xy)")


def robot_points(plant: MultibodyPlant, instance, contact_sets: list[ContactSet],
                 labels: list[str], radius: float) -> dict[str, tuple[np.ndarray, float]]:
    """The robot at the start, as ``check_clear_of_boxes`` reads it: each
    body's origin, and each contact point (of ``contact_sets``, named by
    ``labels``) with its sphere's radius."""
    context = plant.CreateDefaultContext()
    points = {f"body {plant.get_body(b).name()!r}":
              (plant.get_body(b).EvalPoseInWorld(context).translation(), 0.0)
              for b in plant.GetBodyIndices(instance)}
    W = plant.world_frame()
    for contact, label in zip(contact_sets, labels, strict=True):
        frame = plant.GetBodyByName(contact.body, instance).body_frame()
        p_WS = plant.CalcPointsPositions(context, frame, contact.p_BS.T, W).T
        for k, p in enumerate(p_WS):
            points[f"contact point {label}[{k}]"] = (p, radius)
    return points


# The controller's first tick once the CoM is over its target is the same.
first_tick_torques = static_torques
