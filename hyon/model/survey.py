"""What a user needs to know about a robot model to write its scenario.

Everything here reads a finalized MultibodyPlant (however it was loaded):
mass, height, the free root bodies, the joints with their limits and
actuators, the legs (the joint chains from where the legs branch to each
foot, whatever body the base is), joint groups by name, the joints to weld
(hands, fingers, massless links), and a slightly bent standing posture whose
CoM projection is over the centre of the feet, found by Gauss-Newton on the
legs' pitch joints. Which bodies are the feet: hyon.model.feet.
"""

from __future__ import annotations

import math
import re
import weakref
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

# Joint groups by name pattern, tried in order; a joint on a base-to-foot chain
# is a leg joint whatever its name.
GROUP_PATTERNS = (
    ("legs", r"hip|knee|ankle|leg|thigh|shin|foot|toe|crus"),
    ("torso", r"waist|torso|trunk|spine|chest|back|abdomen|pelvis|body"),
    ("arms", r"shoulder|elbow|arm|wrist|forearm"),
    ("head", r"neck|head|gaze"),
)
# Hands and fingers: welded by the starter, the balance does not use them.
WELD_PATTERN = r"hand|finger|thumb|gripper|palm|index|middle|ring|pinky|little"
# Default controller settings per group in the starter scenario.
GROUP_SETTINGS = {
    "legs": {"damping": 1.0, "posture_stiffness": 30.0},
    "torso": {"damping": 2.0, "posture_stiffness": 30.0},
    "arms": {"damping": 0.2, "posture_stiffness": 5.0},
    "head": {"damping": 0.1, "posture_stiffness": 2.0},
    "other": {"damping": 0.1, "posture_stiffness": 2.0},
}
KNEE_BEND = 0.3  # [rad] the starter's knee flexion
# A limb "reaches the ground" where one of its bodies is within this height
# of the foot's (zero posture) [m], through at least LIMB_JOINTS one-dof
# joints: a leg has a hip and a knee, a toe or a sole marker fewer.
GROUND_BAND = 0.1
LIMB_JOINTS = 2


@dataclass
class JointInfo:
    name: str
    type: str
    lower: float
    upper: float
    effort_limit: float | None  # of its actuator; None: not actuated
    child: str


@dataclass
class Leg:
    """The pitch (and roll) joints of the chain from where the legs branch to one foot."""

    foot: str
    hip: str
    knee: str
    ankle: str
    chain: list[str]  # every one-dof joint from the branch to the foot
    hip_roll: str | None = None
    ankle_roll: str | None = None


@dataclass
class Posture:
    angles: dict[str, float]
    com_offset: np.ndarray  # CoM ground projection minus the feet's centre [m] (2,)
    com_height: float  # above the soles [m]
    converged: bool


@dataclass
class Survey:
    mass: float
    height: float  # highest body origin above the lowest foot point at zero posture [m]
    floating_bases: list[str]
    joints: list[JointInfo]
    welds: list[str] = field(default_factory=list)


def one_dof_joints(plant: MultibodyPlant, instance: ModelInstanceIndex) -> list:
    return [plant.get_joint(j) for j in plant.GetJointIndices(instance)
            if plant.get_joint(j).num_velocities() == 1]


# The last plant's inboard joints by child body: the survey walks from every
# candidate foot to the base, and a scan of the joints per step would make a
# long chain cost its length cubed. Indices and a weak reference: the plant
# is not kept alive by it.
_inboard: list = [lambda: None, None, -1, {}]  # plant, instance, its joint count, the map


def inboard_joint(plant: MultibodyPlant, instance: ModelInstanceIndex, body):
    """The joint whose child is ``body`` (None for a root)."""
    plant_ref, instance_, count, by_child = _inboard
    if plant_ref() is not plant or instance_ != instance or count != plant.num_joints():
        by_child = {plant.get_joint(j).child_body().index(): j
                    for j in plant.GetJointIndices(instance)}
        _inboard[:] = [weakref.ref(plant), instance, plant.num_joints(), by_child]
    index = by_child.get(body.index())
    return None if index is None else plant.get_joint(index)


def free_root_bodies(plant: MultibodyPlant, instance: ModelInstanceIndex) -> list[str]:
    """Bodies that float freely after Finalize (the roots of the model's trees)."""
    roots = [plant.get_body(b) for b in plant.GetBodyIndices(instance)
             if plant.get_body(b).is_floating_base_body()]
    return [b.name() for b in roots]


