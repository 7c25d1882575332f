"""Support phases and per-point allocation settings, from the scenario's
names to the stages' index arrays; the faces contacts press on (their axes,
each point's friction pyramid, the load shares) and the initial support the
controller starts from, checked in the initial posture."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.primitives import AffineSystem

from hyon.model.checks.standing import check_static_torques, static_torques
from hyon.model.loader import RobotInfo
from hyon.scenario.contacts import RELATIVE_SPREAD, Span, check_support_spans
from hyon.scenario.errors import choices, key_error
from hyon.scenario.schema import FACE_SIDES, Robot, Scenario, SceneBox
from systems import support_polygon as sp
from systems.allocation.wrench.whole_wrench import LoadShare, Pyramids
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


def face_axes(box: SceneBox, side: str) -> np.ndarray:
    """(3, 3) rows n_W, t1_W, t2_W of the box's face ``side`` (one of
    FACE_SIDES): its outward normal (from the surface toward the robot, which
    pushes against it) and two of its edges, right-handed (t1 x t2 = n)."""
    k = "xyz".index(side[1])
    R_WBox = RotationMatrix(RollPitchYaw(np.array(box.rpy))).matrix()
    n, a, b = R_WBox[:, k], R_WBox[:, (k + 1) % 3], R_WBox[:, (k + 2) % 3]
    return np.array([n, a, b]) if side[0] == "+" else np.array([-n, b, a])


# A foot on the ground: normal up, the pyramid along world x and y (the
# allocation's feet, bit for bit).
GROUND_AXES = np.eye(3)[[2, 0, 1]]


def face_allocation(scenario: Scenario, robot: RobotInfo
                    ) -> tuple[list[LoadShare], np.ndarray | None]:
    """The face contacts' load shares (``face.share``, over each contact's
    points) and every point's tangential weight (1 on the feet; None where
    every one is 1, the allocation as without the key)."""
    shares, tangential, start = [], [], 0
    for contact, points in zip(scenario.robot.contacts, robot.contact_sets, strict=True):
        k = len(points.p_BS)
        face = contact.face
        if face is not None and face.share is not None:
            shares.append(LoadShare(tuple(range(start, start + k)), float(face.share)))
        tangential += [1.0 if face is None else float(face.tangential_weight)] * k
        start += k
    return shares, (None if all(c == 1.0 for c in tangential) else np.array(tangential))


def check_face_static_torques(scenario: Scenario, plant: MultibodyPlant, robot: RobotInfo,
                              where: str) -> None:
    """The pre-run effort-limit check (hyon.model.checks.standing) with the
    face contacts carrying what the controller gives them (their shares),
    not the feet alone: a hand's load is its arm's to hold."""
    pyramids, ground = contact_pyramids(scenario, robot)
    shares, tangential = face_allocation(scenario, robot)
    tau = static_torques(plant, plant.CreateDefaultContext(), robot.instance,
                         robot.contact_sets, robot.joint_names, scenario.controller,
                         (pyramids, ground, shares, tangential))
    check_static_torques(tau, robot.tau_max, robot.joint_names, robot.scenario_limited, where)


def contact_pyramids(scenario: Scenario, robot: RobotInfo) -> tuple[Pyramids, np.ndarray]:
    """Each contact point's normal and friction pyramid (world frame), and
    whether it is a ground foot's (its contact has no ``face``): a face gives
    its points its axes (``face_axes``) and its ``friction``, by default the
    feet's ``controller.friction_coefficient``."""
    boxes = {box.name: box for box in scenario.scene.boxes}
    mu_feet = scenario.controller.friction_coefficient
    axes, mu, ground = [], [], []
    for contact, points in zip(scenario.robot.contacts, robot.contact_sets, strict=True):
        k = len(points.p_BS)
        face = contact.face
        if face is None:
            frame, friction = GROUND_AXES, mu_feet
        else:
            assert face.side in FACE_SIDES and face.box in boxes  # checked on loading
            frame = face_axes(boxes[face.box], face.side)
            friction = mu_feet if face.friction is None else face.friction
        axes += [frame] * k
        mu += [float(friction)] * k
        ground += [face is None] * k
    n_W, t1_W, t2_W = np.array(axes).reshape(-1, 3, 3).transpose(1, 0, 2)
    return Pyramids(n_W.copy(), t1_W.copy(), t2_W.copy(), np.array(mu)), np.array(ground)


