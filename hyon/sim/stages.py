"""How each stage of the catalogue (hyon.sim.catalogue) is made from the
scenario: one function per system, each given the controller's model and the
systems made before it, each checking the scenario keys it reads.

The controller Diagram (hyon.sim.controller) calls them in the catalogue's
order and wires what they make by the signals the catalogue names.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import System
from pydrake.systems.primitives import PassThrough, ZeroOrderHold

from hyon.model.checks.gains import joint_inertias, note_tick_gains, tick_gains
from hyon.model.loader import RobotInfo
from hyon.scenario.errors import key_error
from hyon.scenario.names import unknown_name
from hyon.scenario.schema import Scenario
from hyon.sim.stepping import step_stage
from hyon.sim.support import (
    check_face_static_torques,
    contact_pyramids,
    face_allocation,
    point_allocation_settings,
    ramped_face_contacts,
    share_schedule,
)
from systems.allocation.allocator import Allocator
from systems.allocation.wrench.whole_wrench import Pyramids
from systems.balancer import Balancer
from systems.contacts.hand_point import ContactGate, HandPoint
from systems.contacts.reach import Reach, ReachSettings
from systems.contacts.region_clamp import RegionCopClamp
from systems.contacts.share_ramps import ShareRamps
from systems.cop_clamp import CopClamp
from systems.estimation.estimator import StateEstimator
from systems.kinematics import ContactKinematics
from systems.torque_mapping import TorqueMapping
from systems.trunk_orientation import TrunkOrientation
from systems.upper_body import UpperBodyStrategy, UpperBodyTorque


@dataclass(frozen=True)
class ControllerModel:
    """What every stage is made from: the scenario, the controller's own
    plant with the robot in it, and the robot as loaded (actuator order)."""

    scenario: Scenario
    plant: MultibodyPlant
    instance: ModelInstanceIndex
    robot: RobotInfo
    where: str  # the scenario file, for errors

    @property
    def with_moment(self) -> bool:
        """Whether the trunk term gives the CoP clamp and the allocator a moment."""
        return self.scenario.controller.trunk.enabled

    @property
    def gravity(self) -> np.ndarray:
        return self.plant.gravity_field().gravity_vector()

    @property
    def dynamic_shares(self) -> bool:
        """Whether the face shares are read every tick (input ``face_shares``):
        the reach ramps its contact's in, or support phases ramp theirs."""
        c = self.scenario.controller
        return c.reach.enabled or bool(ramped_face_contacts(self.scenario))

    @property
    def fixed_contacts(self) -> bool:
        """Whether the active contacts and the face shares are the same at
        every tick: no support phases, no step and no reach change them."""
        c = self.scenario.controller
        return not (c.support_schedule or c.stepping.enabled or self.dynamic_shares)

    @cached_property
    def pyramids(self) -> tuple[Pyramids, np.ndarray | None]:
        """Each point's normal and friction pyramid, and which points are feet
        on the ground (None: all of them, the controller as without faces),
        computed once for the stages that read them."""
        pyramids, ground = contact_pyramids(self.scenario, self.robot)
        return pyramids, (None if ground.all() else ground)


Built = dict[str, System]  # the systems made so far, by name


def kinematics(m: ControllerModel, built: Built) -> ContactKinematics:
    error = m.scenario.controller.model_error
    return ContactKinematics(m.plant, m.instance, m.robot.contact_sets, error.mass_scale,
                             np.array(error.com_offset))


def _mass_and_contacts(built: Built) -> tuple[float, int]:
    """The mass the controller believes in and alpha, as the kinematics has them."""
    return built["kinematics"].total_mass, built["kinematics"].num_contacts


def balancer(m: ControllerModel, built: Built) -> Balancer:
    c = m.scenario.controller.balancer
    return Balancer(*_mass_and_contacts(built), c.kp, c.kd, ground=m.pyramids[1],
                    target_offset=np.array(c.target_offset),
                    scale=(*c.kp_scale, *c.kd_scale))


