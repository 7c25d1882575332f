"""The station and the controller over LCM in one process (memq://), in
lockstep: the run stands and is the one-process estimated run within one
control tick of sensing latency; bad messages put each end on its fault
command, with one line, and the run goes on."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import pytest
from drake import lcmt_drake_signal
from pydrake.lcm import DrakeLcm

from hyon.hardware.controller_side import ControllerLoop, make_controller_process
from hyon.hardware.links import LinkOptions, sensor_layout
from hyon.hardware.sim_run import run_station
from hyon.scenario.loading import read_scenario
from hyon.sim.run import run
from hyon.sim.station import SENSOR_PORTS, make_station
from systems.io.signals import stamp_us
from tests.conftest import SCENARIOS

ESTIMATED = "{{duration: {duration}, controller: {{state: estimated, imu: {{body: pelvis}}}}}}"
OPTIONS = LinkOptions(url="memq://", lockstep=True, timeout=5.0, wait=30.0)


def both(duration: float, options: LinkOptions = OPTIONS, idle=None):
    """The two-process run in this process: the report and the controller loop."""
    loaded = read_scenario(SCENARIOS / "hip_push.yaml", ESTIMATED.format(duration=duration))
    lcm = DrakeLcm("memq://")
    process = make_controller_process(loaded.scenario, SCENARIOS, "hip_push.yaml", lcm, options)
    loop = ControllerLoop(process, lcm, options)
    result = run_station(scenario=loaded.scenario, base_dir=SCENARIOS, where="hip_push.yaml",
                         lcm=lcm, options=options, progress=False,
                         idle=loop.poll if idle is None else lambda: idle(lcm, loop))
    return loaded, result.report, loop


def test_lockstep_over_memq_stands_and_is_the_one_process_run_within_a_tick_of_latency():
    loaded, two, loop = both(0.3)
    one = run(scenario=loaded.scenario, base_dir=SCENARIOS, where="hip_push.yaml",
              progress=False).report
    assert not two["fell"] and two["sim_time_s"] == pytest.approx(0.3)
    assert loop.summary()["ticks"] == 302 and loop.summary()["fault_ticks"] == 0  # 0 twice
    assert two["lcm"]["command_fault_steps"] == 0 and two["lcm"]["ticks_not_waited_for"] == 0
    timing = two["lcm"]["wall_timing"]  # in lockstep every command comes in time
    assert (timing["deadline_ticks"], timing["missed_deadlines"]) == (300, 0)
    assert timing["commands_timed"] == 301 and timing["command_latency_ms"]["p50"] > 0.0
    assert two["mass_kg"] == one["mass_kg"]
    assert two["faults"] == one["faults"]
    # One process, the controller reads the plant after its step at t_k (the
    # discrete plant steps in an unrestricted update, before the servo's
    # discrete one samples the command); over the wire it reads the sensors
    # published at t_k, a tick earlier. Measured at 0.3 s: CoM error 0.200
    # against 0.196 mm, the feet's mean force within 0.22 N, their RMS
    # error within 0.25 N; on 3 s with the push, 12.109 against 12.098 mm.
    assert two["max_com_horizontal_error_m"] == pytest.approx(
        one["max_com_horizontal_error_m"], abs=2e-5)
    for foot, f in one["foot_force_z"].items():
        g = two["foot_force_z"][foot]
        assert g["mean_measured_N"] == pytest.approx(f["mean_measured_N"], abs=1.0)
        assert g["rms_error_N"] == pytest.approx(f["rms_error_N"], abs=1.0)


def test_bad_messages_put_each_end_on_its_fault_command_and_the_run_goes_on(capfd):
    prefix = "hyon_humanoid"
    bad_at = {20: "sensors", 40: "command"}  # ticks

    def idle(lcm: DrakeLcm, loop: ControllerLoop) -> None:
        # the station has published tick k's sensors: a NaN sensor message
        # of the same stamp reaches the controller after them
        k = round(loop.context.get_time() / 0.001) + 1
        if loop.started and bad_at.get(k) == "sensors":
            bad_at.pop(k)
            lcm.Publish(f"{prefix}.sensors", _message(k, "nan").encode())
        answered = loop.ticks
        loop.poll()
        k = round(loop.context.get_time() / 0.001)
        if loop.ticks > answered and bad_at.get(k) == "command":
            bad_at.pop(k)  # after the controller's answer: a command one joint short
            lcm.Publish(f"{prefix}.command", _message(k, "short").encode())

    _, report, loop = both(0.06, replace(OPTIONS, timeout=1.0), idle)
    err = capfd.readouterr().err
    assert not report["fell"] and not bad_at
    assert loop.summary()["fault_ticks"] >= 1
    assert report["lcm"]["command_fault_steps"] >= 1
    lines = [line for line in err.splitlines() if "fault command" in line or "zero torque"
             in line]
    assert any("control: sensors at t = 0.020 s" in line and "not finite" in line
               for line in lines), err
    assert any("sim: the command" in line and "wrong size" in line for line in lines), err
    assert "Traceback" not in err


def _message(k: int, kind: str) -> lcmt_drake_signal:
    """A sensor message with a NaN (the right names), or a command one short."""
    m = lcmt_drake_signal()
    m.timestamp = stamp_us(k * 0.001)
    if kind == "nan":
        loaded = read_scenario(SCENARIOS / "hip_push.yaml", ESTIMATED.format(duration=0.06))
        station = make_station(loaded.scenario, SCENARIOS, "hip_push.yaml")
        m.coord = list(sensor_layout(station.robot).names)
        m.val = [float("nan")] * len(m.coord)
    else:
        m.coord = [f"desired_torque.j{i}" for i in range(33)]
        m.val = [0.0] * 33
    m.dim = len(m.val)
    return m


def test_silence_puts_the_controller_on_joint_damping_once(capfd):
    """The first sensors answered, then nothing for the timeout (wall): one
    line, and a command of joint damping on the last good velocities."""
    loaded = read_scenario(SCENARIOS / "hip_push.yaml", ESTIMATED.format(duration=1.0))
    options = replace(OPTIONS, lockstep=False, timeout=0.05)
    lcm = DrakeLcm("memq://")
    process = make_controller_process(loaded.scenario, SCENARIOS, "hip_push.yaml", lcm, options)
    loop = ControllerLoop(process, lcm, options)
    commands = []
    lcm.Subscribe("hyon_humanoid.command",
                  lambda data: commands.append(lcmt_drake_signal.decode(data)))
    station = make_station(process.scenario, SCENARIOS, "hip_push.yaml")
    context = station.CreateDefaultContext()
    station.plant.SetVelocities(station.plant.GetMyMutableContextFromRoot(context),
                                np.full(station.plant.num_velocities(), 0.01))
    values = np.concatenate([station.get_sensor_output_port(name).Eval(context)
                             for name in SENSOR_PORTS])
    m = lcmt_drake_signal()
    m.timestamp, m.coord = 0, list(sensor_layout(station.robot).names)
    m.val, m.dim = values.tolist(), len(values)
    lcm.Publish("hyon_humanoid.sensors", m.encode())
    loop.poll()
    loop.poll()  # the command, received
    assert loop.started and len(commands) == 1
    time.sleep(0.06)
    loop.poll()
    loop.poll()
    assert len(commands) == 2 and loop.silent
    qdot = station.GetOutputPort("hyon_humanoid.encoder_velocities").Eval(context)
    np.testing.assert_allclose(commands[1].val, -station.robot.damping * qdot)
    err = capfd.readouterr().err
    assert err.count("no sensor message for 0.05 s") == 1


def test_two_lockstep_runs_give_the_same_report():
    reports = [both(0.05)[1] for _ in range(2)]
    for r in reports:
        del r["wall_time_s"], r["realtime_factor"], r["lcm"]["wall_timing"]
    assert reports[0] == reports[1]


def test_the_inspector_serves_the_controller_process_stages():
    """``hyon control --meshcat``: the inspector's page lists the controller's
    stages and, for a stage the page asked for, its ports' values as of the
    last answer."""
    import json
    from urllib.request import urlopen

    from hyon.view.inspector import Inspector

    loaded = read_scenario(SCENARIOS / "hip_push.yaml", ESTIMATED.format(duration=0.1))
    lcm = DrakeLcm("memq://")
    process = make_controller_process(loaded.scenario, SCENARIOS, "hip_push.yaml", lcm, OPTIONS)
    inspector = Inspector()
    try:
        inspector.attach(process.diagram, process.controller.stage_names)
        paths = [entry["path"] for entry in inspector.listing]
        assert "controller/balancer" in paths and "controller/state_estimator" in paths
        page = urlopen(inspector.url, timeout=5).read().decode()
        assert "controller/allocator" in page
        # the page asks for the balancer; the run's answers then read it
        urlopen(inspector.url + "snapshot.json?system=controller/balancer", timeout=5).read()
        loop = ControllerLoop(process, lcm, OPTIONS, inspector)
        run_station(scenario=loaded.scenario, base_dir=SCENARIOS, where="hip_push.yaml",
                    lcm=lcm, options=OPTIONS, progress=False, idle=loop.poll)
        snapshot = json.loads(urlopen(inspector.url + "snapshot.json", timeout=5).read())
        assert snapshot["status"] == "done" and snapshot["time"] == pytest.approx(0.1)
        outputs = snapshot["systems"]["controller/balancer"]["outputs"]
        assert any(port["name"] == "user_force" for port in outputs)
    finally:
        inspector.close()


def test_the_last_ticks_sensors_sent_again_get_the_same_answer_again():
    """The controller runs its updates of a tick after answering it; sensors
    of that tick sent again (the station lost the answer) get the command
    and telemetry it sent, byte for byte, and count no tick."""
    sensors, sent, subscribed = [], [], []
    repeat_at = 25  # a tick

    def idle(lcm: DrakeLcm, loop: ControllerLoop) -> None:
        if not subscribed:
            subscribed.append(True)
            lcm.Subscribe("hyon_humanoid.sensors", sensors.append)
            lcm.Subscribe("hyon_humanoid.command", lambda data: sent.append(bytes(data)))
        answered = loop.ticks
        loop.poll()
        if loop.ticks > answered and round(loop.answered[0] / 0.001) == repeat_at:
            lcm.HandleSubscriptions(0)  # the answer, received
            ticks, count, last = loop.ticks, len(sent), sent[-1]
            lcm.Publish("hyon_humanoid.sensors", sensors[-1])
            loop.poll()  # the repeat, answered again
            lcm.HandleSubscriptions(0)
            assert loop.ticks == ticks and len(sent) == count + 1 and sent[-1] == last
            # the controller had moved on: its updates of the tick ran after it
            assert loop.context.get_time() == pytest.approx((repeat_at + 1) * 0.001)

    _, report, loop = both(0.04, idle=idle)
    assert not report["fell"] and sent
    assert loop.summary()["ticks"] == 42  # t = 0 twice, then 1-40
