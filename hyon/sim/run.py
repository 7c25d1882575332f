"""Running a scenario: build, simulate with progress, report."""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from pydrake.common import RandomGenerator
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from hyon.measure.logs import RunLog
from hyon.measure.recorder import RunRecorder
from hyon.measure.steps import stepping_report
from hyon.progress import Progress
from hyon.scenario.schema import Scenario
from hyon.sim.build import Assembly, make_assembly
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
    receive every logged signal as the run goes. The measurements are
    reduced chunk by chunk and dropped (hyon.measure.recorder), unless ``drop_chunks``
    is False: then the logs hold the whole run until its end."""
    assembly, simulator = make_simulation(scenario, base_dir, where, viewer)
    recorder = RunRecorder(assembly, scenario, log_paths, drop_chunks)
    try:
        report = _simulate(simulator, scenario, recorder, progress, stop_on_fall,
                           assembly.mass, viewer)
    except BaseException:
        recorder.abort()
        raise
    report.update(stepping_report(assembly.controller, simulator.get_context()))
    return RunResult(assembly, {**report, **recorder.report()}, recorder.log(),
                     recorder.failed_outputs, recorder.written_logs)


def build_run(*, scenario: Scenario, base_dir: Path, where: str = "scenario") -> None:
    """Builds what ``run`` builds before its first step (the diagram, the
    simulator, the recorder) and simulates nothing: the checks of the
    scenario against the robot model alone (a bad one raises ScenarioError)."""
    assembly, _ = make_simulation(scenario, base_dir, where)
    RunRecorder(assembly, scenario)


def make_simulation(scenario: Scenario, base_dir: Path, where: str,
                    viewer: Viewer | None = None, initialize: bool = True
                    ) -> tuple[Assembly, Simulator]:
    """The run's diagram and its simulator, always built in the same order:
    the assembly, the scenario's simulator settings, the random seed, the
    holds latched to the first tick, the viewer, then (``initialize``)
    Initialize."""
    assembly = make_assembly(scenario, base_dir, where, viewer=viewer)
    simulator = Simulator(assembly.diagram)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    assembly.diagram.SetRandomContext(simulator.get_mutable_context(),
                                      RandomGenerator(scenario.random_seed))
    assembly.latch_holds(simulator.get_mutable_context())
    if viewer is not None:
        viewer.prepare(simulator, assembly)
    if initialize:
        simulator.Initialize()
    return assembly, simulator


def _simulate(simulator: Simulator, scenario: Scenario, recorder: RunRecorder,
              progress: bool, stop_on_fall: bool, mass: float,
              viewer: Viewer | None) -> dict:
    """Advances chunk by chunk to the scenario's end (or the fall), feeding
    ``recorder``; the report's first entries."""
    context = simulator.get_mutable_context()
    bar = Progress(scenario.duration, show=progress and scenario.duration > PROGRESS_AFTER_S)
    chunk = min(MAX_CHUNK_S, max(0.25, scenario.duration / 40.0))
    wall_start = time.perf_counter()
    fell_at, why, error = None, "", ""
    t = 0.0
    while t < scenario.duration:
        t = min(scenario.duration, t + chunk)
        try:
            simulator.AdvanceTo(t)
        except RuntimeError as e:
            fell_at, why = context.get_time(), "simulation failed"
            error = " ".join(str(e).split())[:300]
            break
        if viewer is not None and viewer.stopped:  # live: a fall, or the reset control
            break
        if t == chunk and scenario.duration > LONG_RUN_S:
            _estimate(scenario.duration, (time.perf_counter() - wall_start) / t)
        bar.update(t, f"{t:6.2f}/{scenario.duration:.2f} s sim, {bar.elapsed():6.1f} s wall")
        if recorder.update(context) is not None and stop_on_fall:
            break
    wall = time.perf_counter() - wall_start
    bar.close()
    recorder.finish(context)
    if not error:
        fell_at, why = recorder.fall
    report = {
        "fell": fell_at is not None,
        "fall_time_s": fell_at,
        "fall_reason": why,
        "sim_time_s": float(context.get_time()),
        "wall_time_s": wall,
        "realtime_factor": float(context.get_time()) / wall if wall > 0 else None,
        "mass_kg": mass,
    }
    if error:
        report["error"] = error
    return report


def _estimate(duration: float, wall_per_sim_s: float) -> None:
    """One line on stderr: the run's wall time at the pace of its first chunk."""
    wall = duration * wall_per_sim_s
    when = f"{wall / 3600:.1f} h" if wall >= 3600 else f"{wall / 60:.0f} min"
    sys.stderr.write(f"hyon: {duration:g} s simulated will take about {when} of wall time "
                     f"({wall_per_sim_s:.2f} s per simulated second so far)\n")
    sys.stderr.flush()
