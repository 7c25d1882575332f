"""Running the station over LCM: the handshake of t = 0, then the run
chunk by chunk as ``hyon run`` does (hyon.sim.run), in lockstep (each
control tick waits for its command) or free-running, and the same report."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from pydrake.lcm import DrakeLcm

from hyon.hardware.inbox import Inbox, handle
from hyon.hardware.links import LinkOptions, say
from hyon.hardware.station_side import (
    CommandWatch,
    StationProcess,
    make_station_process,
    make_station_simulator,
)
from hyon.measure.logs import RunLog
from hyon.measure.recorder import RunRecorder
from hyon.progress import Progress
from hyon.scenario.errors import ScenarioError
from hyon.scenario.schema import Scenario
from hyon.sim.build import latch_holds
from hyon.sim.run import PROGRESS_AFTER_S, chunk_length
from hyon.view.live import Viewer
from systems.io.signals import stamp_us

RESEND_S = 0.1  # [s, wall] between the t = 0 sensors sent again while the controller starts
# [s, wall] between the last tick's sensors sent again, free-running: DrakeLcm
# keeps one message per subscription, the first that came, so a busy
# controller may lose the last one and would wait --wait for more.
LAST_RESEND_S = 0.002


@dataclass
class SimResult:
    process: StationProcess
    report: dict
    log: RunLog | None = None
    failed_outputs: list[str] = field(default_factory=list)
    written_logs: list[str] = field(default_factory=list)


def _wait_for(lcm: DrakeLcm, inboxes: list[Inbox], stamp: int, timeout: float,
              resend=None, idle=None, every: float = RESEND_S) -> bool:
    """Handles messages until every inbox's newest message has ``stamp``
    [us], for up to ``timeout`` wall seconds (``resend()`` every ``every`` s;
    ``idle()`` after each handling: a controller in this process)."""
    start = sent = time.monotonic()
    newest = [None] * len(inboxes)
    while True:
        handle(lcm, 0 if idle is not None or timeout <= 0.0 else 1)
        if idle is not None:
            idle()
        for i, inbox in enumerate(inboxes):
            message = inbox.take()
            if message is not None:
                newest[i] = message.timestamp
        if all(s == stamp for s in newest):
            return True
        now = time.monotonic()
        if now - start > timeout:
            return False
        if resend is not None and now - sent > every:
            resend()
            sent = now


def _chunk_ends(duration: float) -> list[float]:
    """Where hyon.sim.run reads the logs, the same instants."""
    chunk = chunk_length(duration)
    ends, t = [], 0.0
    while t < duration:
        t = min(duration, t + chunk)
        ends.append(t)
    return ends


def run_station(*, scenario: Scenario, base_dir: Path, where: str, lcm: DrakeLcm,
                options: LinkOptions, progress: bool = True, viewer: Viewer | None = None,
                log_paths=(), idle=None) -> SimResult:
    """Simulates the station of ``scenario`` against a controller over LCM
    (module docstring) and returns the report, as hyon.sim.run.run does.
    ``idle``: called while waiting for a command (a controller in this
    process, over memq://)."""
    process = make_station_process(scenario, base_dir, where, lcm, options, viewer)
    scenario = process.scenario
    assembly = process.assembly
    simulator = make_station_simulator(process, options)
    context = simulator.get_mutable_context()
    publisher = process.sensor_publisher
    inboxes = [process.command, process.telemetry]
    say(f"sim: sensors on {process.channels.sensors}, waiting for the controller's command "
        f"on {process.channels.command}")
    if not _wait_for(lcm, inboxes, 0, options.wait, lambda: publisher.ForcedPublish(
            publisher.GetMyContextFromRoot(context)), idle):
        raise ScenarioError(f"--wait {options.wait:g}: no command on {process.channels.command} "
                            f"and {process.channels.telemetry} within {options.wait:g} s: "
                            f"start `hyon control` on the same scenario and --lcm "
                            f"{options.url}")
    for inbox in inboxes:
        inbox.deliver(context)
    latch_holds(assembly.holds, context)
    assembly.mass = _controller_mass(process, context)
    recorder = RunRecorder(assembly, scenario, log_paths,
                           steps=None if process.steps is None else process.steps.report)
    if viewer is not None:
        viewer.prepare(simulator, assembly)
    watch = CommandWatch(process, lcm)
    simulator.set_monitor(watch)
    # Initialize publishes the sensors of t = 0 again, after the
    # initialization events (pushes, support phases): the command of the
    # first tick answers those, as in one process; the latch above read
    # the controller's answer to the sensors before them, as one process's does.
    simulator.Initialize()
    if not _wait_for(lcm, inboxes, 0, options.wait, idle=idle):
        raise ScenarioError(f"--wait {options.wait:g}: no command for t = 0 on "
                            f"{process.channels.command} within {options.wait:g} s")
    for inbox in inboxes:
        inbox.deliver(context)
    period, duration = scenario.controller.period, scenario.duration
    missed, waiting = 0, True
    wall_start = time.perf_counter()
    error = ""
    with Progress(duration, show=progress and duration > PROGRESS_AFTER_S) as bar:
        try:
            k = 0
            for end in _chunk_ends(duration):
                try:
                    if not options.lockstep:
                        simulator.AdvanceTo(end)
                    while options.lockstep and (k + 1) * period <= end + 0.5 * period:
                        k += 1
                        t = min(k * period, duration)
                        simulator.AdvanceTo(t)
                        if t < k * period:  # the end between two ticks: no command due
                            break
                        if waiting and not _wait_for(lcm, inboxes, stamp_us(t), options.timeout,
                                                             idle=idle):
                            waiting = False
                            say(f"sim: no command for t = {t:.3f} s within {options.timeout:g} s "
                                "(wall): running on without waiting; the last command holds "
                                f"until it is {options.timeout:g} s old, then zero torque")
                        if not waiting:
                            missed += 1
                            waiting = _wait_for(lcm, inboxes, stamp_us(t), 0.0, idle=idle)
                            if waiting:
                                say(f"sim: commands in step again at t = {t:.3f} s")
                        for inbox in inboxes:
                            inbox.deliver(context)
                except RuntimeError as e:
                    error = " ".join(str(e).split())[:300]
                    break
                if simulator.get_context().get_time() < end:
                    simulator.AdvanceTo(end)
                bar.update(end, f"{end:6.2f}/{duration:.2f} s sim, {bar.elapsed():6.1f} s wall")
                if recorder.update(context) is not None:
                    break
            wall = time.perf_counter() - wall_start
            if not options.lockstep and not error:  # the controller answers the last tick
                _wait_for(lcm, [process.command], stamp_us(context.get_time()), options.timeout,
                          lambda: publisher.ForcedPublish(publisher.GetMyContextFromRoot(
                              context)), idle, every=LAST_RESEND_S)
            recorder.finish(context)
        except BaseException:
            recorder.abort()
            raise
    report = recorder.report(context.get_time(), wall, error)
    report["lcm"] = {"url": options.url, "channels": vars(process.channels),
                     "lockstep": options.lockstep, "realtime": options.realtime,
                     "timeout_s": options.timeout, "command_fault_steps": watch.fault_steps,
                     "ticks_not_waited_for": missed,
                     # wall-clock figures, not the run's: compare_runs leaves them out
                     "wall_timing": watch.wall_timing()}
    return SimResult(process, report, recorder.log(), recorder.failed_outputs,
                     recorder.written_logs)


def _controller_mass(process: StationProcess, root_context) -> float:
    """The mass the controller believes in, from its telemetry."""
    decoder = process.telemetry_decoder
    return float(decoder.GetOutputPort("controller").Eval(
        decoder.GetMyContextFromRoot(root_context))[0])
