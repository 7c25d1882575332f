"""Romeo and the Unitree G1 exactly as example-robot-data installs them:
the shipped scenarios stand and recover a push of half the capture-point
bound, ``hyon robot`` summarises both, and its starter scenarios stand."""

from __future__ import annotations

import math
import re

import pytest
import yaml

from hyon.cli import main
from hyon.commands.recovery_map import standing_geometry
from hyon.scenario.errors import ScenarioError
from hyon.scenario.loading import load_scenario
from hyon.sim.run import run
from tests.conftest import NEEDS_ROBOTS, SCENARIOS

pytestmark = NEEDS_ROBOTS

ROBOTS = SCENARIOS / "robots"
SHARE = "dist://example-robot-data/cmeel.prefix/share/example-robot-data/robots"
MODELS = {"g1": f"{SHARE}/g1_description/urdf/g1_29dof_rev_1_0.urdf",
          "romeo": f"{SHARE}/romeo_description/urdf/romeo.urdf"}
GRAVITY = 9.81


def run_file(path, text: str = "{}") -> dict:
    scenario = load_scenario(path, text)
    return run(scenario=scenario, base_dir=path.parent, where=str(path), progress=False).report


def assert_stands(report: dict, seconds: float, max_com_error: float = 0.01) -> None:
    """Standing: no fall, the CoM within ``max_com_error`` of its target
    throughout, each foot's mean vertical force within 2 % of its desired
    value, and the desired forces carrying the robot's weight."""
    assert not report["fell"], report["fall_reason"]
    assert report["sim_time_s"] == pytest.approx(seconds)
    assert report["max_com_horizontal_error_m"] < max_com_error
    feet = report["foot_force_z"]
    assert len(feet) == 2
    for foot, f in feet.items():
        assert abs(f["mean_measured_N"] - f["mean_desired_N"]) <= 0.02 * f["mean_desired_N"], foot
    weight = report["mass_kg"] * GRAVITY
    assert sum(f["mean_desired_N"] for f in feet.values()) == pytest.approx(weight, rel=0.02)


@pytest.mark.parametrize("robot", ["g1", "romeo"])
def test_shipped_robot_stands_5_s(robot):
    report = run_file(ROBOTS / f"{robot}.yaml")
    assert_stands(report, 5.0)


@pytest.mark.parametrize("side", [1.0, -1.0], ids=["as_shipped", "mirrored"])
@pytest.mark.parametrize("robot", ["g1", "romeo"])
def test_shipped_robot_recovers_half_its_capture_point_bound(robot, side):
    path = ROBOTS / f"{robot}_push.yaml"
    scenario = load_scenario(path)
    (push,) = scenario.pushes
    assert push.duration == pytest.approx(0.1)
    assert push.force[0] == 0.0 and push.force[2] == 0.0  # sideways
    force_y = side * push.force[1]
    geometry = standing_geometry(scenario, path.parent, str(path))
    impulse = abs(force_y) * push.duration
    assert impulse >= 0.5 * geometry.bound(90.0 if force_y > 0 else -90.0)
    # 2 s: the push ends at 0.6 s and the CoM settles within 0.6 s of it.
    pushes = [{"body": push.body, "p_BQ": push.p_BQ, "force": [0.0, force_y, 0.0],
               "start": push.start, "duration": push.duration}]
    report = run_file(path, yaml.safe_dump({"duration": 2.0, "pushes": pushes}))
    assert not report["fell"], report["fall_reason"]
    (result,) = report["pushes"]
    assert result["applied"] and result["force_N"][1] == force_y
    assert result["peak_com_deviation_m"] > 0.01  # it was a real push
    assert result["settling_time_s"] is not None
    assert report["final_com_horizontal_error_m"] < scenario.report.settle_tolerance


