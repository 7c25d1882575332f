"""Running a scenario: build, simulate with progress, report."""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

from pydrake.common import RandomGenerator
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from hyon.assembly import Assembly, make_assembly
from hyon.live import Viewer
from hyon.logs import RunLog
from hyon.recorder import RunRecorder
from hyon.scenario import Scenario

PROGRESS_AFTER_S = 3.0  # runs longer than this (simulated) show progress
MAX_CHUNK_S = 1.0  # simulated seconds between readings of the logs


@dataclass
class RunResult:
    station: Assembly  # the whole diagram (hyon.assembly)
    report: dict
    log: RunLog | None = None  # every logged signal by name, decimated if long (hyon.logs)


def run(*, scenario: Scenario, base_dir: Path, where: str = "scenario",
        progress: bool = True, stop_on_fall: bool = True,
        viewer: Viewer | None = None, log_paths=(), drop_chunks: bool = True) -> RunResult:
    """Simulates ``scenario`` and returns the station and the report;
    ``viewer`` shows it in Meshcat (hyon.live); ``log_paths`` (.npz, .csv)
    receive every logged signal as the run goes. The measurements are
    reduced chunk by chunk and dropped (hyon.recorder), unless ``drop_chunks``
    is False: then the logs hold the whole run until its end."""
    station = make_assembly(scenario, base_dir, where, viewer=viewer)
    simulator = Simulator(station.diagram)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    station.diagram.SetRandomContext(simulator.get_mutable_context(),
                                     RandomGenerator(scenario.random_seed))
    station.latch_holds(simulator.get_mutable_context())
    if viewer is not None:
        viewer.prepare(simulator, station)
    simulator.Initialize()
    recorder = RunRecorder(station, scenario, log_paths, drop_chunks)
    try:
        report = _simulate(simulator, scenario, recorder, progress, stop_on_fall,
                           station.mass)
    except BaseException:
        recorder.abort()
        raise
    return RunResult(station, {**report, **recorder.report()}, recorder.log())


def _simulate(simulator: Simulator, scenario: Scenario, recorder: RunRecorder,
              progress: bool, stop_on_fall: bool, mass: float) -> dict:
    """Advances chunk by chunk to the scenario's end (or the fall), feeding
    ``recorder``; the report's first entries."""
    context = simulator.get_mutable_context()
    show = progress and scenario.duration > PROGRESS_AFTER_S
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
        if show:
            _progress(t, scenario.duration, time.perf_counter() - wall_start)
        if recorder.update(context) is not None and stop_on_fall:
            break
    wall = time.perf_counter() - wall_start
    if show:
        sys.stderr.write("\n")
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


def _progress(t: float, duration: float, wall: float) -> None:
    width = 30
    done = int(width * t / duration)
    sys.stderr.write(f"\r  [{'#' * done}{'.' * (width - done)}] {t:6.2f}/{duration:.2f} s "
                     f"sim, {wall:6.1f} s wall")
    sys.stderr.flush()
