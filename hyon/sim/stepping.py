"""The capture-point step stage of the controller Diagram, made when the
scenario's ``controller.stepping.enabled`` says so (otherwise the controller
is exactly the standing one), and the note on a robot whose feet cannot
carry the swing dampers at the control tick."""

from __future__ import annotations

import dataclasses
import logging

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

from hyon.model.loader import RobotInfo
from hyon.model.survey import inboard_joint
from hyon.scenario.errors import choices, key_error
from hyon.scenario.schema import Scenario
from systems.kinematics import ContactSet
from systems.stepping.records import StepSettings
from systems.stepping.stage import StepStage

log = logging.getLogger("hyon.model")

# A damper applied once per control tick on an inertia I is stable while
# D dt / I < 2 (explicit, its velocity scaled by 1 - D dt / I each tick).
TICK_DAMPING_LIMIT = 2.0


def feet_points(robot: RobotInfo) -> list[np.ndarray]:
    """The contact points' indices, one array per contact body."""
    return [np.array([i for i, p in enumerate(robot.point_labels)
                      if p.startswith(label + "/")]) for label in robot.contact_labels]


def step_settings(scenario: Scenario) -> StepSettings:
    c = scenario.controller.stepping
    fields = {f.name for f in dataclasses.fields(StepSettings)}
    return StepSettings(settle_tolerance=scenario.report.settle_tolerance,
                        **{k: v for k, v in dataclasses.asdict(c).items() if k in fields})


def swing_damping_ratios(plant: MultibodyPlant, instance: ModelInstanceIndex,
                         contact_sets: list[ContactSet], damping: float, period: float
                         ) -> list[tuple[str, str, float, float]]:
    """For each foot, the per-point swing dampers' D_rot dt / I about the
    joint that carries the foot: D_rot = D sum_i |a x (p_i - o)|^2 (a, o the
    joint's axis and origin in the foot), I the foot's inertia about that
    axis. Returns (foot, joint, ratio, damping at the limit) per foot."""
    context = plant.CreateDefaultContext()
    out = []
    for contact in contact_sets:
        foot = plant.GetBodyByName(contact.body, instance)
        joint = inboard_joint(plant, instance, foot)
        if joint is None or joint.type_name() != "revolute":
            continue
        X_BJ = joint.frame_on_child().CalcPoseInBodyFrame(context)
        a_B = X_BJ.rotation().matrix() @ np.asarray(joint.revolute_axis())
        p_BJ = X_BJ.translation()
        inertia = foot.CalcSpatialInertiaInBodyFrame(context).Shift(p_BJ)
        I_a = float(a_B @ inertia.CalcRotationalInertia().CopyToFullMatrix3() @ a_B)
        levers = sum(float(np.sum(np.cross(a_B, p - p_BJ) ** 2)) for p in contact.p_BS)
        if I_a <= 0.0 or levers <= 0.0:
            continue
        ratio = damping * levers * period / I_a
        out.append((contact.body, joint.name(), ratio, TICK_DAMPING_LIMIT * I_a
                    / (levers * period)))
    return out


def note_swing_damping(plant: MultibodyPlant, instance: ModelInstanceIndex,
                       contact_sets: list[ContactSet], scenario: Scenario) -> None:
    """A note when the control tick cannot carry the swing dampers on some
    foot (the worst one named): a robot of its own may have lighter feet."""
    c = scenario.controller
    if c.stepping.swing_law != "points":
        return
    ratios = swing_damping_ratios(plant, instance, contact_sets, c.stepping.damping, c.period)
    if not ratios:
        return
    foot, joint, ratio, limit = max(ratios, key=lambda r: r[2])
    if ratio >= TICK_DAMPING_LIMIT:
        log.info(f"controller.stepping.damping: {c.stepping.damping:g} N s/m turns {foot} "
                 f"about {joint} at D dt / I = {ratio:.1f} per control tick (stable under "
                 f"{TICK_DAMPING_LIMIT:g}; over it the swing ankle chatters): keep it under "
                 f"{limit:.0f} N s/m for this robot")


def step_stage(scenario: Scenario, robot: RobotInfo,
               model: tuple[MultibodyPlant, ModelInstanceIndex], where: str) -> StepStage:
    """The ``stepping`` stage (the controller wires it between the support
    sources and the stages, and adds its swing torque)."""
    if len(robot.contact_labels) < 2:
        raise key_error(where, "controller.stepping.enabled", "a step needs at least two "
                        f"contact bodies (feet); the robot has {len(robot.contact_labels)}: "
                        f"{choices(robot.contact_labels)}")
    note_swing_damping(*model, robot.contact_sets, scenario)
    return StepStage(feet_points(robot), len(robot.joint_names), robot.posture_stiffness,
                     robot.q0, step_settings(scenario), scenario.controller.period)