def _effort_limits(plant: MultibodyPlant, instance) -> dict[str, float]:
    limits = {}
    for a in plant.GetJointActuatorIndices(instance):
        actuator = plant.get_joint_actuator(a)
        limits[actuator.joint().name()] = actuator.effort_limit()
    return limits


def subtree_mass(plant: MultibodyPlant, context, joint) -> float:
    """Mass of every body outboard of ``joint``."""
    bodies = plant.GetBodiesKinematicallyAffectedBy([joint.index()])
    return sum(plant.get_body(b).get_mass(context) for b in bodies)


def weld_candidates(plant: MultibodyPlant, instance, context) -> list[str]:
    """One-dof joints of hands and fingers (by name), and joints that move no mass
    (Drake cannot simulate a massless link on a revolute joint)."""
    names = []
    for joint in one_dof_joints(plant, instance):
        massless = subtree_mass(plant, context, joint) <= 0.0
        handlike = re.search(WELD_PATTERN, joint.name(), re.I) or re.search(
            WELD_PATTERN, joint.child_body().name(), re.I)
        if massless or handlike:
            names.append(joint.name())
    return names


def survey(plant: MultibodyPlant, instance: ModelInstanceIndex,
           foot_points: dict[str, np.ndarray]) -> Survey:
    """``foot_points``: candidate feet and their sole points in the body frame
    (may be empty; the height then uses the lowest body origin)."""
    context = plant.CreateDefaultContext()
    mass = sum(plant.get_body(b).get_mass(context) for b in plant.GetBodyIndices(instance))
    W = plant.world_frame()
    z = [plant.get_body(b).EvalPoseInWorld(context).translation()[2]
         for b in plant.GetBodyIndices(instance)]
    z_low = min(z)
    for body, points in foot_points.items():
        frame = plant.GetBodyByName(body, instance).body_frame()
        z_low = min(z_low, float(plant.CalcPointsPositions(context, frame, points.T, W)[2].min()))
    limits = _effort_limits(plant, instance)
    joints = [JointInfo(j.name(), j.type_name(), float(j.position_lower_limits()[0]),
                        float(j.position_upper_limits()[0]), limits.get(j.name()),
                        j.child_body().name())
              for j in one_dof_joints(plant, instance)]
    return Survey(mass, max(z) - z_low, free_root_bodies(plant, instance), joints,
                  welds=weld_candidates(plant, instance, context))


def leg_branch(plant: MultibodyPlant, instance, base: str, foot: str) -> str:
    """Where the leg to ``foot`` leaves the rest of the robot: the first body
    above the foot with another limb that reaches the ground (GROUND_BAND,
    LIMB_JOINTS; zero posture). With the legs on a pelvis below a torso base,
    it is the pelvis, and the waist joints are not part of the leg. The base
    where no other limb reaches the ground (one foot only)."""
    context = plant.CreateDefaultContext()
    plant.SetFreeBodyPose(context, plant.GetBodyByName(base, instance), RigidTransform())
    world = plant.world_body().index()
    children: dict = {}
    for j in plant.GetJointIndices(instance):
        joint = plant.get_joint(j)
        if joint.parent_body().index() != world:
            children.setdefault(joint.parent_body().index(), []).append(joint)

    def reaches(joint, z_max: float) -> bool:
        """Whether the limb below ``joint`` has a body at most z_max high
        with LIMB_JOINTS one-dof joints above it (from the branch)."""
        stack = [(joint, int(joint.num_velocities() == 1))]
        while stack:
            joint, count = stack.pop()
            body = joint.child_body()
            if count >= LIMB_JOINTS and body.EvalPoseInWorld(context).translation()[2] <= z_max:
                return True
            stack.extend((j, count + (j.num_velocities() == 1))
                         for j in children.get(body.index(), []))
        return False

    body = plant.GetBodyByName(foot, instance)
    z_max = body.EvalPoseInWorld(context).translation()[2] + GROUND_BAND
    while body.name() != base:
        joint = inboard_joint(plant, instance, body)
        if joint is None or joint.parent_body().index() == world:
            return base
        parent = joint.parent_body()
        if any(reaches(j, z_max) for j in children.get(parent.index(), [])
               if j.index() != joint.index()):
            return parent.name()
        body = parent
    return base


def chain_joints(plant: MultibodyPlant, base: str, foot: str, instance) -> list:
    """One-dof joints from ``base`` down to ``foot`` (base first)."""
    body = plant.GetBodyByName(foot, instance)
    joints = []
    while body.name() != base:
        joint = inboard_joint(plant, instance, body)
        if joint is None:
            return []
        if joint.num_velocities() == 1:
            joints.append(joint)
        body = joint.parent_body()
    return joints[::-1]


