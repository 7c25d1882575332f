"""Running a sweep's tasks: here one by one, in a process pool, or on Dask.

pydrake is not fork-safe once imported, so pool workers are ``spawn``-ed.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import multiprocessing
import time
from pathlib import Path

from hyon.scenario.errors import ScenarioError
from hyon.sweep.jobs import usable_cpus
from hyon.sweep.spec import Task
from hyon.sweep.validation import naming, read_task

RESULT_FIELDS = ("fell", "fall_time_s", "max_com_horizontal_error_m",
                 "final_com_horizontal_error_m", "min_com_height_m", "max_foot_lift_m",
                 "sim_time_s", "wall_time_s", "error", "steps")  # steps: how many (stepping on)
PROCESS_DIED = "the simulation process died"
# pydrake keeps every Diagram built with Python systems alive, about 6 MB a
# run of the shipped robot (benchmarks/sweep_memory_benchmark.py): the pool
# is replaced once its workers have taken this many runs each, so that a
# long sweep's memory stays bounded, for a drain and a start (about 2 s)
# every this many runs. (The pool's own max_tasks_per_child hangs on
# Python 3.11.) While it drains, the runs it finished wait to be recorded.
RUNS_PER_WORKER = 20
CONNECT_TIMEOUT = "20s"  # to a Dask scheduler


def run_task(task: Task) -> dict:
    """Simulates one run (in a worker process). A run that fails inside the
    simulation counts as fallen, with the error; bad input raises."""
    from hyon.sim import run as running  # the simulation stack, in the worker alone

    loaded = read_task(task)
    start = time.perf_counter()
    try:
        with naming(task):
            report = running.run(scenario=loaded.scenario, base_dir=Path(task.scenario).parent,
                                 where=loaded.where, progress=False).report
    except ScenarioError:
        raise
    except Exception as e:  # noqa: BLE001 - any failure of the simulation itself
        report = {"fell": True, "wall_time_s": time.perf_counter() - start,
                  "error": f"{type(e).__name__}: {' '.join(str(e).split())[:300]}"}
    row = {"key": task.key, **task.values}
    if "steps" in report:
        report = {**report, "steps": len(report["steps"])}
    for field in RESULT_FIELDS:
        value = report.get(field)
        if isinstance(value, float) and not math.isfinite(value):
            value = None
        row[field] = value
    row["fell"] = bool(row["fell"])
    row["error"] = row["error"] or ""
    # The highest any contact body's lowest point rose above the ground
    # (the report's contact_bodies.*.max_lift_m): whether the feet stayed down.
    lifts = [b.get("max_lift_m") for b in report.get("contact_bodies", {}).values()]
    row["max_foot_lift_m"] = max(lifts) if lifts and None not in lifts else None
    return row


def recovered(row: dict, max_foot_lift: float | None = None) -> bool:
    """The run did not fall nor fail and, with ``max_foot_lift`` [m], every
    contact body stayed within it of the ground."""
    if row["fell"] or row["error"]:
        return False
    lift = row.get("max_foot_lift_m")
    return max_foot_lift is None or (lift is not None and lift <= max_foot_lift)


class SerialExecutor:
    """Runs the tasks one by one in this process (``--jobs 1``), each when
    it is waited for, so every finished run is recorded before the next."""

    def __init__(self):
        self._tasks: dict[cf.Future, Task] = {}

    def submit(self, task: Task) -> cf.Future:
        future: cf.Future = cf.Future()
        self._tasks[future] = task
        return future

    def wait(self, futures):
        future = next(iter(futures))
        task = self._tasks.pop(future)
        try:
            future.set_result(run_task(task))
        except Exception as e:  # noqa: BLE001 - handed to the caller as for a pool
            future.set_exception(e)
        return {future}

    def close(self) -> None:
        pass


class PoolExecutor:
    """Processes on this machine, started with ``spawn``. Once its workers
    have taken ``RUNS_PER_WORKER`` runs each, the pool is replaced: the next
    ``submit`` waits for the runs it holds to finish (their futures stay
    valid), then a fresh pool takes the run."""

    def __init__(self, jobs: int):
        self._jobs = jobs
        self._pool = self._new_pool()

    def _new_pool(self) -> cf.ProcessPoolExecutor:
        self._taken = 0  # runs the pool has been given
        return cf.ProcessPoolExecutor(max_workers=self._jobs,
                                      mp_context=multiprocessing.get_context("spawn"))

    def submit(self, task: Task) -> cf.Future:
        if self._taken >= RUNS_PER_WORKER * self._jobs:
            self._pool.shutdown(wait=True)
            self._pool = self._new_pool()
        self._taken += 1
        try:
            return self._pool.submit(run_task, task)
        except cf.process.BrokenProcessPool:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = self._new_pool()
            self._taken = 1
            return self._pool.submit(run_task, task)

    def wait(self, futures):
        done, _ = cf.wait(futures, return_when=cf.FIRST_COMPLETED)
        return done

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


class DaskExecutor:
    """Workers of a Dask distributed cluster (``--scheduler ADDRESS``). They
    must see this machine's files at the same paths and import hyon."""

    def __init__(self, address: str):
        try:
            from distributed import Client
        except ImportError:
            raise ScenarioError("--scheduler: Dask distributed is not installed "
                                "(pip install 'dask[distributed]')") from None
        try:
            self._client = Client(address, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError, TypeError) as e:
            raise ScenarioError(f"--scheduler {address}: cannot connect: "
                                f"{' '.join(str(e).split())[:200]}") from None

    def submit(self, task: Task):
        return self._client.submit(run_task, task, key=f"hyon-run-{task.key}", pure=False)

    def wait(self, futures):
        from distributed import wait

        return wait(list(futures), return_when="FIRST_COMPLETED").done

    def close(self) -> None:
        self._client.close()


def make_executor(jobs: int | None = None, scheduler: str | None = None):
    if scheduler:
        return DaskExecutor(scheduler)
    jobs = jobs or usable_cpus()
    return SerialExecutor() if jobs == 1 else PoolExecutor(jobs)