def face_normals(scenario: Scenario) -> list[np.ndarray | None]:
    """Per contact body, the unit normal n_W of the face it presses on (the
    first row of ``face_axes``), None for a ground foot."""
    boxes = {box.name: box for box in scenario.scene.boxes}
    return [None if contact.face is None
            else face_axes(boxes[contact.face.box], contact.face.side)[0]
            for contact in scenario.robot.contacts]


def check_initial_support(plant, instance, contact_sets, where: str,
                          faces: tuple[Pyramids, list[LoadShare]] | None = None,
                          all_sets: Sequence = ()) -> None:
    """In the initial posture (the plant's default context) the contact
    points (the ground feet's: the caller leaves out face contacts) must
    span a polygon and the CoM's ground projection must lie in it:
    otherwise the robot starts falling (points of two feet on one line side
    by side; one foot listed while the CoM is between both). With
    ``faces`` (the pyramids and the faces' load shares of the points of
    ``all_sets``, the feet's and the face contacts' in the scenario's
    order), the CoM must lie in their static support region, the shares
    held, instead."""
    context = plant.CreateDefaultContext()
    W = plant.world_frame()

    def positions(sets) -> np.ndarray:
        return np.vstack([plant.CalcPointsPositions(
            context, plant.GetBodyByName(c.body, instance).body_frame(),
            np.asarray(c.p_BS, dtype=float).reshape(-1, 3).T, W).T for c in sets])

    p_WS = positions(contact_sets)
    hull = sp.convex_hull(p_WS[:, :2].tolist())
    extent = float(np.ptp(p_WS[:, :2], axis=0).max())
    if len(hull) < 3 or sp.polygon_area(hull) <= RELATIVE_SPREAD * extent ** 2:
        raise key_error(where, "robot.contacts",
                        "in the initial posture the contact points lie on one line on the "
                        "ground, a support of no area on which no CoP can be held; give the "
                        "feet points that span a polygon (their soles' corners)")
    com = plant.CalcCenterOfMassPositionInWorld(context, [instance])[:2]
    if faces is not None and all_sets:
        pyramids, shares = faces
        polygon = [tuple(v) for v in static_support_region(
            positions(all_sets), *pyramids, 1.0, shares=shares)[0]]
        if not (len(polygon) >= 3 and sp.contains(polygon, com, tol=1e-9)):
            near = np.array(sp.nearest_point(polygon, com)) if polygon else com + np.inf
            raise key_error(where, "robot.contacts",
                            f"in the initial posture the CoM's ground projection {_mm(com)} "
                            f"is {1e3 * float(np.linalg.norm(com - near)):.0f} mm outside the "
                            "static support region of the feet and the face contacts (their "
                            "shares held), so the robot starts falling; give a posture "
                            "(robot.initial_posture, robot.base_xy) with the CoM in it, or "
                            "another face.share")
        return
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
    phases, spans = support_phases(scenario, robot, where)
    check_support_spans([contacts_span(robot), *spans], where)
    if model is not None:
        # The ground feet's polygon (a face contact, a hand on a table, is not in
        # it), or with face contacts on their faces from the start the static
        # support region of all of them, as the CoP clamp holds the CoP in.
        faces = None
        if any(robot.on_face) and not scenario.controller.reach.enabled:
            faces = contact_pyramids(scenario, robot)[0], face_allocation(scenario, robot)[0]
        check_initial_support(*model, robot.ground_sets or robot.contact_sets, where,
                              faces, robot.contact_sets)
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
