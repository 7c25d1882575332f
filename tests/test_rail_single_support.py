"""scenarios/rail_single_support.yaml: the shipped humanoid lifts its left
foot and stands on its right foot and its right hand on a rail at its right,
the CoM 2 cm outside the stance foot's polygon, toward the rail. Shortened
to 6 s (the left foot is up from 2 s): the full 10 s run measured the CoM
20.9 mm outside the foot over its last 3 s, the hand's force 1.4 % below its
share and the forces summing to the weight within 3e-5 (docs/contacts.md)."""

from __future__ import annotations

import numpy as np
import pytest

from hyon.measure.logs import RunLog
from tests.conftest import run_logged
from tests.hand_share import check_hand_share

SHARE = 0.1
OUTSIDE = 0.02  # the CoM target's distance outside the stance foot [m]


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> tuple[dict, RunLog]:
    return run_logged(tmp_path_factory.mktemp("rail"), "rail_single_support.yaml",
                      "{duration: 6.0}")


def _points(log: RunLog, axis: str, body: str) -> np.ndarray:
    return np.array([log[k] for k in log.columns if k.startswith(f"point_{axis}.{body}.")])


def test_it_stands_on_one_foot_and_the_hand(run):
    report, log = run
    assert not report["fell"]
    assert report["min_com_height_m"] > 0.8
    assert all(n == 0 for n in report["faults"]["stage_fault_samples"].values())
    assert report["contact_bodies"]["right_foot"]["max_lift_m"] < 1e-3
    last = log.t >= log.t[-1] - 3.0
    # The left foot up (its points measured 5.5 to 6.2 cm up).
    assert _points(log, "z", "left_foot")[:, last].min() > 0.03
    assert report["foot_force_z"]["left_foot"]["mean_measured_N"] < 1.0


def test_the_com_is_outside_the_stance_foot_toward_the_rail(run):
    _, log = run
    last = log.t >= log.t[-1] - 3.0
    edge = _points(log, "y", "right_foot").min(axis=0)  # the outer edge, the rail's side
    outside = edge[last] - log["com_y"][last]
    # Measured 20.9 mm (std 0.04 mm): within 5 mm, a quarter of the lean past
    # the edge and half the clamp's margin.
    assert abs(outside.mean() - OUTSIDE) < 0.005
    assert outside.min() > 0.01


def test_the_hand_carries_its_share_and_the_forces_the_weight(run):
    report, _ = run
    # Measured 1.4 % below: asserted within 5 %.
    check_hand_share(report, "right_hand", SHARE, within=0.05)
