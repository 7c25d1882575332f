"""The report's measurements, rebuilt from the logs, equal the plant's own."""

from __future__ import annotations

import numpy as np
from pydrake.math import RollPitchYaw
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from hyon.logs import collect_log
from hyon.monitor import Measurements, MonitorLayout
from hyon.report import fall_time
from hyon.assembly import make_assembly
from tests.conftest import SCENARIOS, scenario

PUSHED = ("{duration: 0.2, pushes: [{body: pelvis, p_BQ: [0.05, 0.02, 0.1], "
          "force: [0.0, 60.0, 0.0], start: 0.05, duration: 1.0}]}")


def test_rebuilt_measurements_equal_the_plant_at_the_last_sample():
    sc = scenario("hip_push.yaml", PUSHED)
    station = make_assembly(sc, SCENARIOS, "hip_push.yaml")
    simulator = Simulator(station.diagram)
    ApplySimulatorConfig(sc.simulator_config, simulator)
    station.latch_holds(simulator.get_mutable_context())
    simulator.AdvanceTo(0.1)
    measurements = Measurements(station)
    measurements.update(simulator.get_context())
    first = measurements.num_samples
    simulator.AdvanceTo(sc.duration)  # the last sample is the context's state
    root = simulator.get_context()
    assert measurements.update(root) == first
    assert measurements.num_samples == round(sc.duration / sc.report.sample_period) + 1
    assert measurements.t[-1] == root.get_time()

    plant, robot = station.plant, station.robot
    ctx = plant.GetMyContextFromRoot(root)
    L, S = measurements.layout, measurements.signal_layout
    m, s = measurements.monitor[:, -1], measurements.signals[:, -1]
    W = plant.world_frame()
    np.testing.assert_array_equal(
        m[L.com], plant.CalcCenterOfMassPositionInWorld(ctx, [robot.instance]))
    X_WB = plant.EvalBodyPoseInWorld(ctx, plant.GetBodyByName(sc.robot.floating_base))
    np.testing.assert_array_equal(m[L.base_rpy], RollPitchYaw(X_WB.rotation()).vector())
    p_WS = np.hstack([plant.CalcPointsPositions(
        ctx, plant.GetBodyByName(c.body).body_frame(), c.p_BS.T, W) for c in robot.contact_sets])
    np.testing.assert_array_equal(s[S.contact_points], p_WS.T.ravel())
    np.testing.assert_allclose(m[L.support_center], p_WS[:2].mean(axis=1), rtol=0, atol=1e-15)
    push = sc.pushes[0]
    np.testing.assert_array_equal(s[S.push_points], plant.CalcPointsPositions(
        ctx, plant.GetBodyByName(push.body).body_frame(), np.array(push.p_BQ), W).ravel())
    np.testing.assert_array_equal(m[L.push], push.force)
    q = plant.GetPositions(ctx)
    np.testing.assert_array_equal(s[S.q], [q[plant.GetJointByName(n).position_start()]
                                           for n in robot.joint_names])
    tilt = [np.arccos(plant.EvalBodyPoseInWorld(ctx, plant.GetBodyByName(c.body))
                      .rotation().matrix()[2, 2]) for c in robot.contact_sets]
    np.testing.assert_allclose(s[S.foot_tilt], tilt, rtol=0, atol=1e-15)

    # The measured ground reaction, straight from the plant's contact results.
    results = plant.get_contact_results_output_port().Eval(ctx)
    feet = {int(plant.GetBodyByName(c.body).index()): i for i, c in enumerate(robot.contact_sets)}
    fz, moment = np.zeros(len(feet)), np.zeros(2)
    for i in range(results.num_point_pair_contacts()):
        info = results.point_pair_contact_info(i)
        foot, sign = ((feet[int(info.bodyB_index())], 1.0) if int(info.bodyB_index()) in feet
                      else (feet[int(info.bodyA_index())], -1.0))
        fz[foot] += sign * info.contact_force()[2]
        moment += sign * info.contact_force()[2] * info.contact_point()[:2]
    assert fz.min() > 100.0  # both feet carry the robot
    np.testing.assert_allclose(m[L.measured_fz], fz, rtol=1e-14)
    np.testing.assert_allclose(m[L.cop], moment / fz.sum(), rtol=0, atol=1e-15)

    # The controller's held signals and the delivered torque, as logged.
    f_S = station.diagram.GetSubsystemByName("sampled_contact_forces").get_output_port().Eval(
        station.diagram.GetSubsystemByName("sampled_contact_forces").GetMyContextFromRoot(root))
    np.testing.assert_array_equal(s[S.desired_point_fz], -f_S[2::3])
    servo = station.stage("torque_servo")
    np.testing.assert_array_equal(
        s[S.tau], servo.get_torque_output_port().Eval(servo.GetMyContextFromRoot(root)))

    log = collect_log(station, root, sc, measurements)
    assert log.t.size == measurements.num_samples
    np.testing.assert_array_equal(log["com_z"], measurements.monitor[L.com.start + 2])


def test_fall_time_looks_from_start_on_against_the_first_height():
    L = MonitorLayout(num_feet=2, num_pushes=0)
    t = np.arange(6) * 0.1
    data = np.zeros((L.size, t.size))
    data[L.com.start + 2] = [1.0, 1.0, 0.4, 1.0, 0.5, 0.5]
    assert fall_time(t, data, L, 0.6, 0.5) == (0.2, "CoM height")
    assert fall_time(t, data, L, 0.6, 0.5, start=3) == (0.4, "CoM height")
    data[L.base_rpy.start + 1, 5] = 0.6
    data[L.com.start + 2, 4] = 1.0
    assert fall_time(t, data, L, 0.6, 0.5, start=3) == (0.5, "CoM height")
    assert fall_time(t, data, L, 0.4, 0.5, start=3) == (0.5, "base tilt")
    assert fall_time(t, data, L, 0.6, 0.5, start=6) == (None, "")
