"""The hydraulic torque servo, one effect at a time, on its named ports, and
the Drake diagram against the numpy law tick by tick."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from systems.plant.torque_servo import TorqueServo, lag_coefficient, servo_step, velocity_limited

DT = 0.001


def servo_sim(servo: TorqueServo, command, qdot=(0.0,), noise=(0.0,)):
    simulator = Simulator(servo)
    ctx = simulator.get_mutable_context()
    servo.get_desired_torque_input_port().FixValue(ctx, np.asarray(command, float))
    servo.get_joint_velocities_input_port().FixValue(ctx, np.asarray(qdot, float))
    servo.get_sensor_noise_input_port().FixValue(ctx, np.asarray(noise, float))
    return simulator, ctx


def torque(servo, ctx):
    return servo.get_torque_output_port().Eval(ctx)


def test_step_response_reaches_63_percent_at_the_set_bandwidth():
    bandwidth = 20.0
    servo = TorqueServo(np.array([100.0]), bandwidth, DT)
    simulator, ctx = servo_sim(servo, [10.0])
    tau_c = 1.0 / (2.0 * math.pi * bandwidth)
    # at time t the updates at 0, dt, ... strictly before t have happened
    ticks = math.floor(tau_c / DT)
    simulator.AdvanceTo(ticks * DT)
    assert torque(servo, ctx)[0] == pytest.approx(10.0 * (1 - math.exp(-ticks * DT / tau_c)))
    # the step crosses 63.2% within one control period of the time constant
    t = ticks * DT
    while torque(servo, ctx)[0] < 10.0 * (1.0 - math.exp(-1.0)):
        t += DT
        simulator.AdvanceTo(t)
    assert abs(t - tau_c) <= DT


def test_saturation_at_the_stall_torque():
    servo = TorqueServo(np.array([100.0, 100.0]), math.inf, DT)
    simulator, ctx = servo_sim(servo, [-500.0, 40.0], qdot=[0.0, 0.0], noise=[0.0, 0.0])
    simulator.AdvanceTo(0.01)
    assert torque(servo, ctx) == pytest.approx([-100.0, 40.0])


def delivered_sequence(delay: int, ticks: int = 8) -> list[float]:
    servo = TorqueServo(np.array([100.0]), math.inf, DT, delay_ticks=delay)
    simulator, ctx = servo_sim(servo, [7.0])
    outputs = []
    for k in range(1, ticks + 1):
        simulator.AdvanceTo(k * DT)
        outputs.append(torque(servo, ctx)[0])
    return outputs


@pytest.mark.parametrize("delay", [1, 3])
def test_transport_delay_in_ticks(delay):
    immediate = delivered_sequence(0)
    assert immediate[0] == 7.0  # an ideal servo delivers at its first update
    # each tick of delay shifts the delivered torque by one control period
    assert delivered_sequence(delay) == [0.0] * delay + immediate[:-delay]


def test_valve_flow_limits_torque_in_the_direction_of_motion():
    tau_max, qdot_max = np.array([100.0]), np.array([8.0])
    assert velocity_limited(np.array([100.0]), np.array([4.0]), tau_max, qdot_max) == \
        pytest.approx([75.0])  # P_s (1 - (4/8)^2)
    assert velocity_limited(np.array([100.0]), np.array([8.0]), tau_max, qdot_max) == \
        pytest.approx([0.0])
    # braking against the motion is not reduced
    assert velocity_limited(np.array([-100.0]), np.array([8.0]), tau_max, qdot_max) == \
        pytest.approx([-100.0])
    servo = TorqueServo(tau_max, math.inf, DT, qdot_max=qdot_max)
    simulator, ctx = servo_sim(servo, [100.0], qdot=[6.0])
    simulator.AdvanceTo(0.005)
    assert torque(servo, ctx)[0] == pytest.approx(100.0 * (1 - (6.0 / 8.0) ** 2))


def test_viscous_friction_opposes_motion():
    servo = TorqueServo(np.array([100.0]), math.inf, DT, friction=np.array([2.0]))
    simulator, ctx = servo_sim(servo, [10.0], qdot=[1.5])
    simulator.AdvanceTo(0.005)
    assert torque(servo, ctx)[0] == pytest.approx(10.0 - 2.0 * 1.5)


def test_sensor_noise_is_regulated_into_the_torque():
    servo = TorqueServo(np.array([100.0]), math.inf, DT)
    simulator, ctx = servo_sim(servo, [10.0], noise=[0.5])
    simulator.AdvanceTo(0.005)
    # the loop drives tau + n to the command
    assert torque(servo, ctx)[0] == pytest.approx(9.5)


def test_diagram_matches_the_numpy_law_tick_by_tick():
    """Timing: the servo's updates run at t_k = k dt and read the inputs set
    for tick k (cmd[k], n[k]) from the context before the update. AdvanceTo
    ((k + 1) dt) runs the update at t_k and stops before the one at t_{k+1};
    the inputs of tick k + 1 are then set and the torque read. That torque is
    servo_step(tau[k], cmd[k - d], n[k], qdot[k + 1])'s delivered torque: the
    loop torque tau[k + 1] of the update at t_k, limited by the valve and
    reduced by friction at the joint velocity of the reading (the valve and
    friction have no state), with cmd[j < 0] = 0 and tau[0] = 0."""
    rng = np.random.default_rng(7)
    n, delay, bandwidth, ticks = 5, 2, 30.0, 300
    tau_max = np.array([294.0, 189.0, 105.0, 25.2, 60.0])
    qdot_max = np.array([8.6, 8.9, 10.0, 12.5, math.inf])
    friction = np.array([0.2, 0.2, 0.1, 0.0, 0.5])
    # commands past the stall torque, speeds past the no-load speed, either sign
    command = rng.uniform(-1.3, 1.3, (ticks + 1, n)) * tau_max
    qdot = rng.uniform(-1.2, 1.2, (ticks + 1, n)) * np.where(np.isinf(qdot_max), 10.0, qdot_max)
    noise = rng.normal(0.0, 0.05, (ticks + 1, n)) * tau_max
    servo = TorqueServo(tau_max, bandwidth, DT, delay, qdot_max, friction)
    simulator, ctx = servo_sim(servo, command[0], qdot[0], noise[0])

    a = lag_coefficient(bandwidth, DT)
    tau = np.zeros(n)
    for k in range(ticks):
        simulator.AdvanceTo((k + 1) * DT)
        servo.get_desired_torque_input_port().FixValue(ctx, command[k + 1])
        servo.get_joint_velocities_input_port().FixValue(ctx, qdot[k + 1])
        servo.get_sensor_noise_input_port().FixValue(ctx, noise[k + 1])
        delayed = command[k - delay] if k >= delay else np.zeros(n)
        tau, expected = servo_step(tau, delayed, noise[k], qdot[k + 1], a, tau_max, qdot_max,
                                   friction)
        # the same law; the LinearSystem evaluates (1 - a) tau + a sat - a n,
        # so the sums round differently
        np.testing.assert_allclose(torque(servo, ctx), expected, rtol=0, atol=1e-10,
                                   err_msg=f"tick {k}")


def test_valve_limit_is_velocity_limited_for_every_sign_and_speed():
    """An ideal loop delivers sat(cmd) - n after one update; the valve then
    gives velocity_limited of it at the current qdot."""
    tau_max = np.array([100.0, 50.0, 30.0, 200.0])
    qdot_max = np.array([8.0, 10.0, 5.0, 6.0])
    servo = TorqueServo(tau_max, math.inf, DT, qdot_max=qdot_max)
    simulator, ctx = servo_sim(servo, np.zeros(4), np.zeros(4), np.zeros(4))
    simulator.AdvanceTo(DT)
    rng = np.random.default_rng(3)
    for _ in range(200):
        command = rng.uniform(-1.2, 1.2, 4) * tau_max
        qdot = rng.uniform(-1.5, 1.5, 4) * qdot_max
        qdot[rng.random(4) < 0.2] = 0.0
        servo.get_desired_torque_input_port().FixValue(ctx, command)
        simulator.AdvanceTo(ctx.get_time() + DT)
        servo.get_joint_velocities_input_port().FixValue(ctx, qdot)
        expected = velocity_limited(np.clip(command, -tau_max, tau_max), qdot, tau_max,
                                    qdot_max)
        np.testing.assert_allclose(torque(servo, ctx), expected, rtol=1e-15, atol=1e-13)


def test_only_the_joint_velocities_feed_through():
    """The loop torque is state: command and noise act at the next update. The
    valve and friction act at once."""
    servo = TorqueServo(np.array([100.0]), 50.0, DT, 1, np.array([8.0]), np.array([0.1]))
    ports = {servo.get_input_port(i).get_name(): i for i in range(servo.num_input_ports())}
    out = servo.get_torque_output_port().get_index()
    assert not servo.HasDirectFeedthrough(ports["desired_torque"], out)
    assert not servo.HasDirectFeedthrough(ports["sensor_noise"], out)
    assert servo.HasDirectFeedthrough(ports["joint_velocities"], out)


def test_internal_systems_are_named_and_only_present_when_needed():
    full = TorqueServo(np.array([100.0, 50.0]), 50.0, DT, 2, np.array([8.0, math.inf]),
                       np.array([0.1, 0.0]))
    assert {s.get_name() for s in full.GetSystems()} == {
        "transport_delay", "stall_torque", "torque_loop_inputs", "torque_loop",
        "loop_stall_torque", "valve_inputs", "valve_flow_limit", "viscous_friction",
        "delivered_torque"}
    ideal = TorqueServo(np.array([100.0, 50.0]), math.inf, DT)
    assert {s.get_name() for s in ideal.GetSystems()} == {
        "stall_torque", "torque_loop_inputs", "torque_loop", "loop_stall_torque",
        "unused_joint_velocities"}
    assert [ideal.get_input_port(i).get_name() for i in range(3)] == [
        "desired_torque", "joint_velocities", "sensor_noise"]
    # the loop torque alone is clipped at the stall torque: noise cannot carry it past
    simulator, ctx = servo_sim(ideal, [100.0, 10.0], qdot=[0.0, 0.0], noise=[-5.0, 0.0])
    simulator.AdvanceTo(0.005)
    assert torque(ideal, ctx) == pytest.approx([100.0, 10.0])


def test_the_command_is_finite_whatever_the_torque_mapping_is_fed(stand_station):
    """The servo has no guard of its own: the torque mapping's desired torque,
    its command, stays finite when any input of the mapping is not."""
    mapping = stand_station.stage("torque_mapping")
    live = mapping.GetMyContextFromRoot(stand_station.diagram.CreateDefaultContext())
    inputs = {mapping.get_input_port(i).get_name():
              np.array(mapping.get_input_port(i).Eval(live), dtype=float)
              for i in range(mapping.num_input_ports())}
    for poisoned in inputs:
        for bad in (math.nan, math.inf, -math.inf):
            ctx = mapping.CreateDefaultContext()
            for name, value in inputs.items():
                value = value.copy()
                if name == poisoned:
                    value.flat[0] = bad
                mapping.GetInputPort(name).FixValue(ctx, value)
            desired = mapping.get_desired_torque_output_port().Eval(ctx)
            assert np.all(np.isfinite(desired)), (poisoned, bad)
