"""The station's sensors (an IMU, the encoders, the measured torque) and the
controller that reads them through the state estimator
(``controller.state: estimated``)."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RollPitchYaw, RotationMatrix

from hyon.scenario.loading import read_scenario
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


def test_the_sensors_read_the_simulated_plant():
    scenario, station = station_of("stand.yaml", IMU)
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

    x = station.get_state_measured_output_port().Eval(context)
    robot = station.robot
    rows = [plant.GetJointByName(j).position_start() for j in robot.joint_names]
    np.testing.assert_array_equal(read["encoder_positions"], x[rows])
    np.testing.assert_array_equal(read["encoder_velocities"], x[robot.velocity_indices])
    # the torque sensors' reading: the delivered torque and their noise
    noise = station.GetSubsystemByName("torque_sensor_noise_std")
    np.testing.assert_allclose(read["measured_torque"], station.get_torque_output_port().Eval(
        context) + noise.get_output_port().Eval(noise.GetMyContextFromRoot(context)),
        rtol=1e-15, atol=1e-12)


def _matrix(q: np.ndarray) -> np.ndarray:
    return RotationMatrix(Quaternion(q)).matrix()


def test_an_unknown_imu_body_is_a_one_line_error():
    with pytest.raises(Exception, match=r"controller\.imu\.body.*unknown body 'torsoo'"):
        station_of("stand.yaml", "{controller: {imu: {body: torsoo}}}")
