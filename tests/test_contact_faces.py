"""Contacts on a scene face (``robot.contacts[i].face``): the keys' errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import MultibodyPlant

from hyon.cli import main
from hyon.model.loader import add_robot, finalize_robot
from tests.conftest import SCENARIOS, scenario

STAND = "stand.yaml"
RADIUS = 0.005  # the contact spheres', stand.yaml's default
# The right hand's box (0.08 x 0.03 x 0.16 m, hanging below its frame): the
# corners of its lower face.
CORNERS = np.array([[x, y, -0.16] for x in (-0.04, 0.04) for y in (-0.015, 0.015)])
BOX_SIZE = np.array([0.2, 0.1, 0.3])
FEET = yaml.safe_load((SCENARIOS / STAND).read_text())["robot"]["contacts"]


def stand_plant(sc, where: str = STAND):
    plant = MultibodyPlant(0.0)
    instance = add_robot(plant, sc.robot, SCENARIOS, where)
    plant.Finalize()
    return plant, finalize_robot(plant, sc.robot, instance, where, sc.controller)


@pytest.fixture(scope="module")
def X_WH() -> RigidTransform:  # noqa: N802 (monogram notation)
    """The right hand's pose in stand.yaml's initial posture."""
    plant, _ = stand_plant(scenario(STAND))
    return plant.GetBodyByName("r_hand").EvalPoseInWorld(plant.CreateDefaultContext())


def hand_on_box(X_WH: RigidTransform, tilted: bool, face: dict | None = None) -> str:
    """stand.yaml's feet and the right hand on the +z face of a box whose top
    is at the hand's height: level, under the corners' lowest point (the
    hand's points then level with it, below the tilted hand by up to 3 cm),
    or turned with the hand, its four corners on the face."""
    if tilted:
        p_BS = CORNERS
        center = X_WH.multiply(np.array([0.0, 0.0, -0.16 - RADIUS - BOX_SIZE[2] / 2]))
        rpy = RollPitchYaw(X_WH.rotation()).vector()
    else:
        p_W = X_WH.multiply(CORNERS.T).T
        p_W[:, 2] = p_W[:, 2].min()
        p_BS = X_WH.inverse().multiply(p_W.T).T
        center = p_W.mean(axis=0) - [0.0, 0.0, RADIUS + BOX_SIZE[2] / 2]
        rpy = np.zeros(3)
    hand = {"name": "right_hand", "body": "r_hand",
            "points": [{"p_BS": p.tolist()} for p in p_BS],
            "face": {"box": "rest", "side": "+z", **(face or {})}}
    return json.dumps({"robot": {"contacts": [*FEET, hand]},
                       "scene": {"boxes": [{"name": "rest", "size": BOX_SIZE.tolist(),
                                            "center": center.tolist(), "rpy": rpy.tolist()}]}})


@pytest.mark.parametrize("change, words", [
    ({"box": "desk"}, "key 'robot.contacts[2].face.box': unknown box 'desk': the name of a "
                      "scene.boxes entry; valid choices: rest"),
    ({"box": ""}, "key 'robot.contacts[2].face.box': is required"),
    ({"side": "+w"}, "key 'robot.contacts[2].face.side' is '+w'; valid choices: "
                     "+x, +y, +z, -x, -y, -z"),
    ({"friction": -0.1}, "key 'robot.contacts[2].face.friction' must be >= 0"),
    ({"corner": 1}, "unknown key 'robot.contacts[2].face.corner'"),
    ("{controller: {allocation: pseudo_inverse}}",
     "key 'controller.allocation': is 'pseudo_inverse', the paper's rule for feet on the "
     "ground, but robot.contacts[2] ('right_hand') presses on a scene face; valid choices "
     "with a face: feasible"),
    ("{controller: {stepping: {enabled: true}}}", "key 'controller.stepping.enabled'"),
])
def test_bad_faces_are_one_line(X_WH, tmp_path, capsys, change, words):
    text = hand_on_box(X_WH, tilted=False)
    if isinstance(change, dict):
        data = json.loads(text)
        data["robot"]["contacts"][2]["face"].update(change)
        text = json.dumps(data)
    else:
        data = {**json.loads(text), **yaml.safe_load(change)}
        text = json.dumps(data)
    report = tmp_path / "r.json"
    code = main(["run", str(SCENARIOS / STAND), "--quiet", "--report", str(report),
                 "--scenario-text", text])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("hyon: error: "), err
    assert words in err[0], err[0]
    assert not report.exists()
