"""What a run keeps of its measurements, in memory that does not grow with it.

The assembly's C++ log (hyon.measure.monitor) is read after each chunk of simulation
and then cleared. Each chunk's measurements are reduced into the
report's running statistics (hyon.measure.report, hyon.measure.metrics), appended to the
``--log`` files (hyon.measure.logs.LogWriter) and kept, decimated once the run is
long, for the figure (hyon.measure.logs.DecimatedLog); then the chunk is dropped.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from pydrake.systems.framework import Context

from hyon.measure.logs import PLOT_SAMPLES, DecimatedLog, LogColumns, LogWriter, RunLog
from hyon.measure.metrics import ExperimentStats
from hyon.measure.monitor import Measurements
from hyon.measure.report import BalanceStats, FallWatch, StatusStats, stepping_report
from hyon.outputs import OutputError
from hyon.scenario.schema import Scenario


class RunRecorder:
    """Reduces, writes and keeps a run's measurements chunk by chunk. With
    ``drop_chunks`` (the default) it reads the assembly's logs after every
    chunk and clears them; without, the logs keep the whole run and are read
    once, at ``finish``, as one chunk (the reference the chunked run equals).
    ``log_paths`` are streamed to as the run goes (``.npz`` / ``.csv``).

    Each chunk goes to the reductions of the measured chunk (the fall, the
    allocation's and the stages' status) and, as a log, to those of the log
    (balance, experiments, the figure's kept log) and to the log files."""

    def __init__(self, assembly, scenario: Scenario, log_paths=(), drop_chunks: bool = True,
                 plot_samples: int = PLOT_SAMPLES,
                 steps: Callable[[Context], dict] | None = None):
        r = scenario.report
        self._assembly, self._drop = assembly, drop_chunks
        self.measurements = Measurements(assembly, drop_logs=drop_chunks)
        # Without drop_chunks the whole run is read once, at finish, as one chunk.
        self._whole = None if drop_chunks else Measurements(assembly)
        self._columns = LogColumns(assembly, scenario, self.measurements)
        meta = self._columns.meta
        self._plot = DecimatedLog(plot_samples, expected_samples=round(
            scenario.duration / r.sample_period) + 1)
        self._writers: list[LogWriter] = []
        self.failed_outputs: list[str] = []  # one line per log file not written
        self.written_logs: list[str] = []  # the log files written, as given
        try:
            each_once = {Path(p).resolve(): p for p in reversed(list(log_paths))}
            for path in reversed(each_once.values()):
                self._writers.append(LogWriter(path, meta))
        except BaseException:
            self.abort()
            raise
        criterion = (self.measurements.layout, r.fall_height_fraction, r.fall_tilt)
        self._fall = FallWatch(*criterion)
        # Without drop_chunks the fall is watched as the logs grow.
        self._watch = self._fall if drop_chunks else FallWatch(*criterion)
        self._status = StatusStats(assembly.controller.fault_names)
        # The report's steps of the root context (a controller in another
        # process sends its own); by default the controller's step stage's.
        self._steps_of = steps or (lambda context: stepping_report(assembly.controller, context))
        balance = BalanceStats(meta["feet"], r.settle_time, meta["face_contacts"])
        experiments = ExperimentStats(meta)
        # The report's sections, in the report's order.
        self._sections = [balance, self._status, experiments]
        self._log_reductions = [balance, experiments, self._plot]
        self._steps: dict = {}

    def update(self, root_context) -> float | None:
        """Takes in the samples logged since the last call (the simulator's
        mutable context: the logs are cleared); returns the time of the
        robot's first fall, if it fell. Without ``drop_chunks`` only checks
        for the fall."""
        chunk = self.measurements.update(root_context)
        self._watch.add(chunk)
        if self._drop:
            self._status.add(chunk)
            log = self._columns.log(chunk)
            for writer in self._writers:
                writer.write(log)
            for reduction in self._log_reductions:
                reduction.add(log)
        return self._watch.when

    def finish(self, root_context) -> None:
        """Takes in the rest of the run and the steps it took
        (hyon.measure.report.stepping_report), and completes the log files."""
        self._steps = self._steps_of(root_context)
        if not self._drop:  # the whole run at once
            self._drop, self.measurements, self._watch = True, self._whole, self._fall
        self.update(root_context)
        for writer in self._writers:  # a failure keeps the other files
            try:
                writer.close()
            except OutputError as e:
                self.failed_outputs.append(str(e))
            else:
                self.written_logs.append(str(writer.path))
        self._writers = []

    def abort(self) -> None:
        """Removes the partial log files (an existing file stays as it was)."""
        for writer in self._writers:
            writer.abort()
        self._writers = []

    @property
    def fall(self) -> tuple[float | None, str]:
        """When the robot first fell and why (None, "" if it did not)."""
        return self._fall.when, self._fall.why

    def report(self, t: float, wall: float, error: str = "") -> dict:
        """The report of a run that stopped at ``t`` after ``wall`` seconds:
        how it ended (``error``: the simulator's failure, "" if none), the
        mass the controller believes in, then the measured sections."""
        fell_at, why = (t, "simulation failed") if error else self.fall
        sim_time = float(t)
        report = {
            "fell": fell_at is not None,
            "fall_time_s": fell_at,
            "fall_reason": why,
            "sim_time_s": sim_time,
            "wall_time_s": wall,
            "realtime_factor": sim_time / wall if wall > 0 else None,
            "mass_kg": self._assembly.mass,
        }
        if error:
            report["error"] = error
        report.update(self.sections())
        return report

    def sections(self) -> dict:
        """The report's measured sections, in the report's order: the steps
        taken (after ``finish``), then each reduction's."""
        out = dict(self._steps)
        for section in self._sections:
            out.update(section.result())
        return out

    def log(self) -> RunLog | None:
        """Every signal by name; decimated if the run was long (DecimatedLog)."""
        return self._plot.log()
