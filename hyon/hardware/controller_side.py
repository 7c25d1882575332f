"""``hyon control``: the controller Diagram alone, driven by the station's
sensor messages (docs/hardware.md).

The diagram: Drake's LcmSubscriberSystem on the sensors channel, the
``SignalDecoder`` checking each message and handing the controller its six
sensor inputs (the last good ones while a message cannot be used), the
controller (hyon.sim.controller, ``controller.state: estimated``), the
``SafeCommand`` (joint damping -D qdot on the last good encoder velocities
while the sensor link is faulted) and two encoders and LcmPublisherSystems,
forced only: the command, and the telemetry.

Each sensor message at t_k is put in, and the command, then the telemetry,
of t_k are published; only then does the controller advance to t_{k+1}
(its updates at t_k, reading that message, as in one process), while the
station steps (not after the first tick, whose sensors the station sends
again after its initialization). A message that skips ticks advances it
over them on the last message first; the last tick's sensors sent again
get the same answer again. Its time is the station's, so two runs in
lockstep are the same run.
"""

from __future__ import annotations

import copy
import math
import time
from array import array
from dataclasses import dataclass
from pathlib import Path

from pydrake.common import RandomGenerator
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder, TriggerType
from pydrake.systems.lcm import LcmPublisherSystem, LcmSubscriberSystem
from pydrake.systems.primitives import ConstantVectorSource, Multiplexer

from hyon.hardware.inbox import Inbox, handle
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
from hyon.hardware.step_record import StepsSender
from hyon.model.notes import release_notes
from hyon.scenario.schema import Scenario
from hyon.sim.build import latch_holds
from hyon.sim.controller import Controller, make_controller
from hyon.sim.station import make_station
from hyon.view.inspector import Inspector
from systems.io.lcm_signals import SafeCommand, Signal, SignalDecoder, SignalEncoder
from systems.io.signals import OK, STATUS_NAMES, stamp_s

TELEMETRY_PORTS = ("contact_forces", "desired_cop", "desired_moment", "allocation_status",
                   "faults", "com_target_weights")


@dataclass
class ControllerProcess:
    diagram: Diagram
    controller: Controller
    decoder: SignalDecoder
    sensors: Inbox
    publishers: list[LcmPublisherSystem]  # the command's, then the telemetry's
    sent: list[tuple[str, SignalEncoder]]  # each channel and the encoder of its message
    channels: Channels
    scenario: Scenario