def robot_command(capsys, *argv) -> tuple[int, str, str]:
    code = main(["robot", *argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_hyon_robot_summarises_the_g1(capsys):
    code, out, _ = robot_command(capsys, MODELS["g1"])
    assert code == 0
    mass = float(re.search(r"^mass: ([\d.]+) kg", out, re.M).group(1))
    scenario = load_scenario(ROBOTS / "g1.yaml")
    geometry = standing_geometry(scenario, ROBOTS, "g1.yaml")
    assert mass == pytest.approx(geometry.mass, abs=0.01)
    assert "floating base candidates (free root bodies): pelvis" in out
    assert "package example-robot-data:" in out
    assert re.search(r"^  left_knee_joint +revolute +-0\.087 +2\.880 +139$", out, re.M)
    assert "joints: 29 with one degree of freedom" in out
    assert re.search(r"^left_foot: left_ankle_roll_link, sole points \[0\.1200, 0\.0300, "
                     r"-0\.0350\]", out, re.M)
    assert "right_foot: right_ankle_roll_link" in out
    offset = re.search(r"CoM offset from the feet's centre \[(\S+), (\S+)\] mm", out)
    assert math.hypot(float(offset.group(1)), float(offset.group(2))) < 1.0
    shares = re.search(r"^static torques standing .*: (\w+) ([\d.]+)/([\d.]+) N m", out, re.M)
    assert 0.0 < float(shares.group(2)) < float(shares.group(3))  # within its limit
    assert "needs 1.2 x" not in out


def test_hyon_robot_summarises_romeo(capsys):
    code, out, _ = robot_command(capsys, MODELS["romeo"])
    assert code == 0
    assert re.search(r"^mass: 40\.53 kg", out, re.M)
    assert "floating base candidates (free root bodies): base_link" in out
    assert re.search(r"^  LKneePitch +revolute +0\.000 +2\.007 +38\.17$", out, re.M)
    welds = re.search(r"^weld candidates \(hands, fingers, massless links\): (.*)$", out, re.M)
    assert set(welds.group(1).split(", ")) >= {"LHand", "RHand", "LThumb3", "RFinger33"}
    assert len(welds.group(1).split(", ")) == 24
    for body in ("l_sole", "r_sole"):
        assert f"{body} has no box or sphere collision geometry" in out


def test_g1_starter_scenario_stands_5_s(tmp_path, capsys):
    starter = tmp_path / "g1_starter.yaml"
    code, out, _ = robot_command(capsys, MODELS["g1"], "-o", str(starter))
    assert code == 0 and f"wrote {starter}" in out
    text = starter.read_text()
    assert not re.search(r'"/|site-packages', text)  # no machine path
    assert_stands(run_file(starter), 5.0)


def test_romeo_starter_asks_for_its_foot_points_then_stands_5_s(tmp_path, capsys):
    starter = tmp_path / "romeo_starter.yaml"
    code, out, _ = robot_command(capsys, MODELS["romeo"], "-o", str(starter))
    assert code == 0
    for body in ("l_sole", "r_sole"):
        assert re.search(rf"add the sole's corner points of {body}", out)
    with pytest.raises(ScenarioError, match="l_sole"):
        run_file(starter)
    # The points a user reads off the sole mesh, as in the shipped scenario.
    data = yaml.safe_load(starter.read_text())
    shipped = {c["body"]: c["points"]
               for c in yaml.safe_load((ROBOTS / "romeo.yaml").read_text())["robot"]["contacts"]}
    for contact in data["robot"]["contacts"]:
        contact["points"] = shipped[contact["body"]]
    starter.write_text(yaml.safe_dump(data))
    # The posture was found for the sole bodies' origins; hyon robot on the
    # scenario measures its offset from the points' centre and, with -o,
    # writes the starter again with a posture for the points.
    code, out, _ = robot_command(capsys, str(starter))
    offset = re.search(r"the scenario's initial_posture: CoM offset from the feet's centre "
                       r"\[(\S+), (\S+)\] mm", out)
    assert math.hypot(float(offset.group(1)), float(offset.group(2))) > 10.0
    code, out, _ = robot_command(capsys, str(starter), "-o", str(starter), "--force")
    assert code == 0 and "add the sole's corner points" not in out
    assert_stands(run_file(starter), 5.0)


def test_starter_output_rules(tmp_path, capsys):
    existing = tmp_path / "taken.yaml"
    existing.write_text("kept\n")
    code, _, err = robot_command(capsys, MODELS["g1"], "-o", str(existing))
    assert code == 2 and "--force" in err and len(err.strip().splitlines()) == 1
    assert existing.read_text() == "kept\n"
    code, _, err = robot_command(capsys, MODELS["g1"], "-o", str(tmp_path))
    assert code == 2 and "is a folder" in err
    # The folder is checked before the model is read: a missing model is not reported.
    code, _, err = robot_command(capsys, "missing.urdf", "-o", str(tmp_path / "no" / "s.yaml"))
    assert code == 2 and "the folder does not exist" in err
    code, out, _ = robot_command(capsys, MODELS["g1"], "-o", str(existing), "--force")
    assert code == 0 and existing.read_text().startswith("# Starter scenario")
    assert [p.name for p in tmp_path.iterdir()] == ["taken.yaml"]  # no temporary left


def test_hyon_robot_bad_model_is_one_line(tmp_path, capsys):
    code, _, err = robot_command(capsys, str(tmp_path / "missing.urdf"))
    assert code == 2 and len(err.strip().splitlines()) == 1 and "missing.urdf" in err
    code, _, err = robot_command(capsys, "dist://no-such-distribution/robot.urdf")
    assert code == 2 and "no-such-distribution" in err and "not installed" in err
