"""Humanoids example-robot-data installs, beyond the two shipped scenarios,
loaded unmodified: what each needs from the loader (skipped without the
robots extra)."""

from __future__ import annotations

import pytest
import yaml

from hyon.scenario.errors import ScenarioError
from hyon.scenario.loading import load_scenario
from hyon.sim.run import run
from tests.conftest import NEEDS_ROBOTS
from tests.robot_models import build, collected_notes

pytestmark = NEEDS_ROBOTS

ROBOTS = "dist://example-robot-data/cmeel.prefix/share/example-robot-data/robots"
BENT_TALOS = {f"leg_{side}_{joint}_joint": angle for side in ("left", "right")
              for joint, angle in ((3, -0.3), (4, 0.6), (5, -0.3))}


def scenario_file(tmp_path, model: str, base: str, feet: list[dict], **robot) -> str:
    data = {"duration": 0.5, "robot": {"model": f"{ROBOTS}/{model}", "floating_base": base,
                                       "contacts": feet, **robot}}
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


def test_talos_loads_as_shipped_and_stands(tmp_path):
    """package:/// URIs, a material defined twice, mimics on fixed joints,
    transmissions for some joints only, box soles."""
    posture = {**BENT_TALOS, "arm_left_2_joint": 0.2, "arm_right_2_joint": -0.2,
               "arm_left_4_joint": -0.3, "arm_right_4_joint": -0.3}
    path = scenario_file(tmp_path, "talos_data/robots/talos_full_v2_box.urdf", "base_link",
                         [{"name": "left_foot", "body": "leg_left_6_link"},
                          {"name": "right_foot", "body": "leg_right_6_link"}],
                         welds=["gripper_*"], initial_posture=posture)
    with collected_notes() as notes:
        scenario = load_scenario(path)
        report = run(scenario=scenario, base_dir=tmp_path, where=path, progress=False).report
    text = " | ".join(notes)
    assert "filled the empty host of 93 package:/// URIs" in text
    assert "renamed 1 visual materials" in text
    assert "added actuators to 8 joints" in text  # those of no SimpleTransmission
    assert not report["fell"]
    assert report["max_com_horizontal_error_m"] < 0.01
    for foot in report["foot_force_z"].values():
        assert abs(foot["mean_measured_N"] - foot["mean_desired_N"]) \
            < 0.02 * foot["mean_desired_N"]


def test_icub_needs_its_elbows_within_their_range(tmp_path):
    corners = [{"p_BS": [x, y, 0.0]} for x in (0.08, -0.04) for y in (0.03, -0.03)]
    path = scenario_file(tmp_path, "icub_description/robots/icub.urdf", "base_link",
                         [{"body": "l_sole", "points": corners},
                          {"body": "r_sole", "points": corners}])
    with pytest.raises(ScenarioError, match=r"initial_posture.l_elbow': 0 rad \(not given, "
                       r"so 0\) is outside the joint's limits \[0.0959931, 1.85005\]"):
        build(path)
    station = build(path, "{robot: {initial_posture: {l_elbow: 0.3, r_elbow: 0.3}}}")
    assert len(station.robot.joint_names) == 32  # none declared by the model


def test_a_mesh_sole_asks_for_its_points(tmp_path):
    path = scenario_file(tmp_path, "romeo_description/urdf/romeo.urdf", "base_link",
                         [{"body": "l_ankle"}, {"body": "r_ankle"}])
    with pytest.raises(ScenarioError, match=r"contacts\[0\].points': body 'l_ankle' has no box "
                       r"or sphere collision geometry"):
        build(path)
