"""The hydraulic torque servo, one effect at a time, on its named ports."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from systems.torque_servo import TorqueServo, velocity_limited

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


def test_non_finite_command_is_held_and_counted():
    servo = TorqueServo(np.array([100.0]), math.inf, DT)
    simulator, ctx = servo_sim(servo, [10.0])
    simulator.AdvanceTo(0.003)
    servo.get_desired_torque_input_port().FixValue(ctx, [math.nan])
    simulator.AdvanceTo(0.006)
    assert torque(servo, ctx)[0] == 10.0
    assert servo.get_fault_count_output_port().Eval(ctx)[0] == 3.0