def _axis_in_world(plant: MultibodyPlant, context, joint) -> np.ndarray | None:
    axis = getattr(joint, "revolute_axis", None)
    if axis is None:
        return None
    R_WF = joint.frame_on_child().CalcRotationMatrixInWorld(context)
    return R_WF.matrix() @ axis()


def find_leg(plant: MultibodyPlant, instance, base: str, foot: str) -> Leg | None:
    """The leg's hip, knee and ankle pitch joints: the revolute joints of the
    chain from where the leg branches (``leg_branch``) to the foot whose axis
    is nearest the world's lateral (y) axis in the model's zero posture (base
    upright); the knee is the one named so, or the middle one."""
    context = plant.CreateDefaultContext()
    plant.SetFreeBodyPose(context, plant.GetBodyByName(base, instance), RigidTransform())
    chain = chain_joints(plant, leg_branch(plant, instance, base, foot), foot, instance)
    pitch, roll = [], []
    for joint in chain:
        axis = _axis_in_world(plant, context, joint)
        if axis is not None and abs(axis[1]) > 0.9:
            pitch.append(joint.name())
        if axis is not None and abs(axis[0]) > 0.9:
            roll.append(joint.name())
    if len(pitch) < 3:
        return None
    knee = next((n for n in pitch[1:-1] if "knee" in n.lower()), pitch[len(pitch) // 2])
    hip_roll, ankle_roll = (roll[0], roll[-1]) if len(roll) >= 2 else (None, None)
    return Leg(foot, pitch[0], knee, pitch[-1], [j.name() for j in chain], hip_roll, ankle_roll)


def joint_groups(plant: MultibodyPlant, instance, legs: list[Leg],
                 welds: list[str]) -> dict[str, list[str]]:
    """Joints that are not welded, grouped: leg chains first, then by name."""
    leg_joints = {name for leg in legs for name in leg.chain}
    groups: dict[str, list[str]] = {}
    for joint in one_dof_joints(plant, instance):
        name = joint.name()
        if name in welds:
            continue
        group = "legs" if name in leg_joints else next(
            (g for g, pattern in GROUP_PATTERNS if g != "legs" and re.search(pattern, name, re.I)),
            None)
        if group is None:
            group = "legs" if re.search(GROUP_PATTERNS[0][1], name, re.I) else "other"
        groups.setdefault(group, []).append(name)
    return groups


def _bend_sign(plant: MultibodyPlant, context, instance, leg: Leg, bend: float) -> float:
    """The sign that bends the knee forward: the foot swings back (-x, the
    model's forward being +x), within the knee's range where it allows."""
    joint = plant.GetJointByName(leg.knee, instance)
    foot = plant.GetBodyByName(leg.foot, instance)
    lower, upper = joint.position_lower_limits()[0], joint.position_upper_limits()[0]
    start = joint.get_angle(context)
    x = {}
    for sign in (1.0, -1.0):
        joint.set_angle(context, sign * bend)
        x[sign] = foot.EvalPoseInWorld(context).translation()[0]
    joint.set_angle(context, start)
    sign = 1.0 if x[1.0] <= x[-1.0] else -1.0
    if not lower <= sign * bend <= upper and lower <= -sign * bend <= upper:
        sign = -sign
    return sign


def standing_posture(plant: MultibodyPlant, instance, base: str, legs: list[Leg],
                     foot_points: dict[str, np.ndarray], knee_bend: float = KNEE_BEND,
                     fixed: dict[str, float] | None = None) -> Posture:
    """Knees bent by ``knee_bend``; each leg's hip and ankle pitch chosen so
    the soles keep the orientation they have in the zero posture and the CoM's
    ground projection is over the centre of the sole points, with the base
    upright. ``fixed``: other joints' angles (e.g. the arms)."""
    context = plant.CreateDefaultContext()
    base_body = plant.GetBodyByName(base, instance)
    plant.SetFreeBodyPose(context, base_body, RigidTransform())
    for name, angle in (fixed or {}).items():
        plant.GetJointByName(name, instance).set_angle(context, angle)
    feet = [plant.GetBodyByName(leg.foot, instance) for leg in legs]
    R_WF0 = [f.EvalPoseInWorld(context).rotation() for f in feet]
    angles = {leg.knee: _bend_sign(plant, context, instance, leg, knee_bend) * knee_bend
              for leg in legs}
    # Pitch joints move the CoM forward, roll joints (where the leg has a
    # hip and an ankle roll) sideways, both keeping the soles flat.
    unknowns = [n for leg in legs for n in (leg.hip, leg.ankle, leg.hip_roll, leg.ankle_roll)
                if n is not None]
    rolls = all(leg.hip_roll is not None for leg in legs)
    W = plant.world_frame()

    def apply(values: dict[str, float]) -> None:
        for name, angle in values.items():
            plant.GetJointByName(name, instance).set_angle(context, angle)

    def sole_positions() -> list[np.ndarray]:
        return [plant.CalcPointsPositions(context, f.body_frame(), foot_points[f.name()].T, W).T
                for f in feet]

    def residual(x: np.ndarray) -> np.ndarray:
        apply({**angles, **dict(zip(unknowns, x, strict=True))})
        r = []
        for foot, R0 in zip(feet, R_WF0, strict=True):
            R = foot.EvalPoseInWorld(context).rotation().multiply(R0.inverse())
            r.extend(R.ToAngleAxis().axis() * R.ToAngleAxis().angle())
        soles = sole_positions()
        centre = np.vstack(soles).mean(axis=0)
        p_WCm = plant.CalcCenterOfMassPositionInWorld(context, [instance])
        # CoM over the centre; weighted so 0.1 mm counts as 1 mrad of tilt
        r.extend(10.0 * (p_WCm - centre)[:2 if rolls else 1])
        r.extend(s[:, 2].min() - soles[0][:, 2].min() for s in soles[1:])  # soles level
        return np.array(r)

    x = np.zeros(len(unknowns))
    converged = False
    for _ in range(50):
        r = residual(x)
        J = np.empty((len(r), len(x)))
        for k in range(len(x)):
            dx = np.zeros(len(x))
            dx[k] = 1e-6
            J[:, k] = (residual(x + dx) - r) / 1e-6
        step = np.linalg.lstsq(J, r, rcond=None)[0]
        x = x - step
        if np.linalg.norm(step) < 1e-7:  # least squares: what cannot be zeroed stays
            converged = True
            break
    # A bent stance keeps its joints well inside a turn.
    converged = converged and bool(np.all(np.abs(x) < 1.5))
    for name, value in zip(unknowns, x, strict=True):
        angles[name] = float(math.remainder(value, 2 * math.pi))
    apply(angles)
    soles = np.vstack(sole_positions())
    centre = soles.mean(axis=0)
    p_WCm = plant.CalcCenterOfMassPositionInWorld(context, [instance])
    return Posture({**(fixed or {}), **angles}, p_WCm[:2] - centre[:2],
                   float(p_WCm[2] - soles[:, 2].min()), converged)


def outside_limits(plant: MultibodyPlant, instance, angles: dict[str, float]) -> list[str]:
    """Joints whose angle is outside the joint's range, as readable lines."""
    lines = []
    for name, angle in angles.items():
        joint = plant.GetJointByName(name, instance)
        lower, upper = joint.position_lower_limits()[0], joint.position_upper_limits()[0]
        if not lower <= angle <= upper:
            lines.append(f"{name} = {angle:.3f} rad is outside [{lower:.3f}, {upper:.3f}]")
    return lines


def posture_within_limits(plant: MultibodyPlant, instance, welds: list[str]) -> dict[str, float]:
    """Angles for the joints whose range excludes 0: just inside the nearer limit."""
    angles = {}
    for joint in one_dof_joints(plant, instance):
        lower, upper = joint.position_lower_limits()[0], joint.position_upper_limits()[0]
        if joint.name() in welds or lower <= 0.0 <= upper:
            continue
        margin = min(0.05, 0.5 * (upper - lower))
        angles[joint.name()] = lower + margin if lower > 0.0 else upper - margin
    return angles


def com_offset(plant: MultibodyPlant, instance, base: str, angles: dict[str, float],
               foot_points: dict[str, np.ndarray]) -> np.ndarray:
    """The CoM's ground projection minus the centre of the sole points [m]
    in posture ``angles`` (other joints at 0, base upright)."""
    context = plant.CreateDefaultContext()
    plant.SetFreeBodyPose(context, plant.GetBodyByName(base, instance), RigidTransform())
    for name, angle in angles.items():
        plant.GetJointByName(name, instance).set_angle(context, angle)
    W = plant.world_frame()
    soles = np.vstack([plant.CalcPointsPositions(
        context, plant.GetBodyByName(body, instance).body_frame(), p.T, W).T
        for body, p in foot_points.items()])
    p_WCm = plant.CalcCenterOfMassPositionInWorld(context, [instance])
    return p_WCm[:2] - soles.mean(axis=0)[:2]
