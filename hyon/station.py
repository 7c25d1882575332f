"""Diagram assembly: the simulated robot and the controller's stages.

Always built in the same order: plant and scene graph, robot, ground,
Finalize; the controller's own plant; the stages (each added by name);
the wiring; the contact monitor and the measurement logs; visualisation.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.common import RandomDistribution
from pydrake.geometry import (
    AddContactMaterial,
    Box,
    CollisionFilterDeclaration,
    GeometrySet,
    ProximityProperties,
)
from pydrake.math import RigidTransform
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    ExternallyAppliedSpatialForceMultiplexer,
    MultibodyPlant,
)
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    PrismaticJoint,
    SpatialInertia,
    UnitInertia,
)
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    Gain,
    LogVectorOutput,
    MatrixGain,
    Multiplexer,
    RandomSource,
    VectorLogSink,
    ZeroOrderHold,
)

from hyon.live import Viewer
from hyon.monitor import MeasurementLogs, add_measurement_logs
from hyon.robot import RobotInfo, add_robot, check_push_bodies, finalize_robot
from hyon.scenario import GroundStep, Scenario, StateNoise, Trapdoor
from hyon.signals import check_plot_joints
from hyon.support import add_support_sources, point_allocation_settings
from systems.allocator import Allocator
from systems.balancer import Balancer
from systems.cop_clamp import CopClamp
from systems.kinematics import ContactKinematics
from systems.pushes import PushSchedule, PushSource
from systems.torque_mapping import TorqueMapping
from systems.torque_servo import TorqueServo

STAGE_NAMES = ("kinematics", "balancer", "cop_clamp", "allocator", "torque_mapping",
               "torque_servo", "pushes")


@dataclass
class Station:
    diagram: Diagram
    plant: MultibodyPlant
    controller_plant: MultibodyPlant
    robot: RobotInfo
    mass: float
    # What the report measures is rebuilt from (hyon.monitor.Measurements).
    measurement_logs: MeasurementLogs
    stages: dict = field(default_factory=dict)
    # Stages' non-finite-input flags, in FAULT_STAGES order.
    fault_log: VectorLogSink | None = None
    # The allocator's [kind, closed-form max f_z, commanded max f_z] per sample.
    allocation_log: VectorLogSink | None = None

    def stage(self, name: str):
        return self.stages[name]

    def latch_holds(self, root_context) -> None:
        """Starts every sampling hold at its input's initial value, so the logs'
        first sample shows the controller's first tick rather than zeros."""
        for hold in self.diagram.GetSystems():
            if not isinstance(hold, ZeroOrderHold):
                continue
            context = hold.GetMyMutableContextFromRoot(root_context)
            context.SetDiscreteState(hold.get_input_port().Eval(context))


def add_ground(plant: MultibodyPlant, friction: float,
               steps: list[GroundStep] | None = None):
    """The floor and its steps; returns the floor's collision geometry."""
    props = ProximityProperties()
    AddContactMaterial(friction=CoulombFriction(friction, friction), properties=props)
    world = plant.world_body()
    # A thick box rather than a HalfSpace: same contact, and no warning from
    # the deformable-contact engine, which does not support half spaces.
    X_WG = RigidTransform([0.0, 0.0, -0.5])
    floor = plant.RegisterCollisionGeometry(world, X_WG, Box(20.0, 20.0, 1.0), "ground",
                                            props)
    plant.RegisterVisualGeometry(world, RigidTransform([0.0, 0.0, -0.005]),
                                 Box(4.0, 4.0, 0.01), "ground", [0.55, 0.55, 0.5, 1.0])
    for i, step in enumerate(steps or []):
        X_WStep, box = RigidTransform(np.array(step.center)), Box(*step.size)
        plant.RegisterCollisionGeometry(world, X_WStep, box, f"step_{i}", props)
        plant.RegisterVisualGeometry(world, X_WStep, box, f"step_{i}", [0.45, 0.4, 0.35, 1.0])
    return floor


TRAPDOOR_MASS = 5.0  # [kg]
TRAPDOOR_HOLD = 3000.0  # [N] upward while closed, far above the weight it carries