def trunk_orientation(m: ControllerModel, built: Built) -> TrunkOrientation:
    trunk = m.scenario.controller.trunk
    names = [m.plant.get_body(i).name() for i in m.plant.GetBodyIndices(m.instance)]
    if trunk.body not in names:
        raise unknown_name(m.where, "controller.trunk.body", "body", trunk.body, names)
    return TrunkOrientation(m.plant, m.instance, trunk.body, trunk.kp, trunk.kd)


def cop_clamp(m: ControllerModel, built: Built) -> CopClamp:
    """With a contact on a scene face, the CoP is held in the active contacts'
    static support region while a face contact carries load
    (systems.contacts.region_clamp); feet alone, the feet's polygon."""
    mass, alpha = _mass_and_contacts(built)
    c = m.scenario.controller
    pyramids, ground = m.pyramids
    if ground is None:
        return CopClamp(mass, m.gravity, alpha, c.cop_margin, with_moment=m.with_moment)
    shares, _ = face_allocation(m.scenario, m.robot)
    return RegionCopClamp(mass, m.gravity, alpha, c.cop_margin, ground, pyramids, shares,
                          None if m.fixed_contacts else c.period, with_moment=m.with_moment,
                          dynamic_shares=m.dynamic_shares)


def upper_body_strategy(m: ControllerModel, built: Built) -> UpperBodyStrategy:
    """The upper-body strategy turns the trunk term's body: it needs the term."""
    c = m.scenario.controller
    if not c.trunk.enabled:
        raise key_error(m.where, "controller.upper_body.enabled",
                        "the upper-body strategy turns the trunk term's body; "
                        "set controller.trunk (enabled: true, body: ...)")
    return UpperBodyStrategy(built["kinematics"].total_mass, m.gravity, c.upper_body.max_lean,
                             c.upper_body.max_rate, c.upper_body.max_decel)


def upper_body_torque(m: ControllerModel, built: Built) -> UpperBodyTorque:
    return UpperBodyTorque(len(m.robot.joint_names))


def allocator(m: ControllerModel, built: Built) -> Allocator:
    c = m.scenario.controller
    weights, fixed = point_allocation_settings(m.scenario.robot, m.where)
    pyramids, ground = m.pyramids
    shares, tangential = face_allocation(m.scenario, m.robot)
    if ground is not None and not c.reach.enabled:  # the feet's check ran on loading
        check_face_static_torques(m.scenario, m.plant, m.robot, m.where)
    if c.reach.enabled:  # the reach's load share is the one share, read every tick
        points = reach_points(m)
        if [s.points for s in shares] != [tuple(points)]:
            raise key_error(m.where, "controller.reach.contact", "the reach ramps in its "
                            "contact's face.share, the one share of the scenario: give that "
                            "contact a face.share and leave it out of the other faces")
    return Allocator(built["kinematics"].num_contacts, c.allocation, c.friction_coefficient,
                     weights, fixed, with_moment=m.with_moment,
                     pyramids=None if ground is None else pyramids, ground=ground,
                     shares=shares, tangential_weights=tangential,
                     dynamic_shares=m.dynamic_shares,
                     period=None if ground is None else c.period)


def share_ramps(m: ControllerModel, built: Built) -> ShareRamps:
    """The face shares ramped in and out by the support phases that add or
    drop their contacts. The reach ramps its contact's share itself."""
    if m.scenario.controller.reach.enabled:
        raise key_error(m.where, "controller.reach.enabled", "the reach ramps its contact's "
                        "share from arrival, and the support phases add or drop a contact "
                        "with a face.share (whose share they ramp): use one of the two")
    shares, _ = face_allocation(m.scenario, m.robot)
    return ShareRamps(len(m.robot.point_labels), [s.points for s in shares],
                      share_schedule(m.scenario), m.scenario.controller.period)


