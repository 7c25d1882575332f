"""The station's sensors (an IMU, the encoders, the measured torque) and the
controller that reads them through the state estimator
(``controller.state: estimated``)."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RollPitchYaw, RotationMatrix

from hyon.scenario.loading import read_scenario
from hyon.sim.build import make_assembly
from hyon.sim.run import run
from hyon.sim.station import SENSOR_PORTS, make_station
from tests.conftest import SCENARIOS

IMU = "{controller: {imu: {body: torso, mounting_rpy: [0.1, -0.2, 0.3], " \
    "mounting_error_rpy: [0.01, 0.0, -0.02], gyro_bias: [0.005, -0.002, 0.001]}}}"


def station_of(name: str, text: str = "{}"):
    loaded = read_scenario(SCENARIOS / name, text)
    return loaded.scenario, make_station(loaded.scenario, SCENARIOS, name)


def test_without_an_imu_the_station_has_no_sensor_ports():
    _, station = station_of("stand.yaml")
    names = {station.get_output_port(i).get_name() for i in range(station.num_output_ports())}
    assert not any(name.endswith(tuple(SENSOR_PORTS)) for name in names)
    assert "imu_attitude" not in {s.get_name() for s in station.GetSystems()}


@pytest.mark.parametrize("name", ["stand.yaml", "trapdoor.yaml"])  # trapdoors: more dofs
def test_the_sensors_read_the_simulated_plant(name):
    scenario, station = station_of(name, IMU)
    context = station.CreateDefaultContext()
    plant = station.plant
    plant_context = plant.GetMyContextFromRoot(context)
    rng = np.random.default_rng(3)
    nv = plant.num_velocities()
    plant.SetVelocities(plant_context, rng.normal(scale=0.1, size=nv))
    read = {name: station.get_sensor_output_port(name).Eval(context) for name in SENSOR_PORTS}

    imu = scenario.controller.imu
    R_MI = RotationMatrix(RollPitchYaw(imu.mounting_rpy)) @ RotationMatrix(
        RollPitchYaw(imu.mounting_error_rpy))
    body = plant.GetBodyByName("torso")
    R_WI = body.EvalPoseInWorld(plant_context).rotation() @ R_MI
    q = read["imu_attitude"]
    assert q[0] >= 0.0
    np.testing.assert_allclose(_matrix(q), R_WI.matrix(), atol=1e-12)
    w_W = body.EvalSpatialVelocityInWorld(plant_context).rotational()
    np.testing.assert_allclose(read["imu_angular_velocity"],
                               R_WI.inverse() @ w_W + imu.gyro_bias, atol=1e-12)
    A_W = plant.get_body_spatial_accelerations_output_port().Eval(plant_context)[
        int(body.index())]
    # at the body's origin, so no lever arm: the specific force in I
    g_W = plant.gravity_field().gravity_vector()
    np.testing.assert_allclose(read["imu_linear_acceleration"],
                               R_WI.inverse() @ (A_W.translational() - g_W), atol=1e-9)

    joints = [plant.GetJointByName(j) for j in station.robot.joint_names]
    np.testing.assert_array_equal(read["encoder_positions"],
                                  [j.GetOnePosition(plant_context) for j in joints])
    np.testing.assert_array_equal(read["encoder_velocities"],
                                  [j.GetOneVelocity(plant_context) for j in joints])
    # the torque sensors' reading: the delivered torque and their noise
    noise = station.GetSubsystemByName("torque_sensor_noise_std")
    np.testing.assert_allclose(read["measured_torque"], station.get_torque_output_port().Eval(
        context) + noise.get_output_port().Eval(noise.GetMyContextFromRoot(context)),
        rtol=1e-15, atol=1e-12)


def _matrix(q: np.ndarray) -> np.ndarray:
    return RotationMatrix(Quaternion(q)).matrix()


def test_the_noise_is_drakes_random_sources_at_the_scenarios_deviations():
    text = ("{controller: {imu: {body: pelvis, attitude_noise: 0.001, gyro_noise: 0.002, "
            "accel_noise: 0.05}}}")
    scenario, station = station_of("stand.yaml", text)
    context = station.CreateDefaultContext()
    for name, std in (("imu_attitude_error", 0.001), ("imu_angular_velocity", 0.002),
                      ("imu_linear_acceleration", 0.05)):
        source = station.GetSubsystemByName(f"{name}_noise")
        gain = station.GetSubsystemByName(f"{name}_noise_std")
        unit = source.get_output_port().Eval(source.GetMyContextFromRoot(context))
        scaled = gain.get_output_port().Eval(gain.GetMyContextFromRoot(context))
        assert len(unit) == 3 and np.any(unit != 0.0)
        np.testing.assert_allclose(scaled, std * unit, rtol=1e-15)
    plant_context = station.plant.GetMyContextFromRoot(context)
    gyro = station.get_sensor_output_port("imu_angular_velocity").Eval(context)
    w_W = station.plant.GetBodyByName("pelvis").EvalSpatialVelocityInWorld(
        plant_context).rotational()
    assert 0.0 < np.abs(gyro - w_W).max() < 6 * 0.002  # at rest, one draw


def test_an_unknown_imu_body_is_a_one_line_error():
    with pytest.raises(Exception, match=r"controller\.imu\.body.*unknown body 'torsoo'"):
        station_of("stand.yaml", "{controller: {imu: {body: torsoo}}}")


ESTIMATED_CONTROLLER = "{state: estimated, imu: {body: pelvis}}"
ESTIMATED = f"{{controller: {ESTIMATED_CONTROLLER}}}"


def test_estimated_the_controller_reads_only_the_sensors():
    loaded = read_scenario(SCENARIOS / "step_push.yaml", ESTIMATED)
    assembly = make_assembly(loaded.scenario, SCENARIOS, "step_push.yaml")
    controller = assembly.controller
    inputs = [controller.get_input_port(i).get_name()
              for i in range(controller.num_input_ports())]
    assert inputs == list(SENSOR_PORTS)  # no state: the IMU, the encoders, the torque
    assert controller.input_names == inputs
    assert controller.fault_names[0] == "state_estimator"
    estimator = controller.stage("state_estimator")
    # the kinematics and the step read the estimate; the stance a tick late
    hold = controller.GetSubsystemByName("stance_hold")
    assert hold.period() == loaded.scenario.controller.period
    assert assembly.holds[0] is hold
    wired = {(into.get_system().get_name(), into.get_name()): source
             for source, into in _connections(controller)}
    assert wired[("kinematics", "state")] == ("state_estimator", "state")
    assert wired[("state_estimator", "stance_weights")] == ("stance_hold", "y")
    assert wired[("stance_hold", "u")] == ("stepping", "active_contacts")
    assert estimator.num_states == assembly.plant.num_multibody_states(
        assembly.station.robot.instance)


def _connections(diagram):
    """((source system, port name), destination InputPort) of ``diagram``'s wires."""
    return [((out[0].get_name(), out[0].get_output_port(out[1]).get_name()),
             into[0].get_input_port(into[1])) for into, out in diagram.connection_map().items()]


