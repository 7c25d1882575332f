"""Checking a sweep's runs against the robot model before the first one starts.

A scenario's robot-dependent checks (the names of bodies, joints and
contacts, the standing posture's joint limits and torques, ...) are made as
its run is built (``hyon.sim.run.build_run``), not as it is loaded: a bad value
would otherwise stop the sweep only when its run starts, after the runs
before it have simulated. Every distinct model configuration is built once,
simulating nothing: runs whose override layers differ only in keys that no
check made while building reads (``SIMULATION_ONLY``) share one build, so a
sweep over push forces or gains over one model builds it once.
"""

from __future__ import annotations

import json
from pathlib import Path

import yaml

from hyon.scenario.errors import ScenarioError
from hyon.sweep.spec import Sweep, Task
from hyon.sweep.validation import naming, read_task

# Keys only the simulation reads (dotted, ``[]``: every item of a list): no
# check made while building a run reads them.
SIMULATION_ONLY = (
    "duration", "random_seed", "report", "ground.friction",
    "pushes[].force", "pushes[].start", "pushes[].duration",
    "controller.balancer", "controller.state_noise",
    "controller.torque_servo.bandwidth_hz", "controller.torque_servo.delay_ticks",
    "controller.torque_servo.sensor_noise",
)
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # the overrides are safe_dump'ed


def _drop(data, parts: list[str]) -> None:
    head, rest = parts[0], parts[1:]
    if not isinstance(data, dict):
        return
    if head.endswith("[]"):
        items = data.get(head[:-2])
        for item in items if isinstance(items, list) else []:
            _drop(item, rest)
    elif head in data:
        if rest:
            _drop(data[head], rest)
        else:
            del data[head]


def _pruned(data):
    """Without the empty mappings the drops left: a layer's empty mapping
    changes nothing (a list keeps its items: its length is a value)."""
    if isinstance(data, dict):
        kept = {k: _pruned(v) for k, v in data.items()}
        return {k: v for k, v in kept.items() if v != {}}
    if isinstance(data, list):
        return [_pruned(v) for v in data]
    return data


def configuration(task: Task) -> str:
    """What of the run's override layer the checks made while building it
    can read, as canonical text (equal for runs that build alike)."""
    data = yaml.load(task.overrides, Loader=_LOADER) or {}
    for key in SIMULATION_ONLY:
        _drop(data, key.split("."))
    return json.dumps(_pruned(data), sort_keys=True, default=repr)


def model_runs(sweep: Sweep) -> list[Task]:
    """The first run (in the order the sweep starts them) of every distinct
    model configuration: every grid point, for a search at ``hi`` and ``lo``
    (a bisection's other probes lie between)."""
    s = sweep.spec.search
    first: dict[str, Task] = {}
    for point in sweep.grid():
        for values in ([{**point, s.name: s.hi}, {**point, s.name: s.lo}] if s else [point]):
            task = sweep.task(values)
            first.setdefault(configuration(task), task)
    return list(first.values())


def check_models(sweep: Sweep) -> int:
    """Builds every distinct model configuration's first run as the run
    would be built, simulating nothing; a bad one raises the ScenarioError
    its run would (naming the run). Returns the number built."""
    from hyon.sim.run import build_run  # the simulation stack, once the spec is sound

    runs = model_runs(sweep)
    for task in runs:
        loaded = read_task(task)
        with naming(task):
            try:
                build_run(scenario=loaded.scenario, base_dir=Path(task.scenario).parent,
                          where=loaded.where)
            except ScenarioError:
                raise
            except Exception:  # noqa: BLE001 - the run records Drake's failure as a fallen row
                pass
    return len(runs)
