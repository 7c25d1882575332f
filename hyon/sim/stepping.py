"""The capture-point step stage wired into the controller Diagram, when the
scenario's ``controller.stepping.enabled`` says so (otherwise nothing is
added and the controller is exactly the standing one)."""

from __future__ import annotations

import dataclasses
import logging

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import DiagramBuilder, OutputPort
from pydrake.systems.primitives import Adder

from hyon.model.loader import RobotInfo
from hyon.model.survey import inboard_joint
from hyon.scenario.errors import ScenarioError, choices, located
from hyon.scenario.schema import Scenario
from systems.kinematics import ContactSet
from systems.stepping.stage import StepSettings, StepStage

log = logging.getLogger("hyon.model")

# A damper applied once per control tick on an inertia I is stable while
# D dt / I < 2 (explicit, its velocity scaled by 1 - D dt / I each tick).
TICK_DAMPING_LIMIT = 2.0

KINEMATICS_PORTS = ("com_position", "com_velocity", "contact_positions", "contact_jacobian",
                    "joint_positions", "joint_velocities")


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


def add_stepping(builder: DiagramBuilder, scenario: Scenario, robot: RobotInfo,
                 model: tuple[MultibodyPlant, ModelInstanceIndex], kinematics, support: dict,
                 desired_torque: OutputPort, where: str) -> tuple[dict, OutputPort]:
    """With stepping on: a ``stepping`` stage between the support sources and
    the stages (it overrides the active set and the CoM target while a step
    is on), and its swing torque added to ``desired_torque``. Returns the
    support signals and the torque port the stages and the export use."""
    if not scenario.controller.stepping.enabled:
        return support, desired_torque
    if len(robot.contact_labels) < 2:
        raise ScenarioError(f"{located(where, 'controller.stepping.enabled')}: "
                            "key 'controller.stepping.enabled': a step needs at "
                            f"least two contact bodies (feet); the robot has "
                            f"{len(robot.contact_labels)}: {choices(robot.contact_labels)}")
    note_swing_damping(*model, robot.contact_sets, scenario)
    n = len(robot.joint_names)
    stage = builder.AddNamedSystem("stepping", StepStage(
        feet_points(robot), n, robot.posture_stiffness, robot.q0, step_settings(scenario),
        scenario.controller.period))
    for port in KINEMATICS_PORTS:
        builder.Connect(kinematics.GetOutputPort(port), stage.GetInputPort(port))
    builder.Connect(support["active_contacts"], stage.get_support_active_contacts_input_port())
    builder.Connect(support["com_target_weights"],
                    stage.get_support_com_target_weights_input_port())
    cop_clamp = builder.GetSubsystemByName("cop_clamp")  # the stance hold's CoP budget
    builder.Connect(cop_clamp.get_desired_gaf_output_port(), stage.get_desired_gaf_input_port())
    builder.Connect(cop_clamp.get_desired_cop_output_port(), stage.get_desired_cop_input_port())
    total = builder.AddNamedSystem("swing_torque_sum", Adder(2, n))
    builder.Connect(desired_torque, total.get_input_port(0))
    builder.Connect(stage.get_swing_torque_output_port(), total.get_input_port(1))
    return ({**support, "active_contacts": stage.get_active_contacts_output_port(),
             "com_target_weights": stage.get_com_target_weights_output_port()},
            total.get_output_port())


def stepping_report(controller, root_context) -> dict:
    """The report's ``steps``: each step taken (trigger time, foot, planned
    landing point and reach, touch-down, the landed foot's tilt and slide
    from the controller's kinematics); nothing when stepping is off."""
    if not controller.HasSubsystemNamed("stepping"):
        return {}
    stage = controller.GetSubsystemByName("stepping")
    steps = stage.get_steps_output_port().Eval(stage.GetMyContextFromRoot(root_context))
    labels = controller.contact_labels
    context = stage.GetMyContextFromRoot(root_context)
    refused = stage.get_steps_refused_output_port().Eval(context)
    return {"steps_refused_s": list(refused), "steps": [{
        "time_s": s.time, "foot": labels[s.foot], "landing_xy_m": list(s.landing),
        "reach_m": s.reach, "capturable": s.capturable, "touchdown_time_s": s.touchdown_time,
        "landed_xy_m": None if s.landed is None else list(s.landed),
        "tilt_deg": s.tilt_deg, "slide_m": s.slide} for s in steps]}


def steps_lines(report: dict) -> list[str]:
    """The run summary's lines for the steps taken and those refused."""
    lines = []
    for i, s in enumerate(report.get("steps", []), 1):
        x, y = s["landing_xy_m"]
        td = ("no touch-down" if s["touchdown_time_s"] is None
              else f"touch-down {s['touchdown_time_s']:.3f} s")
        lines.append(f"step {i}: {s['time_s']:.3f} s, {s['foot']} to ({x:.3f}, {y:.3f}) m, "
                     f"reach {s['reach_m']:.3f} m, {td}"
                     + ("" if s["capturable"] else
                        "; the capture point is not capturable within reach"))
    for t in report.get("steps_refused_s", []):
        lines.append(f"at {t:.3f} s the capture point left the support with the "
                     "episode's steps spent (controller.stepping.max_steps): no step")
    return lines
