"""scenarios/wall_brace.yaml: the shipped humanoid, its left hand braced on
a wall at its left, pushed at the pelvis toward the wall. With the hand's
contact on it is upright 2 s after the push (base tilt, CoM back within the
report's settling tolerance) and the hand takes part of the push against
the wall, its measured push along the wall's normal tracking the
allocator's; with the contact off (the same scene and posture, the hand
resting on the wall, left out of the active contacts) the same push
topples it. The bisected limits, 3 s runs: docs/contacts.md, "Bracing on a
wall"."""

from __future__ import annotations

import numpy as np
import pytest

from hyon.commands.recovery_map import standing_geometry
from tests.conftest import SCENARIOS, run_logged, scenario

HAND_OFF = ("{controller: {support_schedule: [{start: 0.0, "
            "active_contacts: [left_foot, right_foot]}]}}")
PUSH_END = 0.6  # the scenario's push: 0.5 s to 0.6 s
UPRIGHT_AFTER = 2.0  # [s] after the push
MAX_TILT = 0.1  # [rad]


@pytest.fixture(scope="module")
def hand_on(tmp_path_factory):
    return run_logged(tmp_path_factory.mktemp("on"), "wall_brace.yaml")


@pytest.fixture(scope="module")
def hand_off(tmp_path_factory):
    return run_logged(tmp_path_factory.mktemp("off"), "wall_brace.yaml", HAND_OFF)


def test_with_the_hand_on_the_wall_it_is_upright_two_seconds_after_the_push(hand_on):
    report, log = hand_on
    assert not report["fell"]
    push = report["pushes"][0]
    assert push["applied"] and push["end_s"] == pytest.approx(PUSH_END)
    later = log.t >= PUSH_END + UPRIGHT_AFTER
    assert later.any()
    tilt = np.hypot(log["base_roll"][later], log["base_pitch"][later])
    assert tilt.max() < MAX_TILT
    # The CoM has settled within the report's tolerance by then, and stays.
    assert push["settling_time_s"] is not None
    assert push["settling_time_s"] <= UPRIGHT_AFTER
    error = np.hypot(log["com_x"] - log["support_center_x"], log["com_y"] - log["support_center_y"])
    assert error[later].max() < 0.005  # report.settle_tolerance


def test_the_hand_pushes_on_the_wall_along_its_normal(hand_on):
    _, log = hand_on
    measured, desired = log["fz_measured.left_hand"], log["fz_desired.left_hand"]
    # Standing before the push the hand barely touches (its share is free:
    # 2.3 N desired, 2.1 N measured).
    before = log.t < 0.5
    assert np.abs(desired[before]).max() < 20.0
    # From the push's start to 0.4 s after its end the allocator gives the
    # hand about 100 N against the wall (98 N mean: the horizontal force the
    # feet's CoP clamp leaves, most of it on the hand); the wall's measured
    # push along its normal is more, 158 N mean, as the body moves into the
    # arm (its posture springs and servos add to the commanded force).
    during = (log.t >= 0.5) & (log.t <= PUSH_END + 0.4)
    assert desired[during].mean() > 80.0
    assert measured[during].mean() > desired[during].mean()


def test_with_the_hand_contact_off_the_same_push_topples_it(hand_off):
    report, log = hand_off
    assert report["fell"]
    # The controller gave the hand nothing; the wall pushed it passively.
    assert np.abs(log["fz_desired.left_hand"]).max() == 0.0
    assert log["fz_measured.left_hand"].max() > 50.0


def test_the_recovery_maps_bound_is_the_clamps_region():
    """The capture-point bound of a scene with a hand on a wall takes the
    polygon the CoP clamp holds the CoP in: with the hand's contact off, the
    ground feet's; with it on, the static support region, which the wall's
    normal widens toward the wall and leaves as it was away from it. The
    height is the feet's either way, not the hand's points' (1.2 m up)."""
    off = standing_geometry(scenario("wall_brace.yaml", HAND_OFF), SCENARIOS, "wall_brace.yaml")
    on = standing_geometry(scenario("wall_brace.yaml"), SCENARIOS, "wall_brace.yaml")
    hull = np.array(off.hull)
    # The feet's outer corners (0.15 and -0.07 m from each ankle, 0.1 m
    # outboard of it); the stance is shifted 13 mm away from the wall.
    assert hull[:, 1].max() < 0.2 and hull[:, 1].min() > -0.2
    assert hull[:, 0].max() < 0.2
    toward, away = 90.0, 270.0  # +y: the wall
    assert on.edge_distance(toward) > 2.0 * off.edge_distance(toward)
    assert on.edge_distance(away) == pytest.approx(off.edge_distance(away), abs=1e-6)
    # The CoM above the feet's points (0.88 m in stand.yaml's posture).
    assert 0.85 < on.height < 0.9 and on.height == off.height