def add_trapdoors(plant: MultibodyPlant, scene_graph, trapdoors: list[Trapdoor],
                  friction: float, ground_id) -> list[PushSchedule]:
    """Each trapdoor is a box on a vertical prismatic joint, held against the
    joint's upper limit until its drop time and then free to fall ``depth``
    to its lower limit (it passes through the floor, which it does not touch).
    Returns the holding forces' schedules."""
    if not trapdoors:
        return []
    props = ProximityProperties()
    AddContactMaterial(friction=CoulombFriction(friction, friction), properties=props)
    instance = plant.AddModelInstance("trapdoors")
    holds, ids = [], []
    for i, door in enumerate(trapdoors):
        sx, sy, sz = door.size
        body = plant.AddRigidBody(f"trapdoor_{i}", instance, SpatialInertia(
            TRAPDOOR_MASS, np.zeros(3), UnitInertia.SolidBox(sx, sy, sz)))
        X_BG = RigidTransform([0.0, 0.0, -sz / 2])  # the body frame is on the top face
        box = Box(sx, sy, sz)
        ids.append(plant.RegisterCollisionGeometry(body, X_BG, box, f"trapdoor_{i}", props))
        plant.RegisterVisualGeometry(body, X_BG, box, f"trapdoor_{i}", [0.6, 0.35, 0.3, 1.0])
        rest = plant.AddFrame(FixedOffsetFrame(
            f"trapdoor_{i}_rest", plant.world_frame(), RigidTransform(np.array(door.top_center))))
        plant.AddJoint(PrismaticJoint(f"trapdoor_{i}_slide", rest, body.body_frame(),
                                      [0.0, 0.0, 1.0], -door.depth, 0.0))
        holds.append(PushSchedule(body.index(), np.zeros(3),
                                  np.array([0.0, 0.0, TRAPDOOR_HOLD]), 0.0, door.drop_time))
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeBetween(GeometrySet(ids), GeometrySet(ground_id)))
    return holds


def _connect_servo_sensors(builder, plant, instance, robot: RobotInfo, servo: TorqueServo,
                           noise_std: float, period: float) -> None:
    """The servo's own sensors, in Drake's C++ systems: the true joint
    velocities picked out of the plant state, and torque-sensor noise."""
    n = len(robot.joint_names)
    nx = plant.num_positions(instance) + plant.num_velocities(instance)
    select = np.zeros((n, nx))
    select[np.arange(n), robot.velocity_indices] = 1.0
    picker = builder.AddNamedSystem("servo_joint_velocities", MatrixGain(select))
    builder.Connect(plant.get_state_output_port(instance), picker.get_input_port())
    builder.Connect(picker.get_output_port(), servo.get_joint_velocities_input_port())
    if noise_std > 0.0:
        source = builder.AddNamedSystem("torque_sensor_noise", RandomSource(
            RandomDistribution.kGaussian, n, period))
        gain = builder.AddNamedSystem("torque_sensor_noise_std", Gain(noise_std, n))
        builder.Connect(source.get_output_port(), gain.get_input_port())
        noise = gain.get_output_port()
    else:
        noise = builder.AddNamedSystem("torque_sensor_noise",
                                       ConstantVectorSource(np.zeros(n))).get_output_port()
    builder.Connect(noise, servo.get_sensor_noise_input_port())


def _sensed_state(builder, plant, instance, robot: RobotInfo, noise: StateNoise,
                  period: float):
    """The robot state as the controller reads it: exact, or with Gaussian
    joint noise added by Drake's C++ RandomSource, Gain and Adder."""
    state = plant.get_state_output_port(instance)
    if noise.position <= 0.0 and noise.velocity <= 0.0:
        return state
    nx = state.size()
    std = np.zeros(nx)
    velocity_rows = robot.velocity_indices
    position_rows = np.array([plant.GetJointByName(name, instance).position_start()
                              for name in robot.joint_names])
    std[position_rows] = noise.position
    std[velocity_rows] = noise.velocity
    source = builder.AddNamedSystem("joint_state_noise", RandomSource(
        RandomDistribution.kGaussian, nx, period))
    gain = builder.AddNamedSystem("joint_state_noise_std", Gain(std))
    adder = builder.AddNamedSystem("sensed_state", Adder(2, nx))
    builder.Connect(source.get_output_port(), gain.get_input_port())
    builder.Connect(state, adder.get_input_port(0))
    builder.Connect(gain.get_output_port(), adder.get_input_port(1))
    return adder.get_output_port()


