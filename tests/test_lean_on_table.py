"""scenarios/lean_on_table.yaml: the shipped humanoid bows with its right
hand on a table 0.65 m in front of its feet carrying 20 % of the weight.
Shortened to 5 s (the force figures from 2 s on, as the scenario's
report.settle_time): the full 10 s run measured the hand's mean normal force
0.11 % below its share, its rms error 0.03 % of the weight, and feet and hand
summing to the weight within 1.3e-5 (docs/allocation.md, "Leaning on a
table")."""

from __future__ import annotations

import json

import pytest
import yaml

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
    # The bow's CoM starts 0.835 m up (measured min 0.833 m at 10 s).
    assert report["min_com_height_m"] > 0.8
    # About the feet's centre: the CoM is held at the balancer's target, the
    # posture's own CoM 84.1 mm in front of it (measured 84.0 mm at 10 s).
    offset = yaml.safe_load((SCENARIOS / "lean_on_table.yaml").read_text())[
        "controller"]["balancer"]["target_offset"][0]
    assert abs(report["final_com_horizontal_error_m"] - offset) < 0.005
    assert set(report["contact_bodies"]) == {"left_foot", "right_foot"}
    assert all(b["max_lift_m"] < 1e-3 for b in report["contact_bodies"].values())
    assert all(n == 0 for n in report["faults"]["stage_fault_samples"].values())


def test_the_hand_carries_its_share(report):
    # Measured 0.11 % low (10 s): within 5 %, asserted at 3.5 %; the rms
    # error 0.03 % of the weight measured, asserted below 1 % (the target is
    # 2 %); feet and hand the weight within 1.3e-5 (10 s) measured, asserted
    # within 0.1 % (target 0.5 %).
    check_hand_share(report, "right_hand", SHARE, within=0.035, rms_of_weight=0.01)
