"""Memory of a sweep's workers as the runs add up.

    PYTHONPATH=$PWD .venv/bin/python benchmarks/sweep_memory_benchmark.py \
        [--runs 60] [--duration 0.05] [--jobs 2]

pydrake keeps alive every Diagram built with Python systems, so a process
that simulates run after run grows with each. This runs ``--runs`` short
``stand.yaml`` runs (``--duration`` simulated seconds each) through the
sweep's process pool (hyon.sweep.executors.PoolExecutor, ``--jobs``
workers), then the same number one by one in this process (``--jobs 1``,
SerialExecutor), and prints the peak resident memory of the largest worker
(the kernel's ``ru_maxrss`` of the children) and of this process, before
and after its runs, and the growth per run in this process.
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hyon.sweep.executors import PoolExecutor, SerialExecutor  # noqa: E402
from hyon.sweep.spec import Task  # noqa: E402


def resident_mb() -> float:
    """This process's resident memory now [MB]."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 2**20


def run_all(executor, tasks: list[Task]) -> None:
    pending = {executor.submit(task) for task in tasks}
    while pending:
        for future in executor.wait(pending):
            pending.discard(future)
            if future.result()["fell"]:
                raise SystemExit(f"run {future.result()['key']} fell: the benchmark needs "
                                 "runs that stand")
    executor.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=60)
    parser.add_argument("--duration", type=float, default=0.05)
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    scenario = str(ROOT / "scenarios" / "stand.yaml")
    tasks = [Task(f"run{i}", {}, scenario, f"{{duration: {args.duration:g}}}", f"run {i}")
             for i in range(args.runs)]
    start = time.perf_counter()
    run_all(PoolExecutor(args.jobs), tasks)
    worker_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(f"{args.runs} runs of {args.duration:g} s, {args.jobs} workers: largest worker's "
          f"peak {worker_mb:.0f} MB ({time.perf_counter() - start:.1f} s wall)")
    before = resident_mb()
    start = time.perf_counter()
    run_all(SerialExecutor(), tasks)
    after = resident_mb()
    print(f"the same runs in this process (--jobs 1): {before:.0f} MB before, {after:.0f} MB "
          f"after, {(after - before) / args.runs:.1f} MB a run "
          f"({time.perf_counter() - start:.1f} s wall)")


if __name__ == "__main__":
    main()
