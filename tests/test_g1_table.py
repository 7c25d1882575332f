"""scenarios/robots/g1_table.yaml: the Unitree G1 stands 10 s with its right
hand on a table in front of it carrying 10 % of its weight. The full run
measured the hand's mean normal force 3.1 % below its share (31.7 N against
32.7 N), its rms error 1.05 N, the CoM within 0.6 mm of the feet's centre
(docs/contacts.md, "The G1 with a hand on a table")."""

from __future__ import annotations

import json

import pytest

from hyon.cli import main
from tests.conftest import NEEDS_ROBOTS, SCENARIOS
from tests.hand_share import check_hand_share

pytestmark = NEEDS_ROBOTS

SHARE = 0.1


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> dict:
    path = tmp_path_factory.mktemp("g1_table") / "r.json"
    assert main(["run", str(SCENARIOS / "robots" / "g1_table.yaml"), "--quiet",
                 "--report", str(path)]) == 0
    return json.loads(path.read_text())


def test_the_g1_stands_with_its_hand_on_the_table(report):
    assert not report["fell"]
    assert report["sim_time_s"] == pytest.approx(10.0)
    # Measured 0.58 mm at most: asserted below 2 mm (about the feet's centre).
    assert report["max_com_horizontal_error_m"] < 0.002
    assert set(report["contact_bodies"]) == {"left_foot", "right_foot"}
    assert all(b["max_lift_m"] < 1e-3 for b in report["contact_bodies"].values())
    assert all(n == 0 for n in report["faults"]["stage_fault_samples"].values())


def test_the_hand_carries_its_share(report):
    # The scenario's requirement: within 10 % of the share (3.1 % low
    # measured); the rms error 1.05 N measured, 0.32 % of the weight, asserted
    # below 1 %; feet and hand the weight within 4e-7 measured.
    check_hand_share(report, "right_hand", SHARE, within=0.10, rms_of_weight=0.01)