def test_ground_truth_is_the_default_and_reads_the_state():
    loaded = read_scenario(SCENARIOS / "step_push.yaml", "{controller: {imu: {body: pelvis}}}")
    controller = make_assembly(loaded.scenario, SCENARIOS, "step_push.yaml").controller
    assert controller.num_input_ports() == 1 and controller.input_names == ["state"]
    assert "state_estimator" not in controller.stage_names and controller.holds == []


def test_estimated_needs_an_imu():
    with pytest.raises(Exception, match=r"controller\.imu\.body.*estimated"):
        read = read_scenario(SCENARIOS / "stand.yaml", "{controller: {state: estimated}}")
        make_assembly(read.scenario, SCENARIOS, "stand.yaml")


# A gyro bias the estimator is not told (its attitude is the IMU filter's, so
# the bias only offsets the base's angular velocity) and noise on every
# channel of the IMU.
NOISY_IMU = ("{body: pelvis, gyro_bias: [0.005, -0.005, 0.005], gyro_noise: 0.002, "
             "accel_noise: 0.05, attitude_noise: 0.0005}")


def hip_push_report(controller: str) -> dict:
    # 3 s: the push from 1.0 to 1.5 s has settled (0.19 s) well before the end
    loaded = read_scenario(SCENARIOS / "hip_push.yaml",
                           f"{{duration: 3.0, controller: {controller}}}")
    return run(scenario=loaded.scenario, base_dir=SCENARIOS, where="hip_push.yaml",
               progress=False).report


