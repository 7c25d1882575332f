"""The report with a hand on a scene face: the CoM error, the lift and tilt
figures and the feet's force tracking are the ground feet's; the face
contact's force is reported apart (``face_normal_force``); the checks before
a run count the feet alone."""

from __future__ import annotations

import json

import numpy as np

from hyon.cli import main
from hyon.model.checks.standing import static_torques
from tests.conftest import SCENARIOS, scenario
from tests.test_contact_faces import STAND, X_WH, hand_on_box, stand_plant  # noqa: F401


def test_a_hand_on_a_box_is_measured_apart_from_the_feet(X_WH, tmp_path):  # noqa: F811, N803
    text = json.loads(hand_on_box(X_WH, tilted=False))
    text["duration"] = 1.0
    report = tmp_path / "r.json"
    assert main(["run", str(SCENARIOS / STAND), "--quiet", "--report", str(report),
                 "--scenario-text", json.dumps(text)]) == 0
    r = json.loads(report.read_text())
    # About the feet's centre the CoM stands within a millimetre (about all
    # points, the hand's included, it would be ~0.1 m off).
    assert r["max_com_horizontal_error_m"] < 1e-3
    assert set(r["contact_bodies"]) == {"left_foot", "right_foot"}
    assert set(r["foot_force_z"]) == {"left_foot", "right_foot"}
    assert set(r["foot_force_rms_error_of_weight"]) == {"left_foot", "right_foot"}
    hand = r["face_normal_force"]["right_hand"]
    assert hand["mean_desired_N"] > 50.0
    assert abs(hand["mean_measured_N"] - hand["mean_desired_N"]) < 0.05 * hand["mean_desired_N"]


def test_the_standing_checks_count_the_feet_alone(X_WH):  # noqa: F811, N803
    sc = scenario(STAND, hand_on_box(X_WH, tilted=False))
    plant, robot = stand_plant(sc)
    assert robot.on_face == (False, False, True)
    assert [c.body for c in robot.ground_sets] == ["l_foot", "r_foot"]
    feet_plant, feet = stand_plant(scenario(STAND))
    # The static torques are those of the feet alone, as without the hand.
    np.testing.assert_allclose(
        static_torques(plant, plant.CreateDefaultContext(), robot.instance, robot.ground_sets,
                       robot.joint_names, sc.controller),
        static_torques(feet_plant, feet_plant.CreateDefaultContext(), feet.instance,
                       feet.contact_sets, feet.joint_names, sc.controller), atol=1e-9)
