"""Shared fixtures: the shipped scenarios and a built station."""

from __future__ import annotations

import importlib.metadata
import json
import os
from pathlib import Path

import pytest
from hypothesis import settings
from pydrake.systems.framework import EventStatus

from hyon.cli import main
from hyon.measure.logs import RunLog, read_log
from hyon.scenario.loading import load_scenario
from hyon.sim.build import make_assembly

# On CI the property tests draw the same examples every run, so a result
# never depends on the draw; locally each run explores new ones.
settings.register_profile("ci", derandomize=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"


def installed(distribution: str) -> bool:
    """Whether a Python distribution is installed."""
    try:
        importlib.metadata.distribution(distribution)
    except importlib.metadata.PackageNotFoundError:
        return False
    return True


# The third-party robots come from the robots extra (example-robot-data).
NEEDS_ROBOTS = pytest.mark.skipif(not installed("example-robot-data"),
                                  reason="example-robot-data is not installed (pip install "
                                  "'hyon[robots]' or scripts/setup.sh --test)")


def run_logged(folder: Path, name: str, text: str = "{}") -> tuple[dict, RunLog]:
    """``hyon run`` of ``scenarios/name`` with ``--report`` and ``--log`` into
    ``folder``: the report and the log."""
    report, log = folder / "r.json", folder / "r.npz"
    assert main(["run", str(SCENARIOS / name), "--quiet", "--report", str(report),
                 "--log", str(log), "--scenario-text", text]) == 0
    return json.loads(report.read_text()), read_log(log)


def scenario(name: str, text: str = "{}"):
    return load_scenario(SCENARIOS / name, text)


@pytest.fixture(scope="session")
def stand_station():
    """The stand scenario's diagram and a default (standing) context."""
    station = make_assembly(scenario("stand.yaml"), SCENARIOS, "stand.yaml")
    return station


@pytest.fixture
def notes():
    """The model loader's one-line notes printed while the test runs."""
    from tests.robot_models import collected_notes

    with collected_notes() as messages:
        yield messages


def fixed(system, **inputs):
    """A default Context of ``system`` with its input ports fixed by name."""
    context = system.CreateDefaultContext()
    for name, value in inputs.items():
        system.GetInputPort(name).FixValue(context, value)
    return context


def out(system, context, name):
    """The output port ``name`` of ``system``, evaluated."""
    return system.GetOutputPort(name).Eval(context)


def noting_stops(simulator) -> list[float]:
    """The times ``simulator`` stops at from now on (its monitor notes each)."""
    stops: list[float] = []

    def note_stop(root_context) -> EventStatus:
        stops.append(root_context.get_time())
        return EventStatus.Succeeded()

    simulator.set_monitor(note_stop)
    return stops