def reach_points(m: ControllerModel) -> list[int]:
    """The indices of the reach's contact's points; it must press on a face."""
    label = m.scenario.controller.reach.contact
    labels = list(m.robot.contact_labels)
    if label not in labels:
        raise unknown_name(m.where, "controller.reach.contact", "contact", label, labels)
    i = labels.index(label)
    if m.scenario.robot.contacts[i].face is None:
        faced = [lab for lab, c in zip(labels, m.scenario.robot.contacts, strict=True) if c.face]
        raise unknown_name(m.where, "controller.reach.contact", "contact with a face", label,
                           faced)
    start = sum(len(c.p_BS) for c in m.robot.contact_sets[:i])
    return list(range(start, start + len(m.robot.contact_sets[i].p_BS)))


def reach(m: ControllerModel, built: Built) -> Reach:
    c = m.scenario.controller
    r = c.reach
    points = reach_points(m)
    pyramids = m.pyramids[0]
    share = m.scenario.robot.contacts[m.robot.contact_labels.index(r.contact)].face.share
    settings = ReachSettings(np.array(r.point), pyramids.n_W[points[0]], r.max_force,
                             r.clearance, tolerance=r.tolerance,
                             speed_tolerance=r.speed_tolerance, dwell=r.dwell,
                             share=0.0 if share is None else share, ramp=r.ramp, start=r.start)
    return Reach(len(m.robot.joint_names), settings, r.stiffness, r.damping, c.period)


def reach_hand(m: ControllerModel, built: Built) -> HandPoint:
    return HandPoint(len(m.robot.point_labels), len(m.robot.joint_names), reach_points(m))


def reach_contacts(m: ControllerModel, built: Built) -> ContactGate:
    return ContactGate(len(m.robot.point_labels), reach_points(m))


def stepping(m: ControllerModel, built: Built) -> System:
    return step_stage(m.scenario, m.robot, (m.plant, m.instance), m.where)


def torque_mapping(m: ControllerModel, built: Built) -> TorqueMapping:
    """The joint gains it applies are the scenario's, checked against what the
    control tick carries on the controller's own model
    (hyon.model.checks.gains), with a note for each one over its limit."""
    robot, c = m.robot, m.scenario.controller
    inertia = joint_inertias(m.plant, m.instance, robot.joint_names)
    gains = tick_gains(inertia, robot.joint_names, m.scenario.robot, robot.damping,
                       robot.posture_stiffness, robot.hold_damping, robot.hold_stiffness,
                       robot.friction, c, m.scenario.plant_config.time_step)
    note_tick_gains(gains, inertia, robot.joint_names, c)
    return TorqueMapping(gains.damping, gains.stiffness, robot.q0,
                         built["kinematics"].num_contacts, gains.hold_stiffness,
                         gains.hold_damping, c.null_space_damping)


def state_estimator(m: ControllerModel, built: Built) -> StateEstimator:
    """The estimator reads the station's IMU: ``controller.imu`` must name its
    body (that the model has it, hyon.scenario.names checks with the others)."""
    c = m.scenario.controller
    if not c.imu.body:
        raise key_error(m.where, "controller.imu.body", "is empty, but controller.state: "
                        "estimated reads the IMU; name the body it is on (e.g. "
                        f"{m.scenario.robot.floating_base})")
    return StateEstimator(m.plant, m.instance, m.scenario.robot.floating_base, c.imu.body,
                          RotationMatrix(RollPitchYaw(c.imu.mounting_rpy)),
                          m.robot.contact_sets, c.period, c.estimator.residual_threshold,
                          np.array(c.estimator.gyro_bias, dtype=float),
                          anchoring=[not face for face in m.robot.on_face],
                          point_speed_limit=c.estimator.point_speed_limit)


def stance_hold(m: ControllerModel, built: Built) -> ZeroOrderHold:
    """The active contacts held for one control tick: the estimator's stance."""
    return ZeroOrderHold(m.scenario.controller.period, len(m.robot.point_labels))


def measured_torque(m: ControllerModel, built: Built) -> PassThrough:
    """The torque sensors' reading, for the stages that read it."""
    return PassThrough(len(m.robot.joint_names))