def make_controller_process(scenario: Scenario, base_dir: Path, where: str, lcm: DrakeLcm,
                            options: LinkOptions) -> ControllerProcess:
    """The controller's process diagram for ``scenario`` (forced to
    ``controller.state: estimated``). The station is built once for the
    robot as it loads it (actuator order, contact points), never simulated."""
    scenario = estimated(scenario, where)
    station = make_station(scenario, base_dir, where)
    robot, period = station.robot, scenario.controller.period
    names = channels(options, station.robot_name)
    builder = DiagramBuilder()
    add, connect = builder.AddNamedSystem, builder.Connect
    subscriber = add("sensor_subscriber", LcmSubscriberSystem.Make(
        names.sensors, Signal, lcm))
    decoder = add("sensor_decoder", SignalDecoder(sensor_layout(robot), period, options.timeout,
                                                  hold=True, gap_check=True))
    connect(subscriber.get_output_port(), decoder.get_message_input_port())
    controller = add("controller", make_controller(scenario, robot, base_dir, where))
    for name in controller.input_names:
        connect(decoder.GetOutputPort(name), controller.GetInputPort(name))
    safe = add("safe_command", SafeCommand(robot.damping))
    connect(controller.get_desired_torque_output_port(), safe.get_desired_torque_input_port())
    connect(decoder.GetOutputPort("encoder_velocities"), safe.get_joint_velocities_input_port())
    connect(decoder.get_fault_output_port(), safe.get_fault_input_port())

    command = add("command_encoder", SignalEncoder(command_layout(robot)))
    connect(safe.get_command_output_port(), command.GetInputPort("desired_torque"))
    layout = telemetry_layout(scenario, robot)
    telemetry = add("telemetry_encoder", SignalEncoder(layout))
    for name in TELEMETRY_PORTS:
        port = controller.GetOutputPort(name)
        if port.size() != layout.sizes[name]:  # both ends build the layout from the scenario
            raise ValueError(f"telemetry {name}: {port.size()} entries, the layout "
                             f"{layout.sizes[name]}")
        connect(port, telemetry.GetInputPort(name))
    link = add("sensor_link", Multiplexer([1, 1]))
    connect(decoder.get_fault_output_port(), link.get_input_port(0))
    connect(decoder.get_status_output_port(), link.get_input_port(1))
    connect(link.get_output_port(), telemetry.GetInputPort("sensor_link"))
    mass = add("controller_mass", ConstantVectorSource([controller.mass]))
    connect(mass.get_output_port(), telemetry.GetInputPort("controller"))
    publishers = []
    for name, channel, encoder in (("command", names.command, command),
                                   ("telemetry", names.telemetry, telemetry)):
        publisher = add(f"{name}_publisher", LcmPublisherSystem.Make(
            channel, Signal, lcm, publish_triggers={TriggerType.kForced}))
        connect(encoder.get_message_output_port(), publisher.get_input_port())
        publishers.append(publisher)
    diagram = builder.Build()
    diagram.set_name("hyon control")
    release_notes()
    return ControllerProcess(diagram, controller, decoder, Inbox(subscriber, names.sensors, lcm),
                             publishers, [(names.command, command), (names.telemetry, telemetry)],
                             names, scenario)


