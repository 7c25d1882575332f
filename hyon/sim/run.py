"""Running a scenario: build (hyon.sim.build), simulate with progress, report."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from hyon.measure.logs import RunLog
from hyon.measure.recorder import RunRecorder
from hyon.progress import Progress, say_wall_time
from hyon.scenario.schema import Scenario
from hyon.sim.build import Assembly, make_simulation
from hyon.view.live import Viewer

PROGRESS_AFTER_S = 3.0  # runs longer than this (simulated) show progress
LONG_RUN_S = 60.0  # runs longer than this (simulated) say how long they will take
MAX_CHUNK_S = 1.0  # simulated seconds between readings of the logs


@dataclass
class RunResult:
    assembly: Assembly  # the whole diagram (hyon.sim.build)
    report: dict
    log: RunLog | None = None  # every logged signal by name, decimated if long (hyon.measure.logs)
    # One line per --log file that could not be written (the others were).
    failed_outputs: list[str] = field(default_factory=list)
    written_logs: list[str] = field(default_factory=list)  # the --log files written


def run(*, scenario: Scenario, base_dir: Path, where: str = "scenario",
        progress: bool = True, stop_on_fall: bool = True,
        viewer: Viewer | None = None, log_paths=(), drop_chunks: bool = True) -> RunResult:
    """Simulates ``scenario`` and returns the assembly and the report;
    ``viewer`` shows it in Meshcat (hyon.view.live); ``log_paths`` (.npz, .csv)
    receive every logged signal as the run goes. The simulation advances
    chunk by chunk to the scenario's end (or the fall); after each chunk the
    measurements are reduced and dropped (hyon.measure.recorder), unless
    ``drop_chunks`` is False: then the logs hold the whole run until its end."""
    duration = scenario.duration
    chunk = chunk_length(duration)
    assembly, simulator = make_simulation(scenario, base_dir, where, viewer)
    recorder = RunRecorder(assembly, scenario, log_paths, drop_chunks)
    context = simulator.get_mutable_context()
    wall_start = time.perf_counter()
    error, t = "", 0.0
    with Progress(duration, show=progress and duration > PROGRESS_AFTER_S) as bar:
        try:
            while t < duration:
                t = min(duration, t + chunk)
                try:
                    simulator.AdvanceTo(t)
                except RuntimeError as e:
                    error = " ".join(str(e).split())[:300]
                    break
                if viewer is not None and viewer.stopped:  # live: a fall, or the reset
                    break
                if t == chunk and duration > LONG_RUN_S:
                    say_wall_time(duration, (time.perf_counter() - wall_start) / t)
                bar.update(t, f"{t:6.2f}/{duration:.2f} s sim, {bar.elapsed():6.1f} s wall")
                if recorder.update(context) is not None and stop_on_fall:
                    break
            wall = time.perf_counter() - wall_start
            recorder.finish(context)
        except BaseException:
            recorder.abort()
            raise
    report = recorder.report(context.get_time(), wall, error)
    return RunResult(assembly, report, recorder.log(), recorder.failed_outputs,
                     recorder.written_logs)


def chunk_length(duration: float) -> float:
    """Simulated seconds between two readings of the logs: a fortieth of
    the run, at least 0.25 s and at most MAX_CHUNK_S."""
    return min(MAX_CHUNK_S, max(0.25, duration / 40.0))


def build_run(*, scenario: Scenario, base_dir: Path, where: str = "scenario") -> None:
    """Builds what ``run`` builds before its first step (the diagram, the
    simulator, the recorder) and simulates nothing: the checks of the
    scenario against the robot model alone (a bad one raises ScenarioError)."""
    assembly, _ = make_simulation(scenario, base_dir, where)
    RunRecorder(assembly, scenario)