FAULT_STAGES = ("kinematics", "balancer", "cop_clamp", "allocator", "torque_mapping")


def _sampled(builder, port, name: str, period: float):
    """The port's value held from the last control tick (a C++ ZeroOrderHold
    updated with the servo): logging and drawing the controller's signals then
    never makes the controller compute them again at another instant."""
    hold = builder.AddNamedSystem(name, ZeroOrderHold(period, port.size()))
    builder.Connect(port, hold.get_input_port())
    return hold.get_output_port()


def _log_faults(builder, stages: dict, control_period: float,
                period: float) -> VectorLogSink:
    """Logs the non-finite-input flag of each of FAULT_STAGES, in that order."""
    mux = builder.AddNamedSystem("faults", Multiplexer([1] * len(FAULT_STAGES)))
    for i, name in enumerate(FAULT_STAGES):
        builder.Connect(stages[name].get_fault_output_port(), mux.get_input_port(i))
    log = LogVectorOutput(_sampled(builder, mux.get_output_port(), "sampled_faults",
                                   control_period), builder, period)
    log.set_name("fault_log")
    return log


def make_station(scenario: Scenario, base_dir: Path, where: str,
                 builder: DiagramBuilder | None = None, viewer: Viewer | None = None) -> Station:
    """Builds the whole diagram. ``where`` names the scenario file in errors;
    ``viewer`` adds Meshcat (hyon.live)."""
    builder = builder or DiagramBuilder()
    robot_cfg = scenario.robot

    plant, scene_graph = AddMultibodyPlant(scenario.plant_config, builder)
    instance = add_robot(plant, robot_cfg, base_dir, where, friction=scenario.ground.friction)
    floor = add_ground(plant, scenario.ground.friction, scenario.ground.steps)
    trapdoor_holds = add_trapdoors(plant, scene_graph, scenario.ground.trapdoors,
                                   scenario.ground.friction, floor)
    check_push_bodies(plant, instance, scenario.pushes, where)
    plant.Finalize()
    robot = finalize_robot(plant, robot_cfg, instance, where, scenario.controller)
    check_plot_joints(robot, scenario.plot, where)

    # The controller believes in its own copy of the model.
    controller_plant = MultibodyPlant(0.0)
    controller_instance = add_robot(controller_plant, robot_cfg, base_dir, where, notes=False)
    controller_plant.Finalize()
    finalize_robot(controller_plant, robot_cfg, controller_instance, where)
    gravity = controller_plant.gravity_field().gravity_vector()

    c = scenario.controller
    kinematics = builder.AddNamedSystem("kinematics", ContactKinematics(
        controller_plant, controller_instance, robot.contact_sets,
        c.model_error.mass_scale, np.array(c.model_error.com_offset)))
    mass = kinematics.total_mass  # what the controller believes
    alpha = kinematics.num_contacts
    balancer = builder.AddNamedSystem("balancer", Balancer(
        mass, alpha, c.balancer.kp, c.balancer.kd))
    cop_clamp = builder.AddNamedSystem("cop_clamp", CopClamp(
        mass, gravity, alpha, c.cop_margin))
    weights, fixed = point_allocation_settings(robot_cfg, where)
    allocator = builder.AddNamedSystem("allocator", Allocator(
        alpha, c.allocation, c.friction_coefficient, weights, fixed))
    torque_mapping = builder.AddNamedSystem("torque_mapping", TorqueMapping(
        robot.damping, robot.posture_stiffness, robot.q0, alpha, robot.hold_stiffness,
        robot.hold_damping, c.null_space_damping))
    support = add_support_sources(builder, scenario, robot, where)
    servo = c.torque_servo
    torque_servo = builder.AddNamedSystem("torque_servo", TorqueServo(
        robot.tau_max, servo.bandwidth_hz, c.period, servo.delay_ticks, robot.qdot_max,
        robot.friction))
    pushes = builder.AddNamedSystem("pushes", PushSource([
        PushSchedule(plant.GetBodyByName(p.body, instance).index(), np.array(p.p_BQ),
                     np.array(p.force), p.start, p.duration) for p in scenario.pushes]))

    connect = builder.Connect
    connect(_sensed_state(builder, plant, instance, robot, c.state_noise, c.period),
            kinematics.get_state_input_port())
    for port in ("com_position", "com_velocity", "contact_positions"):
        connect(kinematics.GetOutputPort(port), balancer.GetInputPort(port))
    connect(support["com_target_weights"], balancer.get_com_target_weights_input_port())
    connect(support["active_contacts"], cop_clamp.get_active_contacts_input_port())
    connect(support["active_contacts"], allocator.get_active_contacts_input_port())
    for port in ("active_contacts", "held_joints", "held_angles"):
        connect(support[port], torque_mapping.GetInputPort(port))
    connect(balancer.get_user_force_output_port(), cop_clamp.get_user_force_input_port())
    for port in ("com_position", "contact_positions"):
        connect(kinematics.GetOutputPort(port), cop_clamp.GetInputPort(port))
    connect(cop_clamp.get_desired_gaf_output_port(), allocator.get_desired_gaf_input_port())
    connect(cop_clamp.get_desired_cop_output_port(), allocator.get_desired_cop_input_port())
    connect(kinematics.get_contact_positions_output_port(),
            allocator.get_contact_positions_input_port())
    connect(allocator.get_contact_forces_output_port(),
            torque_mapping.get_contact_forces_input_port())
    for port in ("contact_jacobian", "joint_positions", "joint_velocities"):
        connect(kinematics.GetOutputPort(port), torque_mapping.GetInputPort(port))
    connect(torque_mapping.get_desired_torque_output_port(),
            torque_servo.get_desired_torque_input_port())
    connect(torque_servo.get_torque_output_port(), plant.get_actuation_input_port(instance))
    _connect_servo_sensors(builder, plant, instance, robot, torque_servo, servo.sensor_noise,
                           c.period)
    spatial_forces = pushes.get_spatial_forces_output_port()
    if trapdoor_holds:  # the trapdoors' holding forces join the pushes
        supports = builder.AddNamedSystem("trapdoor_supports", PushSource(trapdoor_holds))
        mux = builder.AddNamedSystem("applied_forces_with_trapdoors",
                                     ExternallyAppliedSpatialForceMultiplexer(2))
        connect(spatial_forces, mux.get_input_port(0))
        connect(supports.get_spatial_forces_output_port(), mux.get_input_port(1))
        spatial_forces = mux.get_output_port()
    if viewer is not None:  # live, the buttons' pushes join the scheduled ones
        spatial_forces = viewer.add_pushes(builder, plant, robot_cfg, instance, spatial_forces)
    connect(spatial_forces, plant.get_applied_spatial_force_input_port())

    contact_forces = _sampled(builder, allocator.get_contact_forces_output_port(),
                              "sampled_contact_forces", c.period)
    desired_cop = _sampled(builder, cop_clamp.get_desired_cop_output_port(),
                           "sampled_desired_cop", c.period)
    measurement_logs = add_measurement_logs(
        builder, plant, robot, robot_cfg.floating_base, scenario.pushes,
        contact_forces=contact_forces, desired_cop=desired_cop,
        torque=torque_servo.get_torque_output_port(),
        push_force=pushes.get_push_force_output_port(),
        com_target_weights=support["com_target_weights"],
        period=scenario.report.sample_period)
    if viewer is not None:
        viewer.add_visuals(builder, plant, robot, contact_forces, desired_cop, spatial_forces)

    allocation_log = LogVectorOutput(
        _sampled(builder, allocator.get_allocation_status_output_port(),
                 "sampled_allocation_status", c.period), builder, scenario.report.sample_period)
    allocation_log.set_name("allocation_log")
    fault_log = _log_faults(
        builder, {"kinematics": kinematics, "balancer": balancer, "cop_clamp": cop_clamp,
                  "allocator": allocator, "torque_mapping": torque_mapping},
        c.period, scenario.report.sample_period)

    diagram = builder.Build()
    diagram.set_name("hyon")
    stages = {name: diagram.GetSubsystemByName(name) for name in STAGE_NAMES}
    return Station(diagram, plant, controller_plant, robot, mass, measurement_logs, stages,
                   fault_log, allocation_log)