def test_hip_push_recovers_on_the_estimated_state():
    truth = hip_push_report("{}")
    estimated = hip_push_report(f"{{state: estimated, imu: {NOISY_IMU}}}")
    assert not estimated["fell"]
    assert estimated["faults"]["stage_fault_samples"]["state_estimator"] == 0
    peak = [r["pushes"][0]["peak_com_deviation_m"] for r in (truth, estimated)]
    assert abs(peak[1] - peak[0]) <= 0.2 * peak[0], peak
    assert estimated["final_com_horizontal_error_m"] < 0.005
    for foot, forces in truth["foot_force_z"].items():
        rms = forces["rms_error_N"], estimated["foot_force_z"][foot]["rms_error_N"]
        assert rms[1] <= 2.0 * rms[0], (foot, rms)


@pytest.mark.parametrize("name", ["stand.yaml", "trapdoor.yaml"])  # trapdoors: more dofs
def test_the_joint_state_noise_lands_on_the_robots_joints_only(name):
    """controller.state_noise: each actuated joint's angle and rate get their
    deviation, the floating base none, whichever dofs come first in the plant."""
    _, station = station_of(name, "{controller: {state_noise: {position: 0.001, "
                            "velocity: 0.01}}}")
    gain = station.GetSubsystemByName("joint_state_noise_std")
    gain_context = gain.CreateDefaultContext()
    gain.get_input_port().FixValue(gain_context, np.ones(gain.get_input_port().size()))
    std = gain.get_output_port().Eval(gain_context)  # the deviation of each state entry
    robot = station.robot
    expected = np.zeros(len(std))
    expected[robot.position_indices] = 0.001
    expected[robot.velocity_indices] = 0.01
    np.testing.assert_array_equal(std, expected)
    plant = station.plant
    q = plant.GetPositionsFromArray(robot.instance, np.arange(plant.num_positions(),
                                                               dtype=float))
    joints = [plant.GetJointByName(j, robot.instance) for j in robot.joint_names]
    np.testing.assert_array_equal(q[robot.position_indices],  # the joints' own rows
                                  [j.position_start() for j in joints])


@pytest.mark.parametrize("name, duration", [("trapdoor.yaml", 3.5),  # the drop at 2 s
                                            ("uneven_ground.yaml", 2.5)])
def test_a_foot_that_drops_and_uneven_ground_stand_on_the_estimated_state(name, duration):
    """The trapdoor's foot falls 2 cm under a foot in stance (the residual
    test's case); on uneven ground the feet stand at two heights. With the
    noisy, biased IMU each stands with no estimator fault and its CoM within
    1.5x the ground-truth run's largest error, plus 1 mm for the noise."""
    reports = []
    for controller in ("{}", f"{{state: estimated, imu: {NOISY_IMU}}}"):
        loaded = read_scenario(SCENARIOS / name,
                               f"{{duration: {duration}, controller: {controller}}}")
        reports.append(run(scenario=loaded.scenario, base_dir=SCENARIOS, where=name,
                           progress=False).report)
    truth, estimated = reports
    assert not truth["fell"] and not estimated["fell"]
    assert estimated["faults"]["stage_fault_samples"]["state_estimator"] == 0
    assert estimated["max_com_horizontal_error_m"] <= \
        1.5 * truth["max_com_horizontal_error_m"] + 0.001


def test_step_push_steps_and_stands_on_the_estimated_state():
    """The stance foot rocks on its edge as the swing leg lifts (its back
    points move at 1 to 4 m/s though it is in stance): the point speed limit
    keeps them out of the odometry. With a perfect IMU the step lands where
    the ground-truth run's does, within 15 % of its reach, and the robot
    stands."""
    reports = []
    for controller in ("{}", ESTIMATED_CONTROLLER):
        loaded = read_scenario(SCENARIOS / "step_push.yaml",
                               f"{{duration: 2.5, controller: {controller}}}")
        reports.append(run(scenario=loaded.scenario, base_dir=SCENARIOS,
                           where="step_push.yaml", progress=False).report)
    truth, estimated = reports
    assert not truth["fell"] and not estimated["fell"]
    (step,), (want,) = estimated["steps"], truth["steps"]
    assert step["foot"] == want["foot"] and step["touchdown_time_s"] is not None
    assert abs(step["reach_m"] - want["reach_m"]) <= 0.15 * want["reach_m"]
