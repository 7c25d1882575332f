"""The simulated station: the plant and scene graph, the robot, the ground,
the trapdoors, the hydraulic torque servo, its sensors and the sensor noise,
the scheduled pushes; a Diagram exporting its ports, named by the robot's
model instance (manipulation-style), for the controller to be wired to.

Built in the same order every time: plant and scene graph, robot, ground,
Finalize; the pushes; the sensed state; the servo and its sensors; with
``hyon run --meshcat`` or ``--html`` the viewer's systems (hyon.view.live), which
need the scene graph in this builder.
"""

from __future__ import annotations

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
from pydrake.systems.framework import Diagram, DiagramBuilder, InputPort, OutputPort
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    Gain,
    MatrixGain,
    PassThrough,
    RandomSource,
)

from hyon.measure.signals import check_plot_joints
from hyon.model.loader import RobotInfo, add_robot, check_push_bodies, finalize_robot
from hyon.scenario.schema import GroundStep, Scenario, StateNoise, Trapdoor
from hyon.view.live import Viewer
from systems.plant.pushes import PushSchedule, PushSource
from systems.plant.torque_servo import TorqueServo
from systems.stepping.stage import MARKERS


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


class Station(Diagram):
    """The simulated station (module docstring). Ports, ``<robot>`` being the
    robot's model instance name (``port(suffix)``):

    - input ``<robot>.desired_torque``: the servo's command;
    - outputs ``<robot>.state`` (the true state [q; v]),
      ``<robot>.state_measured`` (as the controller reads it: with the
      scenario's joint noise, if any), ``<robot>.torque`` (delivered),
      ``contact_results``, ``push_force`` (each scheduled push's force);
    - with a viewer, inputs ``contact_forces``, ``desired_cop`` and
      ``desired_moment`` (drawn).
    """

    def __init__(self, scenario: Scenario, base_dir: Path, where: str,
                 viewer: Viewer | None = None):
        super().__init__()
        builder = DiagramBuilder()
        robot_cfg = scenario.robot
        plant, scene_graph = AddMultibodyPlant(scenario.plant_config, builder)
        instance = add_robot(plant, robot_cfg, base_dir, where,
                             friction=scenario.ground.friction)
        floor = add_ground(plant, scenario.ground.friction, scenario.ground.steps)
        trapdoor_holds = add_trapdoors(plant, scene_graph, scenario.ground.trapdoors,
                                       scenario.ground.friction, floor)
        check_push_bodies(plant, instance, scenario.pushes, where)
        plant.Finalize()
        robot = finalize_robot(plant, robot_cfg, instance, where, scenario.controller)
        check_plot_joints(robot, scenario.plot, where)
        self.plant, self.robot = plant, robot
        self.robot_name = plant.GetModelInstanceName(instance)

        c = scenario.controller
        connect = builder.Connect
        pushes = builder.AddNamedSystem("pushes", PushSource([
            PushSchedule(plant.GetBodyByName(p.body, instance).index(), np.array(p.p_BQ),
                         np.array(p.force), p.start, p.duration) for p in scenario.pushes],
            plant.time_step()))
        spatial_forces = pushes.get_spatial_forces_output_port()
        if trapdoor_holds:  # the trapdoors' holding forces join the pushes
            supports = builder.AddNamedSystem("trapdoor_supports",
                                              PushSource(trapdoor_holds, plant.time_step()))
            mux = builder.AddNamedSystem("applied_forces_with_trapdoors",
                                         ExternallyAppliedSpatialForceMultiplexer(2))
            connect(spatial_forces, mux.get_input_port(0))
            connect(supports.get_spatial_forces_output_port(), mux.get_input_port(1))
            spatial_forces = mux.get_output_port()
        if viewer is not None:  # live, the buttons' pushes join the scheduled ones
            spatial_forces = viewer.add_pushes(builder, plant, robot_cfg, instance,
                                               spatial_forces)
        connect(spatial_forces, plant.get_applied_spatial_force_input_port())

        sensed = _sensed_state(builder, plant, instance, robot, c.state_noise, c.period)
        servo = c.torque_servo
        torque_servo = builder.AddNamedSystem("torque_servo", TorqueServo(
            robot.tau_max, servo.bandwidth_hz, c.period, servo.delay_ticks, robot.qdot_max,
            robot.friction))
        connect(torque_servo.get_torque_output_port(), plant.get_actuation_input_port(instance))
        _connect_servo_sensors(builder, plant, instance, robot, torque_servo,
                               servo.sensor_noise, c.period)

        name = self.robot_name
        builder.ExportInput(torque_servo.get_desired_torque_input_port(),
                            f"{name}.desired_torque")
        builder.ExportOutput(plant.get_state_output_port(instance), f"{name}.state")
        builder.ExportOutput(sensed, f"{name}.state_measured")
        builder.ExportOutput(torque_servo.get_torque_output_port(), f"{name}.torque")
        builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")
        builder.ExportOutput(pushes.get_push_force_output_port(), "push_force")
        if viewer is not None:
            drawn = {}
            for signal, size in (("contact_forces", 3 * len(robot.point_labels)),
                                 ("desired_cop", 3), ("desired_moment", 3)):
                through = builder.AddNamedSystem(f"drawn_{signal}", PassThrough(size))
                builder.ExportInput(through.get_input_port(), signal)
                drawn[signal] = through.get_output_port()
            viewer.add_visuals(builder, plant, robot, drawn["contact_forces"],
                               drawn["desired_cop"], drawn["desired_moment"], spatial_forces)
            if c.stepping.enabled:  # the capture point, the planned footstep, the swing
                through = builder.AddNamedSystem("drawn_step_markers", PassThrough(MARKERS))
                builder.ExportInput(through.get_input_port(), "step_markers")
                viewer.add_step_markers(builder, through.get_output_port())
        builder.BuildInto(self)
        self.set_name("station")

    def port(self, suffix: str) -> str:
        """The name of the robot's port ``suffix`` (``state``, ``torque``, ...)."""
        return f"{self.robot_name}.{suffix}"

    def get_desired_torque_input_port(self) -> InputPort:
        return self.GetInputPort(self.port("desired_torque"))

    def get_state_output_port(self) -> OutputPort:
        return self.GetOutputPort(self.port("state"))

    def get_state_measured_output_port(self) -> OutputPort:
        return self.GetOutputPort(self.port("state_measured"))

    def get_torque_output_port(self) -> OutputPort:
        return self.GetOutputPort(self.port("torque"))

    def get_contact_results_output_port(self) -> OutputPort:
        return self.GetOutputPort("contact_results")

    def get_push_force_output_port(self) -> OutputPort:
        return self.GetOutputPort("push_force")


def make_station(scenario: Scenario, base_dir: Path, where: str,
                 viewer: Viewer | None = None) -> Station:
    """The simulated station of ``scenario``. ``where`` names the scenario
    file in errors; ``viewer`` adds Meshcat (hyon.view.live)."""
    return Station(scenario, base_dir, where, viewer)
