"""Driving a sweep: every grid point is a chain of runs (one run, or a
bisection for the largest recovered value), fed to an executor as runs end."""

from __future__ import annotations

import dataclasses as dc
import math
from collections.abc import Generator
from pathlib import Path

from hyon.progress import Progress
from hyon.scenario.errors import ScenarioError
from hyon.sweep.executors import PROCESS_DIED, RESULT_FIELDS, recovered
from hyon.sweep.spec import Sweep, Task
from hyon.sweep.table import ResultsTable

PROCESS_RETRIES = 2

# A chain yields tasks and is sent each task's row; its return value (if any)
# is a search result. A grid point is a chain of one task.
Chain = Generator[Task, dict, dict | None]


def _single(task: Task) -> Chain:
    yield task
    return None


def _bisection(sweep: Sweep, point: dict) -> Chain:
    s = sweep.spec.search
    lo, hi = s.lo, s.hi
    probes = 1
    row = yield sweep.task({**point, s.name: hi})
    if recovered(row, s.max_foot_lift):
        return {**point, "largest_recovered": hi, "smallest_fallen": None, "probes": probes,
                "steps_at_largest": row.get("steps")}
    fallen, found, steps = hi, False, None
    while fallen - lo > s.tolerance:
        mid = 0.5 * (lo + fallen)
        probes += 1
        row = yield sweep.task({**point, s.name: mid})
        if recovered(row, s.max_foot_lift):
            lo, found, steps = mid, True, row.get("steps")
        else:
            fallen = mid
    if not found:
        probes += 1
        row = yield sweep.task({**point, s.name: lo})
        if not recovered(row, s.max_foot_lift):
            return {**point, "largest_recovered": None, "smallest_fallen": lo,
                    "probes": probes, "steps_at_largest": None}
        steps = row.get("steps")
    return {**point, "largest_recovered": lo, "smallest_fallen": fallen, "probes": probes,
            "steps_at_largest": steps}


def expected_runs(sweep: Sweep) -> int:
    points = len(sweep.grid())
    s = sweep.spec.search
    if s is None:
        return points
    return points * (1 + max(0, math.ceil(math.log2((s.hi - s.lo) / s.tolerance))))


@dc.dataclass
class SweepOutcome:
    table: ResultsTable
    ran: int = 0
    resumed: int = 0
    fell: int = 0
    errors: int = 0


def run_sweep(sweep: Sweep, out_dir: Path, executor, progress: bool = True,
              resume: bool = True) -> SweepOutcome:
    """Runs every task of the sweep not already in ``out_dir``'s table."""
    table = ResultsTable(out_dir, sweep, resume)
    outcome = SweepOutcome(table)
    if sweep.spec.search is None:
        chains = [_single(sweep.task(p)) for p in sweep.grid()]
    else:
        chains = [_bisection(sweep, p) for p in sweep.grid()]
    bar = SweepProgress(expected_runs(sweep), progress)
    pending: dict = {}  # future -> (task, [(chain index, probe index)])
    inflight: dict[str, object] = {}  # task key -> future
    results: dict[int, dict] = {}
    steps = [0] * len(chains)

    def feed(index: int, row: dict | None) -> None:
        chain = chains[index]
        while True:
            try:
                task = next(chain) if row is None else chain.send(row)
            except StopIteration as stop:
                if stop.value is not None:
                    results[index] = stop.value
                return
            order = (index, steps[index])
            steps[index] += 1
            cached = table.cached(task)
            if cached is not None:
                if task.key not in table.rows:
                    outcome.resumed += 1
                    outcome.fell += bool(cached["fell"])
                    outcome.errors += bool(cached["error"])
                    bar.update(outcome, resumed=True)
                table.add(cached, order)
                row = cached
                continue
            if task.key in inflight:
                pending[inflight[task.key]][1].append((index, order))
            else:
                future = executor.submit(task)
                inflight[task.key] = future
                pending[future] = (task, [(index, order)])
            return

    attempts: dict[str, int] = {}
    try:
        for i in range(len(chains)):
            feed(i, None)
        while pending:
            for future in executor.wait(list(pending)):
                task, waiters = pending.pop(future)
                inflight.pop(task.key, None)
                row = _result(future, task)
                if row is None and attempts.get(task.key, 0) < PROCESS_RETRIES:
                    # Its process died (perhaps because of another run in it):
                    # run it again in a new one.
                    attempts[task.key] = attempts.get(task.key, 0) + 1
                    retry = executor.submit(task)
                    inflight[task.key] = retry
                    pending[retry] = (task, waiters)
                    continue
                if row is None:
                    row = {"key": task.key, **task.values, **dict.fromkeys(RESULT_FIELDS),
                           "fell": True, "error": f"{PROCESS_DIED} (tried "
                           f"{PROCESS_RETRIES + 1} times)"}
                outcome.ran += 1
                outcome.fell += bool(row["fell"])
                outcome.errors += bool(row["error"])
                for _, order in waiters:
                    table.add(row, order)
                bar.update(outcome)
                for index, _ in waiters:
                    feed(index, row)
    finally:
        for future in pending:
            future.cancel()
        bar.close()
    table.searches = [results[i] for i in sorted(results)]
    table.write()
    return outcome


def _result(future, task: Task) -> dict | None:
    """The run's row, or None if the process running it died."""
    try:
        return future.result()
    except ScenarioError:
        raise
    except Exception:  # noqa: BLE001 - the worker died (or the cluster lost it)
        return None


class SweepProgress:
    """Runs done, resumed and fallen, and the time left, as a progress line."""

    def __init__(self, total: int, show: bool):
        self.bar = Progress(max(total, 1), show)

    def update(self, outcome: SweepOutcome, resumed: bool = False) -> None:
        done = outcome.ran + outcome.resumed
        self.bar.total = max(self.bar.total, done)
        elapsed = self.bar.elapsed()
        left = ""
        if outcome.ran and not resumed:
            rate = elapsed / outcome.ran
            left = f", ~{_minutes(rate * max(0, self.bar.total - done))} left"
        self.bar.update(done, f"{done}/{self.bar.total} runs ({outcome.resumed} resumed, "
                              f"{outcome.fell} fell), {_minutes(elapsed)}{left}")

    def close(self) -> None:
        self.bar.close()


def _minutes(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.1f} min"


