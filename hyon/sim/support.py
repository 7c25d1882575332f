"""Support phases and per-point allocation settings, from the scenario's
names to the stages' index arrays."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.primitives import AffineSystem

from hyon.model.loader import RobotInfo
from hyon.scenario.contacts import Span, check_initial_support, check_support_spans
from hyon.scenario.errors import choices, key_error
from hyon.scenario.schema import Robot, Scenario
from hyon.sim.scene import contact_pyramids, face_allocation
from systems.contacts.share_ramps import ShareSchedule
from systems.contacts.support_region import static_support_region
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


def contacts_span(robot: RobotInfo) -> Span:
    """The span all contacts together must be able to have (points taken from
    geometry included), whatever the posture."""
    bodies = _active_bodies(robot, np.ones(len(robot.point_labels)))
    key = "robot.contacts" if len(bodies) > 1 else "robot.contacts[0].points"
    return bodies, key, "the contact points"


def support_phases(scenario: Scenario, robot: RobotInfo, where: str
                   ) -> tuple[list[SupportPhase], list[Span]]:
    """The scenario's support phases, and the span each must be able to have
    (hyon.scenario.contacts.check_support_spans)."""
    index = {name: i for i, name in enumerate(robot.joint_names)}
    phases, spans = [], []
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
                raise key_error(where, f"{key}.held_joints", f"unknown joint "
                                f"{name!r}; valid choices: {choices(index)}")
            held[index[name]] = 1.0
            angles[index[name]] = angle
        if not (np.isfinite(phase.start) and phase.start >= 0.0 and np.isfinite(phase.ramp)
                and phase.ramp >= 0.0):
            raise key_error(where, key, "start and ramp must be >= 0")
        spans.append((_active_bodies(robot, active), f"{key}.active_contacts",
                      "the active contacts"))
        phases.append(SupportPhase(phase.start, active, target, held, angles, phase.ramp))
        previous_angles = angles
    return phases, spans


def _lists(phase, contact) -> bool:
    """Whether a support phase has ``contact`` active (a phase that lists
    none has every contact)."""
    return not phase.active_contacts or contact.name in phase.active_contacts


def _shared(contact) -> bool:
    """A contact on a scene face with a load share."""
    return contact.face is not None and contact.face.share is not None


def ramped_face_contacts(scenario: Scenario) -> list[int]:
    """The indices (in ``robot.contacts``) of the face contacts with a
    ``face.share`` whose activity the support phases change: their shares
    are ramped (systems.contacts.share_ramps), not stepped."""
    phases = scenario.controller.support_schedule
    return [i for i, contact in enumerate(scenario.robot.contacts)
            if _shared(contact) and len({_lists(p, contact) for p in phases}) > 1]


def share_schedule(scenario: Scenario) -> ShareSchedule:
    """The support phases as each face share sees them (in the order of
    ``face_allocation``'s shares): whether each phase lists its contact."""
    faced = [c for c in scenario.robot.contacts if _shared(c)]
    phases = scenario.controller.support_schedule
    return ShareSchedule(
        [p.start for p in phases], [p.ramp for p in phases],
        [[float(_lists(p, c)) for c in faced] for p in phases],
        [float(c.face.share) for c in faced])


def initial_region(scenario: Scenario, robot: RobotInfo) -> Callable[[np.ndarray], np.ndarray]:
    """The static support region of every contact point at ``p_WS`` (alpha x 3,
    the scenario's order), the faces' shares held: vertices (N, 2)."""
    pyramids, _ = contact_pyramids(scenario, robot)
    shares, _ = face_allocation(scenario, robot)

    def region(p_WS: np.ndarray) -> np.ndarray:
        return static_support_region(p_WS, *pyramids, 1.0, shares=shares)[0]

    return region


def add_support_sources(builder, scenario: Scenario, robot: RobotInfo, where: str,
                        model: tuple[MultibodyPlant, object] | None = None) -> dict:
    """The four schedule signals: a SupportSchedule (its state, updated at the
    phases' changes) when the scenario has phases, otherwise C++ constants
    (everything active). ``model`` (the controller's plant and the robot's
    instance) adds the checks of the initial posture."""
    phases, spans = support_phases(scenario, robot, where)
    check_support_spans([contacts_span(robot), *spans], where)
    if model is not None:
        # The ground feet's polygon (a face contact, a hand on a table, is not in
        # it), or with face contacts on their faces from the start the static
        # support region of all of them, as the CoP clamp holds the CoP in.
        region = initial_region(scenario, robot) if any(robot.on_face) and \
            not scenario.controller.reach.enabled else None
        check_initial_support(*model, robot.ground_sets or robot.contact_sets, where,
                              region, robot.contact_sets)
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
                raise key_error(where, f"{key}.weight", "must be positive")
            weights.append(point.weight)
            if point.force:
                if len(point.force) != 3 or not np.all(np.isfinite(point.force)):
                    raise key_error(where, f"{key}.force", "must be 3 finite numbers")
                fixed[i] = np.array(point.force, dtype=float)
            i += 1
    w = np.array(weights)
    return (None if np.all(w == w[0]) else w), (fixed or None)