class ControllerLoop:
    """Answers every sensor message (module docstring): ``poll`` handles
    what has arrived; ``done`` once the stamps reach the scenario's duration
    or the station has been silent for ``options.wait`` s. What it keeps
    between messages is the loop's, not the controller's state: the
    simulator's Context holds that."""

    def __init__(self, process: ControllerProcess, lcm: DrakeLcm, options: LinkOptions,
                 inspector: Inspector | None = None):
        self.process, self.lcm, self.options = process, lcm, options
        # The live inspector's page (hyon.view.inspector), read after each answer.
        self.inspector = inspector
        scenario = process.scenario
        self.simulator = Simulator(process.diagram)
        # Driven by the messages: the station keeps the time and the pace.
        config = copy.copy(scenario.simulator_config)
        config.target_realtime_rate = 0.0
        ApplySimulatorConfig(config, self.simulator)
        self.context = self.simulator.get_mutable_context()
        process.diagram.SetRandomContext(self.context, RandomGenerator(scenario.random_seed))
        self.decoder_context = process.decoder.GetMyMutableContextFromRoot(self.context)
        self.started = self.silent = self.done = False
        self.first_t = math.nan  # the first tick answered
        self.status, self.ticks, self.fault_ticks = OK, 0, 0
        self.last = time.monotonic()
        self.answer_s = array("d")  # [s, wall] each answer, the sensors in hand to the command sent
        # The last answer's messages, sent again should the station repeat its
        # sensors (it lost the answer): the controller has moved on since.
        self.answered: tuple[float, list] | None = None
        controller = process.controller
        self.steps = StepsSender(controller, process.channels.steps, lcm) \
            if controller.HasSubsystemNamed("stepping") else None

    def poll(self, timeout_ms: int = 0) -> None:
        """Handles the messages that have arrived (waiting up to ``timeout_ms``)."""
        handle(self.lcm, timeout_ms)
        start = time.perf_counter()
        message = self.process.sensors.take()
        if message is None:
            self._quiet(time.monotonic() - self.last)
        else:
            self.last = time.monotonic()
            self._answer(message, start)

    def _quiet(self, quiet: float) -> None:
        o = self.options
        if self.started and not self.silent and quiet > o.timeout:
            self.silent = True  # the fault command, once, on the last good velocities
            self.process.decoder.set_silent(self.decoder_context, True)
            say(f"control: no sensor message for {o.timeout:g} s after t = "
                f"{self.context.get_time():.3f} s: fault command (joint damping)")
            publish(self.process, self.context)
        if quiet > o.wait:
            say(f"control: no sensor message for {o.wait:g} s: stopping")
            self.done = True

    def _answer(self, message, start: float) -> None:
        scenario, decoder, context = self.process.scenario, self.process.decoder, self.context
        period = scenario.controller.period
        k = round(stamp_s(message.timestamp) / period)
        t = k * period  # the station's tick, the same double as its own
        if self.started and t < context.get_time():
            if self.answered is not None and t == self.answered[0]:
                self._send_again()
            return  # older than one answered already
        if t > scenario.duration + period:  # the controller would run to it
            say(f"control: dropped a sensor message stamped {t:.3f} s, past the scenario's "
                f"end ({scenario.duration:g} s)")
            return
        if not self.started:
            context.SetTime(t)  # the station's time, should it have started first
            self.process.sensors.deliver(context)
            latch_holds(self.process.controller.holds, context)
            self.simulator.Initialize()
            self.started, self.first_t = True, t
        else:
            if t > context.get_time():
                self.simulator.AdvanceTo(t)
            self.process.sensors.deliver(context)
        if self.silent:
            self.silent = False
            decoder.set_silent(self.decoder_context, False)
            say(f"control: sensor messages again at t = {t:.3f} s")
        status, why = decoder.check(self.decoder_context)
        if status != self.status:
            say(f"control: sensors at t = {t:.3f} s cannot be used ({STATUS_NAMES[status]}: "
                f"{why}): fault command (joint damping)"
                if status != OK else f"control: sensors good again at t = {t:.3f} s")
            self.status = status
        self.fault_ticks += status != OK
        command, telemetry = self.process.publishers
        command.ForcedPublish(command.GetMyContextFromRoot(context))
        self.answer_s.append(time.perf_counter() - start)
        if self.steps is not None:  # before the telemetry: the station has both with it
            self.steps.send(context, t)
        telemetry.ForcedPublish(telemetry.GetMyContextFromRoot(context))
        self.answered = (t, [(channel, encoder.get_message_output_port().Eval(
            encoder.GetMyContextFromRoot(context))) for channel, encoder in self.process.sent])
        self.ticks += 1
        if (k + 1) * period > scenario.duration:  # the station's last tick
            self.done = True
        if self.inspector is not None:  # at most every PUBLISH_PERIOD_S of wall time
            self.inspector.publish(context, "done" if self.done else "running",
                                   f"answered t = {t:.3f} s ({STATUS_NAMES[status]})",
                                   force=self.done)
        # The updates of t_k, while the station steps (module doc); not at the
        # first tick, whose sensors come again after the station's initialization.
        if not self.done and t > self.first_t:
            self.simulator.AdvanceTo((k + 1) * period)

    def _send_again(self) -> None:
        """The last answer's command and telemetry, as they were sent."""
        for channel, message in self.answered[1]:
            self.lcm.Publish(channel, message.encode())

    def summary(self) -> dict:
        return {"ticks": self.ticks, "fault_ticks": self.fault_ticks,
                "time_s": self.context.get_time(), "status": STATUS_NAMES[self.status],
                "started": self.started, "answer_ms": quantiles_ms(self.answer_s)}


def serve(process: ControllerProcess, lcm: DrakeLcm, options: LinkOptions,
          inspector: Inspector | None = None) -> dict:
    """Answers the station until it is done (``ControllerLoop``), the
    ``inspector`` (when given) showing the controller's stages as it goes."""
    loop = ControllerLoop(process, lcm, options, inspector)
    say(f"control: waiting for sensors on {process.channels.sensors}")
    while not loop.done:
        loop.poll(5)
    return loop.summary()


def publish(process: ControllerProcess, root_context) -> None:
    """The command, then the telemetry, of the context's time."""
    for publisher in process.publishers:
        publisher.ForcedPublish(publisher.GetMyContextFromRoot(root_context))
