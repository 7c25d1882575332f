"""Support phases and per-point allocation settings, from the scenario's
names to the stages' index arrays."""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.primitives import AffineSystem

from hyon.model.loader import RobotInfo
from hyon.scenario.contacts import RELATIVE_SPREAD, check_support_span
from hyon.scenario.errors import ScenarioError, choices, key_error, located
from hyon.scenario.schema import Robot, Scenario
from systems import support_polygon as sp
from systems.support_schedule import PORTS, SupportPhase, SupportSchedule


def _points_of(labels: list[str], robot: RobotInfo, key: str, where: str) -> np.ndarray:
    """1.0 on the points of the named contacts (all points if none named)."""
    alpha = len(robot.point_labels)
    if not labels:
        return np.ones(alpha)
    mask = np.zeros(alpha)
    for label in labels:
        if label not in robot.contact_labels:
            raise key_error(where, key, f"unknown contact {label!r}; "
                            f"valid choices: {choices(robot.contact_labels)}")
        mask += [1.0 if p.startswith(label + "/") else 0.0 for p in robot.point_labels]
    return mask


def _active_bodies(robot: RobotInfo, active: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """(label, p_BS of its active points) per contact body."""
    bodies, start = [], 0
    for label, contact in zip(robot.contact_labels, robot.contact_sets, strict=True):
        points = np.asarray(contact.p_BS, dtype=float).reshape(-1, 3)
        bodies.append((label, points[active[start:start + len(points)] > 0.0]))
        start += len(points)
    return bodies


def check_contacts_span(robot: RobotInfo, where: str) -> None:
    """All contacts together must be able to span a support polygon (points
    taken from geometry included), whatever the posture."""
    bodies = _active_bodies(robot, np.ones(len(robot.point_labels)))
    key = "robot.contacts" if len(bodies) > 1 else "robot.contacts[0].points"
    check_support_span(bodies, where, key, "the contact points")


def support_phases(scenario: Scenario, robot: RobotInfo, where: str) -> list[SupportPhase]:
    index = {name: i for i, name in enumerate(robot.joint_names)}
    phases = []
    previous_angles = robot.q0.copy()
    for k, phase in enumerate(scenario.controller.support_schedule):
        key = f"controller.support_schedule[{k}]"
        active = _points_of(phase.active_contacts, robot, f"{key}.active_contacts", where)
        target = (_points_of(phase.com_target, robot, f"{key}.com_target", where)
                  if phase.com_target else active)
        held = np.zeros(len(index))
        angles = previous_angles.copy()
        for name, angle in phase.held_joints.items():
            if name not in index:
                raise ScenarioError(f"{located(where, f'{key}.held_joints')}: "
                                    f"key '{key}.held_joints': unknown joint "
                                    f"{name!r}; valid choices: {choices(index)}")
            held[index[name]] = 1.0
            angles[index[name]] = angle
        if not (np.isfinite(phase.start) and phase.start >= 0.0 and np.isfinite(phase.ramp)
                and phase.ramp >= 0.0):
            raise key_error(where, key, "start and ramp must be >= 0")
        check_support_span(_active_bodies(robot, active), where, f"{key}.active_contacts",
                           "the active contacts")
        phases.append(SupportPhase(phase.start, active, target, held, angles, phase.ramp))
        previous_angles = angles
    return phases


def check_initial_support(plant: MultibodyPlant, instance, robot: RobotInfo, where: str
                          ) -> None:
    """In the initial posture (the plant's default context) the contact
    points must span a polygon and the CoM's ground projection must lie in
    it: otherwise the robot starts falling (points of two feet on one line
    side by side; one foot listed while the CoM is between both)."""
    context = plant.CreateDefaultContext()
    W = plant.world_frame()
    p_WS = np.vstack([plant.CalcPointsPositions(
        context, plant.GetBodyByName(c.body, instance).body_frame(),
        np.asarray(c.p_BS, dtype=float).reshape(-1, 3).T, W).T for c in robot.contact_sets])
    hull = sp.convex_hull(p_WS[:, :2].tolist())
    extent = float(np.ptp(p_WS[:, :2], axis=0).max())
    if len(hull) < 3 or sp.polygon_area(hull) <= RELATIVE_SPREAD * extent ** 2:
        raise key_error(where, "robot.contacts",
                        "in the initial posture the contact points lie on one line on the "
                        "ground, a support of no area on which no CoP can be held; give the "
                        "feet points that span a polygon (their soles' corners)")
    com = plant.CalcCenterOfMassPositionInWorld(context, [instance])[:2]
    if not sp.contains(hull, com, tol=1e-9):
        near = np.array(sp.nearest_point(hull, com))
        raise key_error(where, "robot.contacts",
                        f"in the initial posture the CoM's ground projection {_mm(com)} "
                        f"is {1e3 * float(np.linalg.norm(com - near)):.0f} mm outside the "
                        "support polygon of the contact points, so the robot starts falling; "
                        "list every body that stands on the ground, or give a posture "
                        "(robot.initial_posture, robot.base_xy) with the CoM above them")


def _mm(p: np.ndarray) -> str:
    return "(" + ", ".join(str(round(1e3 * float(x))) for x in p) + ") mm"


def add_support_sources(builder, scenario: Scenario, robot: RobotInfo, where: str,
                        model: tuple[MultibodyPlant, object] | None = None) -> dict:
    """The four schedule signals: a SupportSchedule (its state, updated at the
    phases' changes) when the scenario has phases, otherwise C++ constants
    (everything active). ``model`` (the controller's plant and the robot's
    instance) adds the checks of the initial posture."""
    check_contacts_span(robot, where)
    if model is not None:
        check_initial_support(*model, robot, where)
    phases = support_phases(scenario, robot, where)
    if phases:
        schedule = builder.AddNamedSystem("support_schedule", SupportSchedule(
            phases, scenario.controller.period))
        return {name: schedule.GetOutputPort(name) for name in PORTS}
    alpha, n = len(robot.point_labels), len(robot.joint_names)
    values = {"active_contacts": np.ones(alpha), "com_target_weights": np.ones(alpha),
              "held_joints": np.zeros(n), "held_angles": robot.q0}
    return {name: builder.AddNamedSystem(name, time_independent_constant(values[name]))
            .get_output_port() for name in PORTS}


def time_independent_constant(value: np.ndarray) -> AffineSystem:
    """A C++ source y = y0 with no state and no input. ConstantVectorSource's
    output depends on time, so every stage caching something derived from it
    would recompute that every tick; this one's output never changes."""
    n = len(value)
    return AffineSystem(np.zeros((0, 0)), np.zeros((0, 0)), np.zeros(0), np.zeros((n, 0)),
                        np.zeros((n, 0)), np.asarray(value, dtype=float))


def point_allocation_settings(robot_cfg: Robot, where: str
                              ) -> tuple[np.ndarray | None, dict[int, np.ndarray] | None]:
    """Per-point weights W (None when all equal) and explicitly given forces."""
    weights, fixed = [], {}
    i = 0
    for c, contact in enumerate(robot_cfg.contacts):
        for j, point in enumerate(contact.points):
            key = f"robot.contacts[{c}].points[{j}]"
            if not (np.isfinite(point.weight) and point.weight > 0.0):
                raise ScenarioError(f"{located(where, f'{key}.weight')}: "
                                    f"key '{key}.weight' must be positive")
            weights.append(point.weight)
            if point.force:
                if len(point.force) != 3 or not np.all(np.isfinite(point.force)):
                    raise ScenarioError(f"{located(where, f'{key}.force')}: "
                                        f"key '{key}.force' must be 3 finite numbers")
                fixed[i] = np.array(point.force, dtype=float)
            i += 1
    w = np.array(weights)
    return (None if np.all(w == w[0]) else w), (fixed or None)
