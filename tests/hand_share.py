"""Checks shared by the scenarios with a hand on a level table top: the
hand carries its share of the weight, and with the feet it holds the weight."""

from __future__ import annotations

import pytest


def check_hand_share(report: dict, hand: str, share: float, within: float,
                     rms_of_weight: float | None = None) -> None:
    """The hand's desired normal force is ``share`` of the weight (the load
    share, to rounding); its measured mean within ``within`` of that
    (relative); its rms error under ``rms_of_weight`` of the weight (when
    given); and the feet's and the hand's mean forces sum to the weight
    within 0.1 % (a level top: the hand's normal force is vertical)."""
    weight = report["mass_kg"] * 9.81
    force = report["face_normal_force"][hand]
    assert force["mean_desired_N"] == pytest.approx(share * weight, rel=1e-9)
    assert abs(force["mean_measured_N"] / (share * weight) - 1.0) < within
    if rms_of_weight is not None:
        assert force["rms_error_N"] < rms_of_weight * weight
    total = force["mean_measured_N"] + sum(f["mean_measured_N"]
                                           for f in report["foot_force_z"].values())
    assert total == pytest.approx(weight, rel=1e-3)
