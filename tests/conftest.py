"""Shared fixtures: the shipped scenarios and a built station."""

from __future__ import annotations

from pathlib import Path

import pytest

from hyon.loading import load_scenario
from hyon.station import make_station

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"


def scenario(name: str, text: str = "{}"):
    return load_scenario(SCENARIOS / name, text)


@pytest.fixture(scope="session")
def stand_station():
    """The stand scenario's diagram and a default (standing) context."""
    station = make_station(scenario("stand.yaml"), SCENARIOS, "stand.yaml")
    return station
