"""Running a scenario: build, simulate with progress, report."""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

from pydrake.common import RandomGenerator
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from hyon.experiments import experiment_report
from hyon.live import Viewer
from hyon.logs import RunLog, collect_log
from hyon.monitor import Measurements
from hyon.report import allocation_report, balance_report, fall_time, fault_report
from hyon.scenario import Scenario
from hyon.assembly import FAULT_STAGES, Assembly, make_assembly

PROGRESS_AFTER_S = 3.0  # runs longer than this (simulated) show progress


@dataclass
class RunResult:
    station: Assembly  # the whole diagram (hyon.assembly)
    report: dict
    log: RunLog | None = None  # every logged signal by name (hyon.logs)


def run(*, scenario: Scenario, base_dir: Path, where: str = "scenario",
        progress: bool = True, stop_on_fall: bool = True,
        viewer: Viewer | None = None) -> RunResult:
    """Simulates ``scenario`` and returns the station and the report;
    ``viewer`` shows it in Meshcat (hyon.live)."""
    station = make_assembly(scenario, base_dir, where, viewer=viewer)
    simulator = Simulator(station.diagram)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    station.diagram.SetRandomContext(simulator.get_mutable_context(),
                                     RandomGenerator(scenario.random_seed))
    station.latch_holds(simulator.get_mutable_context())
    if viewer is not None:
        viewer.prepare(simulator, station)
    simulator.Initialize()
    context = simulator.get_context()
    measurements = Measurements(station)  # rebuilt from the logs as the run goes
    layout = measurements.layout
    r = scenario.report

    show = progress and scenario.duration > PROGRESS_AFTER_S
    chunk = max(0.25, scenario.duration / 40.0)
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
        if stop_on_fall:  # the new samples only
            new = measurements.update(context)
            fell_at, why = fall_time(measurements.t, measurements.monitor, layout,
                                     r.fall_height_fraction, r.fall_tilt, start=new)
            if fell_at is not None:
                break
    wall = time.perf_counter() - wall_start
    if show:
        sys.stderr.write("\n")
    measurements.update(context)
    times, data = measurements.t, measurements.monitor
    if fell_at is None:
        fell_at, why = fall_time(times, data, layout, r.fall_height_fraction, r.fall_tilt)
    report = {
        "fell": fell_at is not None,
        "fall_time_s": fell_at,
        "fall_reason": why,
        "sim_time_s": float(context.get_time()),
        "wall_time_s": wall,
        "realtime_factor": float(context.get_time()) / wall if wall > 0 else None,
        "mass_kg": station.mass,
    }
    if error:
        report["error"] = error
    if times.size:
        report.update(balance_report(times, data, layout, station.robot.contact_labels,
                                     r.settle_time))
    report["allocation"] = allocation_report(
        station.allocation_log.FindLog(context).data())
    report["faults"] = fault_report(
        station.fault_log.FindLog(context).data(), FAULT_STAGES)
    run_log = collect_log(station, context, scenario, measurements)
    report.update(experiment_report(run_log))
    return RunResult(station, report, run_log)


def _progress(t: float, duration: float, wall: float) -> None:
    width = 30
    done = int(width * t / duration)
    sys.stderr.write(f"\r  [{'#' * done}{'.' * (width - done)}] {t:6.2f}/{duration:.2f} s "
                     f"sim, {wall:6.1f} s wall")
    sys.stderr.flush()
