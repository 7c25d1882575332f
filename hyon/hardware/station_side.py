"""``hyon sim``: the station alone, its sensors published and its torque
command received over LCM (docs/hardware.md).

The diagram: the station (hyon.sim.station) with its IMU and encoders; a
``SignalEncoder`` and Drake's LcmPublisherSystem publishing the sensors
every control tick; LcmSubscriberSystems for the controller's command and
telemetry, each checked by a ``SignalDecoder``: the command into the torque
servo (zero torque while it cannot be applied or is older than the
timeout), the telemetry held from the last tick as in one process
(hyon.sim.build) for the report's logs and the viewer; free-running, Drake's
LcmInterfaceSystem handles the messages as the simulation goes.
"""

from __future__ import annotations

import copy
import math
import time
from array import array
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus, TriggerType
from pydrake.systems.lcm import LcmInterfaceSystem, LcmPublisherSystem, LcmSubscriberSystem

from hyon.hardware.inbox import Inbox
from hyon.hardware.links import (
    Channels,
    LinkOptions,
    channels,
    command_layout,
    estimated,
    quantiles_ms,
    say,
    sensor_layout,
    telemetry_layout,
)
from hyon.hardware.step_record import StepsInbox
from hyon.model.notes import release_notes
from hyon.scenario.schema import Scenario
from hyon.sim import catalogue
from hyon.sim.build import (
    Assembly,
    add_no_live_pushes,
    add_run_logs,
    add_telemetry_hold,
)
from hyon.sim.catalogue import fault_stages
from hyon.sim.station import SENSOR_PORTS, make_station
from hyon.sim.support import face_normals
from hyon.view.live import Viewer
from systems.io.lcm_signals import Signal, SignalDecoder, SignalEncoder, stamp_of
from systems.io.signals import OK, STATUS_NAMES, stamp_us


@dataclass
class RemoteController:
    """What the report and the viewer ask of the controller that runs in
    the other process: its fault names, contact labels, faces' normals and
    stages; it has
    no subsystems or ports here (no step markers; the steps come in a
    message of their own, ``StationProcess.steps``)."""

    fault_names: list[str]
    contact_labels: list[str]
    # Per contact body, the normal of the face it presses on (None: a ground foot).
    face_normals: list[np.ndarray | None]
    stage_names: list[str] = field(default_factory=list)

    def HasSubsystemNamed(self, name: str) -> bool:  # noqa: N802 (Drake's System API)
        return False

    def HasOutputPort(self, name: str) -> bool:  # noqa: N802
        return False


@dataclass
class StationProcess:
    assembly: Assembly  # its ``mass`` set from the first telemetry message
    sensor_publisher: LcmPublisherSystem
    command: Inbox
    telemetry: Inbox
    command_decoder: SignalDecoder
    telemetry_decoder: SignalDecoder
    channels: Channels
    scenario: Scenario
    steps: StepsInbox | None  # with stepping on: the controller's step record


def make_station_process(scenario: Scenario, base_dir: Path, where: str, lcm: DrakeLcm,
                         options: LinkOptions, viewer: Viewer | None = None) -> StationProcess:
    """The station's process diagram for ``scenario`` (with
    ``controller.state: estimated``, so that it has the sensors)."""
    scenario = estimated(scenario, where)
    period = scenario.controller.period
    builder = DiagramBuilder()
    add, connect = builder.AddNamedSystem, builder.Connect
    station = add("station", make_station(scenario, base_dir, where))
    robot = station.robot
    names = channels(options, station.robot_name)
    if not options.lockstep:  # the simulator handles the messages as it goes
        add("lcm", LcmInterfaceSystem(lcm))
    encoder = add("sensor_encoder", SignalEncoder(sensor_layout(robot)))
    for name in SENSOR_PORTS:
        connect(station.get_sensor_output_port(name), encoder.GetInputPort(name))
    # Forced only: the simulator's monitor (CommandWatch) publishes each
    # control tick's sensors at the end of its step, as a periodic publish
    # would, and notes the wall time just before.
    publisher = add("sensor_publisher", LcmPublisherSystem.Make(
        names.sensors, Signal, lcm, publish_triggers={TriggerType.kForced}))
    connect(encoder.get_message_output_port(), publisher.get_input_port())

    subscribers, decoders = {}, {}
    for name, channel, layout, hold in (
            ("command", names.command, command_layout(robot), False),
            ("telemetry", names.telemetry, telemetry_layout(scenario, robot), True)):
        subscribers[name] = add(f"{name}_subscriber", LcmSubscriberSystem.Make(
            channel, Signal, lcm))
        decoders[name] = add(f"{name}_decoder", SignalDecoder(layout, period, options.timeout,
                                                              hold=hold))
        connect(subscribers[name].get_output_port(), decoders[name].get_message_input_port())
    connect(decoders["command"].GetOutputPort("desired_torque"),
            station.get_desired_torque_input_port())
    remote = decoders["telemetry"]
    hold, telemetry = add_telemetry_hold(builder, {
        name: remote.GetOutputPort(name) for name in catalogue.TELEMETRY}, period)
    controller = RemoteController(fault_stages(scenario), list(robot.contact_labels),
                                  face_normals(scenario),
                                  [s.name for s in catalogue.controller_stages(scenario)])
    logs = add_run_logs(builder, scenario, station, telemetry,
                        remote.GetOutputPort("com_target_weights"), controller.face_normals)
    holds = [hold]
    if viewer is not None:
        holds += viewer.add_to(builder, station, controller, telemetry, scenario)
    if viewer is None or not viewer.adds_pushes:
        add_no_live_pushes(builder, station)
    diagram = builder.Build()
    diagram.set_name("hyon sim")
    release_notes()
    assembly = Assembly(diagram, station, controller, station.plant, robot, math.nan, logs,
                        holds, telemetry)
    return StationProcess(assembly, publisher, Inbox(subscribers["command"], names.command, lcm),
                          Inbox(subscribers["telemetry"], names.telemetry, lcm),
                          decoders["command"], remote, names, scenario,
                          StepsInbox(names.steps, lcm, list(robot.contact_labels))
                          if scenario.controller.stepping.enabled else None)


