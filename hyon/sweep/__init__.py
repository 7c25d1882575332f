"""Sweeps: a grid of scenario overrides run as independent simulations.

- ``spec``: the sweep spec's schema and the runs it describes;
- ``expressions``: the ``derived`` values' arithmetic;
- ``validation``: loading a spec and checking it before anything runs;
- ``executors``: one run, and the serial, process-pool and Dask executors;
- ``table``: the results table, written after every finished run (resumable);
- ``search``: driving the grid and the bisections;
- ``cli``: ``hyon sweep``.
"""

from hyon.sweep.executors import (
    RESULT_FIELDS,
    DaskExecutor,
    PoolExecutor,
    SerialExecutor,
    make_executor,
    recovered,
    run_task,
)
from hyon.sweep.search import SweepOutcome, expected_runs, run_sweep
from hyon.sweep.spec import Sweep, SweepSpec, Task, describe, yaml_scalar
from hyon.sweep.table import TIMING_FIELDS, ResultsTable
from hyon.sweep.validation import load_sweep, load_task

__all__ = [
    "RESULT_FIELDS", "TIMING_FIELDS", "DaskExecutor", "PoolExecutor", "ResultsTable",
    "SerialExecutor", "Sweep", "SweepOutcome", "SweepSpec", "Task", "describe",
    "expected_runs", "load_sweep", "load_task", "make_executor", "recovered", "run_sweep",
    "run_task", "yaml_scalar",
]
