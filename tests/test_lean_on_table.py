"""scenarios/lean_on_table.yaml: the shipped humanoid stands with its right
hand on a table in front of it carrying 20 % of the weight. Shortened to 5 s
(the force figures from 2 s on, as the scenario's report.settle_time): the
full 10 s run measured the hand's mean normal force 2.2 % below its share,
its rms error 0.45 % of the weight, and feet and hand summing to the weight
within 4e-6 (docs/allocation.md, "Leaning on a table")."""

from __future__ import annotations

import json

import pytest

from hyon.cli import main
from tests.conftest import SCENARIOS
from tests.hand_share import check_hand_share

SHARE = 0.2


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> dict:
    path = tmp_path_factory.mktemp("lean") / "r.json"
    assert main(["run", str(SCENARIOS / "lean_on_table.yaml"), "--quiet", "--report", str(path),
                 "--scenario-text", "{duration: 5.0}"]) == 0
    return json.loads(path.read_text())


def test_it_stands_with_the_hand_on_the_table(report):
    assert not report["fell"]
    assert report["min_com_height_m"] > 0.85
    # About the feet's centre (the hand is 0.43 m ahead): the initial 10 mm
    # offset of the reaching arm's CoM settles to a few millimetres.
    assert report["final_com_horizontal_error_m"] < 0.005
    assert set(report["contact_bodies"]) == {"left_foot", "right_foot"}
    assert all(b["max_lift_m"] < 1e-3 for b in report["contact_bodies"].values())
    assert all(n == 0 for n in report["faults"]["stage_fault_samples"].values())


def test_the_hand_carries_its_share(report):
    # Measured 2.2 % low (10 s and 5 s alike): within 5 %, asserted at 3.5 %;
    # the rms error 0.45 % of the weight measured, asserted below 1 % (the
    # target is 2 %); feet and hand the weight within 4e-6 (10 s), 1e-6 (5 s)
    # measured, asserted within 0.1 % (target 0.5 %).
    check_hand_share(report, "right_hand", SHARE, within=0.035, rms_of_weight=0.01)