def make_station_simulator(process: StationProcess, options: LinkOptions) -> Simulator:
    """The simulator with the scenario's settings (``--realtime``: paced
    to the wall clock, Drake's target_realtime_rate) and seed."""
    config = copy.copy(process.scenario.simulator_config)
    if options.realtime:
        config.target_realtime_rate = 1.0
    simulator = Simulator(process.assembly.diagram)
    ApplySimulatorConfig(config, simulator)
    context = simulator.get_mutable_context()
    process.assembly.diagram.SetRandomContext(context, RandomGenerator(
        process.scenario.random_seed))
    return simulator


class CommandWatch:
    """The simulator's monitor: at the end of each step to a control tick
    t_k it publishes the sensors of t_k; one line when the command's status
    changes (zero torque while it cannot be applied), and the steps it
    spent so. It also times the link on the wall clock (``wall_timing``):
    each command's latency, from the sensors of t_k sent to the command
    stamped t_k received, and the missed deadlines, the ticks t_{k+1} whose
    step ended before the command of t_k came."""

    def __init__(self, process: StationProcess, lcm: DrakeLcm):
        self.decoder = process.command_decoder
        self.channel = process.channels.command
        self.period = process.scenario.controller.period
        self.publisher = process.sensor_publisher
        self._published = -1  # the stamp of the last sensors sent [us]
        self.status, self.fault_steps = OK, 0
        self._sent: dict[int, float] = {}  # stamp [us] -> when its sensors went [s, wall]
        self._newest = -1  # the newest command's stamp received [us]
        self.latency_s = array("d")
        self.deadline_ticks = self.missed = 0
        lcm.Subscribe(self.channel, self._receive)

    def _receive(self, data: bytes) -> None:
        stamp = stamp_of(data)
        if stamp is None:
            return
        sent = self._sent.pop(stamp, None)
        if sent is not None:
            self.latency_s.append(time.perf_counter() - sent)
        self._newest = max(self._newest, stamp)

    def __call__(self, root_context) -> EventStatus:
        context = self.decoder.GetMyContextFromRoot(root_context)
        status = int(self.decoder.get_status_output_port().Eval(context)[0])
        if status != OK:
            self.fault_steps += 1
        if status != self.status:
            t = root_context.get_time()
            if status == OK:
                say(f"sim: commands good again at t = {t:.3f} s")
            else:
                _, why = self.decoder.check(context)
                say(f"sim: the command on {self.channel} at t = {t:.3f} s cannot be applied "
                    f"({STATUS_NAMES[status]}: {why}): zero torque")
            self.status = status
        self._publish(root_context)
        return EventStatus.Succeeded()

    def _publish(self, root_context) -> None:
        t = root_context.get_time()
        k = round(t / self.period)
        if abs(t - k * self.period) > 1e-9:
            return  # a plant step between two control ticks
        stamp = stamp_us(t)
        if stamp <= self._published:
            return  # sent already
        if self._newest >= 0:  # from the first command on
            self.deadline_ticks += 1
            self.missed += self._newest < stamp_us((k - 1) * self.period)
        for old in [s for s in self._sent if s < stamp - 1_000_000]:  # a second late: lost
            del self._sent[old]
        self._sent[stamp] = time.perf_counter()
        self._published = stamp
        self.publisher.ForcedPublish(self.publisher.GetMyContextFromRoot(root_context))

    def wall_timing(self) -> dict:
        return {"command_latency_ms": quantiles_ms(self.latency_s),
                "commands_timed": len(self.latency_s), "deadline_ticks": self.deadline_ticks,
                "missed_deadlines": self.missed,
                "missed_fraction": self.missed / self.deadline_ticks if self.deadline_ticks
                else 0.0}
