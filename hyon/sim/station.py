"""The simulated station: the plant and scene graph, the robot, the ground,
the trapdoors, the hydraulic torque servo, its sensors and the sensor noise,
the scheduled pushes; a Diagram exporting its ports, named by the robot's
model instance (manipulation-style), for the controller to be wired to.

Built in the same order every time: plant and scene graph, robot, ground,
Finalize; the sensed state; the servo and its sensors; the pushes; with an
IMU configured, the IMU, the encoders and the measured torque. Nothing
here draws: the viewer (hyon.view) is added around a built station, from its
exported ports, and live pushes come in through its ``applied_spatial_force``
input.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydrake.common import RandomDistribution
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    ExternallyAppliedSpatialForceMultiplexer,
)
from pydrake.systems.framework import Diagram, DiagramBuilder, InputPort, OutputPort
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    Gain,
    MatrixGain,
    RandomSource,
)
from pydrake.systems.sensors import Accelerometer, Gyroscope

from hyon.model.loader import RobotInfo, add_robot, finalize_robot
from hyon.scenario.controller_config import ControllerConfig
from hyon.scenario.names import check_actuated_names
from hyon.scenario.schema import Scenario
from hyon.sim.scene import add_ground, add_scene_boxes, add_trapdoors
from systems.plant.imu import ImuAttitude
from systems.plant.pushes import PushSchedule, PushSource
from systems.plant.torque_servo import TorqueServo


def _add_torque_loop(builder, plant, instance, robot: RobotInfo, c: ControllerConfig):
    """The robot state as the controller reads it (exact, or with Gaussian
    joint noise added by Drake's C++ RandomSource, Gain and Adder), and the
    torque servo with its own sensors: the true joint velocities picked out
    of the plant state, and torque-sensor noise; with an IMU, the sensors
    (``_add_sensors`` and the measured torque). Returns (sensed state port,
    servo, the sensors' ports by SENSOR_PORTS name)."""
    state = plant.get_state_output_port(instance)
    noise, servo = c.state_noise, c.torque_servo
    n = len(robot.joint_names)
    nx = state.size()
    std = np.zeros(nx)
    std[robot.position_indices] = noise.position
    std[robot.velocity_indices] = noise.velocity
    sensed = _with_noise(builder, "joint_state", state, 0.0, std, c.period,
                         sum_name="sensed_state")

    # The sensors a controller without the true state reads (with an IMU).
    sensors = _add_sensors(builder, plant, instance, robot, c, sensed) if c.imu.body else {}

    torque_servo = builder.AddNamedSystem("torque_servo", TorqueServo(
        robot.tau_max, servo.bandwidth_hz, c.period, servo.delay_ticks, robot.qdot_max,
        robot.friction))
    builder.Connect(torque_servo.get_torque_output_port(),
                    plant.get_actuation_input_port(instance))
    select = np.zeros((n, nx))
    select[np.arange(n), robot.velocity_indices] = 1.0
    picker = builder.AddNamedSystem("servo_joint_velocities", MatrixGain(select))
    builder.Connect(state, picker.get_input_port())
    builder.Connect(picker.get_output_port(), torque_servo.get_joint_velocities_input_port())
    if servo.sensor_noise > 0.0:
        source = builder.AddNamedSystem("torque_sensor_noise", RandomSource(
            RandomDistribution.kGaussian, n, c.period))
        gain = builder.AddNamedSystem("torque_sensor_noise_std", Gain(servo.sensor_noise, n))
        builder.Connect(source.get_output_port(), gain.get_input_port())
        torque_noise = gain.get_output_port()
    else:
        torque_noise = builder.AddNamedSystem("torque_sensor_noise", ConstantVectorSource(
            np.zeros(n))).get_output_port()
    builder.Connect(torque_noise, torque_servo.get_sensor_noise_input_port())
    if sensors:  # the torque sensors' reading: the delivered torque plus their noise
        measured = builder.AddNamedSystem("measured_torque", Adder(2, n))
        builder.Connect(torque_servo.get_torque_output_port(), measured.get_input_port(0))
        builder.Connect(torque_noise, measured.get_input_port(1))
        sensors["measured_torque"] = measured.get_output_port()
    return sensed, torque_servo, sensors


# The sensor ports the station adds with an IMU (``<robot>.<name>``), and the
# controller's inputs of the same names with ``controller.state: estimated``.
SENSOR_PORTS = ("imu_attitude", "imu_angular_velocity", "imu_linear_acceleration",
                "encoder_positions", "encoder_velocities", "measured_torque")


def _with_noise(builder, name: str, port: OutputPort, bias, std, period: float,
                sum_name: str = "") -> OutputPort:
    """``port`` plus a constant ``bias`` and Gaussian noise of ``std`` (one
    for all entries, or one each) resampled every ``period`` (Drake's C++
    RandomSource, Gain, Adder, the sum named ``sum_name`` or ``name``); the
    port itself when both are zero."""
    terms = []
    if np.any(np.asarray(bias) != 0.0):
        terms.append(builder.AddNamedSystem(f"{name}_bias", ConstantVectorSource(
            np.asarray(bias, dtype=float))).get_output_port())
    if np.any(np.asarray(std) > 0.0):
        source = builder.AddNamedSystem(f"{name}_noise", RandomSource(
            RandomDistribution.kGaussian, port.size(), period))
        gain = builder.AddNamedSystem(f"{name}_noise_std", Gain(std, port.size())
                                      if np.ndim(std) == 0 else Gain(np.asarray(std)))
        builder.Connect(source.get_output_port(), gain.get_input_port())
        terms.append(gain.get_output_port())
    if not terms:
        return port
    adder = builder.AddNamedSystem(sum_name or name, Adder(1 + len(terms), port.size()))
    for i, term in enumerate([port, *terms]):
        builder.Connect(term, adder.get_input_port(i))
    return adder.get_output_port()


def _add_sensors(builder, plant, instance, robot: RobotInfo, c: ControllerConfig,
                 sensed: OutputPort) -> dict[str, OutputPort]:
    """The IMU on ``c.imu.body`` (its attitude, Drake's Gyroscope and
    Accelerometer, with the scenario's mounting error, bias and noise) and
    the encoders (the actuated joints of the sensed state, actuator order:
    the joint noise is theirs), by SENSOR_PORTS name."""
    imu = c.imu
    body = plant.GetBodyByName(imu.body, instance)  # hyon.scenario.names checked it
    R_MI = (RotationMatrix(RollPitchYaw(imu.mounting_rpy))
            @ RotationMatrix(RollPitchYaw(imu.mounting_error_rpy)))
    add, connect = builder.AddNamedSystem, builder.Connect
    attitude_noise = _with_noise(builder, "imu_attitude_error", add(
        "imu_attitude_zero", ConstantVectorSource(np.zeros(3))).get_output_port(), 0.0,
        imu.attitude_noise, c.period)
    gyro = add("imu_gyroscope", Gyroscope(body, RigidTransform(R_MI)))
    accel = add("imu_accelerometer", Accelerometer(
        body, RigidTransform(R_MI), plant.gravity_field().gravity_vector()))
    for sensor in (gyro, accel):
        connect(plant.get_body_poses_output_port(), sensor.get_body_poses_input_port())
        connect(plant.get_body_spatial_velocities_output_port(),
                sensor.get_body_velocities_input_port())
    connect(plant.get_body_spatial_accelerations_output_port(),
            accel.get_body_accelerations_input_port())
    ports = {"imu_angular_velocity": _with_noise(
                 builder, "imu_angular_velocity", gyro.get_measurement_output_port(),
                 imu.gyro_bias, imu.gyro_noise, c.period),
             "imu_linear_acceleration": _with_noise(
                 builder, "imu_linear_acceleration", accel.get_measurement_output_port(), 0.0,
                 imu.accel_noise, c.period)}
    attitude = add("imu_attitude", ImuAttitude(body.index(), R_MI))
    connect(plant.get_body_poses_output_port(), attitude.get_body_poses_input_port())
    connect(attitude_noise, attitude.get_attitude_noise_input_port())
    ports = {"imu_attitude": attitude.get_attitude_output_port(), **ports}

    n, nx = len(robot.joint_names), sensed.size()
    rows = {"encoder_positions": list(robot.position_indices),
            "encoder_velocities": list(robot.velocity_indices)}
    for name, picked in rows.items():
        select = np.zeros((n, nx))
        select[np.arange(n), picked] = 1.0
        picker = add(name, MatrixGain(select))
        connect(sensed, picker.get_input_port())
        ports[name] = picker.get_output_port()
    return ports


class Station(Diagram):
    """The simulated station (module docstring). Ports, ``<robot>`` being the
    robot's model instance name (``port(suffix)``):

    - input ``<robot>.desired_torque``: the servo's command;
    - outputs ``<robot>.state`` (the true state [q; v]),
      ``<robot>.state_measured`` (as the controller reads it: with the
      scenario's joint noise, if any), ``<robot>.torque`` (delivered),
      ``contact_results``, ``push_force`` (each scheduled push's force);
    - input ``applied_spatial_force``: forces on the plant's bodies besides
      the scheduled ones (the live view's pushes; an empty list without);
    - with ``controller.imu.body``, outputs ``<robot>.<name>`` for each
      SENSOR_PORTS name: the IMU's attitude q_WI, angular velocity and
      specific force (in I), the encoders (actuator order) and the measured
      torque;
    - outputs ``applied_spatial_force`` (every force applied to the bodies:
      the scheduled pushes, the trapdoors' holds, the input's) and
      ``query_object`` (the scene graph's, for drawing).
    """

    def __init__(self, scenario: Scenario, base_dir: Path, where: str):
        super().__init__()
        builder = DiagramBuilder()
        robot_cfg = scenario.robot
        plant, scene_graph = AddMultibodyPlant(scenario.plant_config, builder)
        instance = add_robot(plant, robot_cfg, base_dir, where,
                             friction=scenario.ground.friction)
        floor = add_ground(plant, scenario.ground.friction, scenario.ground.steps)
        add_scene_boxes(plant, scenario.scene.boxes)
        trapdoor_holds = add_trapdoors(plant, scene_graph, scenario.ground.trapdoors,
                                       scenario.ground.friction, floor)
        plant.Finalize()
        check_actuated_names(plant, instance, robot_cfg, scenario.pushes, scenario.plot, where,
                             scenario.controller.imu.body)
        robot = finalize_robot(plant, robot_cfg, instance, where, scenario.controller,
                               scenario.scene.boxes)
        self.plant, self.robot = plant, robot
        self.robot_name = plant.GetModelInstanceName(instance)

        sensed, torque_servo, sensors = _add_torque_loop(builder, plant, instance, robot,
                                                         scenario.controller)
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
        others = builder.AddNamedSystem("applied_forces",
                                        ExternallyAppliedSpatialForceMultiplexer(2))
        connect(spatial_forces, others.get_input_port(0))
        builder.ExportInput(others.get_input_port(1), "applied_spatial_force")
        spatial_forces = others.get_output_port()
        connect(spatial_forces, plant.get_applied_spatial_force_input_port())

        name = self.robot_name
        builder.ExportInput(torque_servo.get_desired_torque_input_port(),
                            f"{name}.desired_torque")
        builder.ExportOutput(plant.get_state_output_port(instance), f"{name}.state")
        builder.ExportOutput(sensed, f"{name}.state_measured")
        builder.ExportOutput(torque_servo.get_torque_output_port(), f"{name}.torque")
        builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")
        builder.ExportOutput(pushes.get_push_force_output_port(), "push_force")
        builder.ExportOutput(spatial_forces, "applied_spatial_force")
        builder.ExportOutput(scene_graph.get_query_output_port(), "query_object")
        for signal, port in sensors.items():  # with an IMU
            builder.ExportOutput(port, f"{name}.{signal}")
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

    def get_sensor_output_port(self, name: str) -> OutputPort:
        """The sensor port ``name`` (one of SENSOR_PORTS; with an IMU)."""
        return self.GetOutputPort(self.port(name))

    def get_contact_results_output_port(self) -> OutputPort:
        return self.GetOutputPort("contact_results")

    def get_push_force_output_port(self) -> OutputPort:
        return self.GetOutputPort("push_force")

    def get_applied_spatial_force_input_port(self) -> InputPort:
        return self.GetInputPort("applied_spatial_force")

    def get_applied_spatial_force_output_port(self) -> OutputPort:
        return self.GetOutputPort("applied_spatial_force")

    def get_query_object_output_port(self) -> OutputPort:
        return self.GetOutputPort("query_object")


def make_station(scenario: Scenario, base_dir: Path, where: str) -> Station:
    """The simulated station of ``scenario``. ``where`` names the scenario
    file in errors."""
    return Station(scenario, base_dir, where)
