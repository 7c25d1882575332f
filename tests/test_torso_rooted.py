"""A humanoid whose floating base is its torso, the waist joints running down
to a pelvis from which the legs branch: the shipped robot rooted at its
torso (``models/generate_humanoid.py --root torso``), and a small MJCF
humanoid of that layout written here (several joints in one body, motors
with gears). ``hyon robot`` finds both legs where they branch, and the
starters stand."""

from __future__ import annotations

import importlib.util
import json
import re
import sys

import numpy as np
import pytest
import yaml
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from hyon.cli import main
from tests.conftest import ROOT

SHIPPED = ROOT / "models" / "hyon_humanoid" / "hyon_humanoid.urdf"
GRAVITY = 9.81


def _generator():
    """models/generate_humanoid.py (the models folder is not a package)."""
    name = "hyon_models_generate_humanoid"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, ROOT / "models" /
                                                      "generate_humanoid.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module  # dataclasses look their module up while defining
        spec.loader.exec_module(module)
    return sys.modules[name]


@pytest.fixture
def torso_rooted(tmp_path):
    path = tmp_path / "torso_rooted.urdf"
    assert _generator().main(["--root", "torso", "--output", str(path)]) == 0
    return path


def robot_command(capsys, *argv) -> tuple[int, str]:
    code = main(["robot", *argv])
    return code, capsys.readouterr().out


def _plant(path) -> MultibodyPlant:
    plant = MultibodyPlant(0.0)
    Parser(plant).AddModels(str(path))
    plant.Finalize()
    return plant


def test_it_is_the_shipped_robot_rooted_at_its_torso(torso_rooted):
    shipped, rooted = _plant(SHIPPED), _plant(torso_rooted)
    assert rooted.GetBodyByName("torso").is_floating_base_body()
    assert rooted.GetJointByName("torso_rotation").child_body().name() == "pelvis"
    assert rooted.GetJointByName("l_hip_rotation").parent_body().name() == "pelvis"
    # The same joint angles and torso pose put every body in the same place.
    a, b = shipped.CreateDefaultContext(), rooted.CreateDefaultContext()
    rng = np.random.default_rng(0)
    names = [shipped.get_joint(j).name() for j in shipped.GetJointIndices()
             if shipped.get_joint(j).num_velocities() == 1]
    assert len(names) == 34
    for name in names:
        angle = rng.uniform(-0.4, 0.4)
        shipped.GetJointByName(name).set_angle(a, angle)
        rooted.GetJointByName(name).set_angle(b, angle)
    X_WT = RigidTransform(RollPitchYaw(0.1, -0.2, 0.3), [0.2, -0.1, 1.0])
    X_TP = shipped.GetBodyByName("torso").EvalPoseInWorld(a).inverse()  # pelvis at identity
    shipped.SetFreeBodyPose(a, shipped.GetBodyByName("pelvis"), X_WT.multiply(X_TP))
    rooted.SetFreeBodyPose(b, rooted.GetBodyByName("torso"), X_WT)
    for body in (shipped.get_body(i) for i in shipped.GetBodyIndices(
            shipped.GetModelInstanceByName("hyon_humanoid"))):
        np.testing.assert_allclose(
            body.EvalPoseInWorld(a).GetAsMatrix4(),
            rooted.GetBodyByName(body.name()).EvalPoseInWorld(b).GetAsMatrix4(), atol=1e-12)
        assert rooted.GetBodyByName(body.name()).default_mass() == body.default_mass()
    np.testing.assert_allclose(shipped.CalcCenterOfMassPositionInWorld(a),
                               rooted.CalcCenterOfMassPositionInWorld(b), atol=1e-12)


def test_a_joint_that_cannot_be_reversed_is_refused(tmp_path):
    # the knee turns about an axis that misses the thigh's frame origin
    with pytest.raises(SystemExit):
        _generator().main(["--root", "l_foot", "--output", str(tmp_path / "x.urdf")])
    assert not (tmp_path / "x.urdf").exists()


def _starter(capsys, model, output) -> tuple[str, dict]:
    code, out = robot_command(capsys, str(model), "-o", str(output))
    assert code == 0
    return out, yaml.safe_load(output.read_text())["robot"]


def test_the_survey_finds_both_legs_below_the_waist(torso_rooted, tmp_path, capsys):
    out, robot = _starter(capsys, torso_rooted, tmp_path / "s.yaml")
    assert "floating base candidates (free root bodies): torso" in out
    for side in ("l", "r"):
        assert (f"leg to {side}_foot: hip {side}_hip_flexion, knee {side}_knee, "
                f"ankle {side}_ankle_flexion") in out
    assert "standing posture: knees bent 0.30 rad" in out
    assert "needs 1.2 x" not in out
    assert robot["floating_base"] == "torso"
    assert [c["body"] for c in robot["contacts"]] == ["l_foot", "r_foot"]
    groups = robot["joint_groups"]
    assert groups["torso"]["joints"] == ["torso_rotation", "torso_adduction", "torso_flexion"]
    assert not any(n.startswith("torso") for n in groups["legs"]["joints"])
    assert len(groups["legs"]["joints"]) == 14
    # The same robot: the posture the shipped model's starter finds.
    _, shipped = _starter(capsys, SHIPPED, tmp_path / "shipped.yaml")
    assert robot["initial_posture"] == shipped["initial_posture"]
    assert robot["joint_groups"] == shipped["joint_groups"]


def test_a_massless_root_link_above_the_torso(torso_rooted, tmp_path, capsys):
    """The base a massless link welded to the torso: the legs still start at the pelvis."""
    text = torso_rooted.read_text()
    link = text.index("<link ")
    model = tmp_path / "massless_root.urdf"
    model.write_text(text[:link] + '<link name="base_link" />\n  <joint name="base_weld" '
                     'type="fixed"><parent link="base_link" /><child link="torso" />'
                     '<origin xyz="0 0 0.1" /></joint>\n  ' + text[link:])
    out, robot = _starter(capsys, model, tmp_path / "s.yaml")
    assert "floating base candidates (free root bodies): base_link" in out
    assert "leg to l_foot: hip l_hip_flexion, knee l_knee, ankle l_ankle_flexion" in out
    assert "leg to r_foot: hip r_hip_flexion, knee r_knee, ankle r_ankle_flexion" in out
    assert re.search(r"CoM offset from the feet's centre \[-?0\.00, -?0\.00\] mm", out)
    assert robot["joint_groups"]["torso"]["joints"] == ["torso_rotation", "torso_adduction",
                                                        "torso_flexion"]


def _body(name: str, pos, joints, geom: str, mass: float, inner: str = "") -> str:
    """An MJCF body; ``joints``: (name, axis, lower, upper)."""
    xml = "".join(f'<joint name="{n}" axis="{a}" range="{lo} {hi}"/>' for n, a, lo, hi in joints)
    return (f'<body name="{name}" pos="{pos}">{xml}<geom name="{name}_geom" {geom} '
            f'mass="{mass}"/>{inner}</body>')


def mjcf_humanoid() -> str:
    """A 50 kg humanoid: the torso floats; a waist body (yaw, pitch) and the
    pelvis (roll) below it, the legs (hip roll, yaw, pitch; knee; ankle pitch,
    roll; a box sole) from the pelvis, two-joint arms and a head on the torso."""
    legs = ""
    for side, y in (("left", 0.09), ("right", -0.09)):
        foot = _body(f"{side}_foot", "0 0 -0.4", [(f"{side}_ankle_pitch", "0 1 0", -0.8, 0.8),
                                                  (f"{side}_ankle_roll", "1 0 0", -0.5, 0.5)],
                     'type="box" size="0.11 0.05 0.015" pos="0.04 0 -0.05"', 1.0)
        shin = _body(f"{side}_shin", "0 0 -0.4", [(f"{side}_knee", "0 1 0", -0.05, 2.4)],
                     'type="capsule" fromto="0 0 0 0 0 -0.36" size="0.04"', 3.0, foot)
        legs += _body(f"{side}_thigh", f"0 {y} -0.06",
                      [(f"{side}_hip_roll", "1 0 0", -0.5, 0.5),
                       (f"{side}_hip_yaw", "0 0 1", -0.6, 0.6),
                       (f"{side}_hip_pitch", "0 1 0", -1.8, 0.6)],
                      'type="capsule" fromto="0 0 0 0 0 -0.36" size="0.055"', 5.5, shin)
    arms = ""
    for side, y in (("left", 0.19), ("right", -0.19)):
        forearm = _body(f"{side}_forearm", "0 0 -0.26", [(f"{side}_elbow", "0 1 0", -2.0, 0.0)],
                        'type="capsule" fromto="0 0 0 0 0 -0.24" size="0.03"', 1.0)
        arms += _body(f"{side}_upper_arm", f"0 {y} 0.14",
                      [(f"{side}_shoulder_pitch", "0 1 0", -2.0, 1.0),
                       (f"{side}_shoulder_roll", "1 0 0", -1.0, 1.0)],
                      'type="capsule" fromto="0 0 0 0 0 -0.24" size="0.035"', 1.5, forearm)
    pelvis = _body("pelvis", "0 0 -0.1", [("waist_roll", "1 0 0", -0.4, 0.4)],
                   'type="box" size="0.08 0.14 0.05"', 7.0, legs)
    waist = _body("waist", "0 0 -0.24", [("waist_yaw", "0 0 1", -0.7, 0.7),
                                          ("waist_pitch", "0 1 0", -0.4, 1.0)],
                  'type="capsule" fromto="0 -0.06 0 0 0.06 0" size="0.05"', 3.0, pelvis)
    head = _body("head", "0 0 0.3", [("neck_pitch", "0 1 0", -0.5, 0.5)],
                 'type="sphere" size="0.09"', 4.0)
    torso = ('<body name="torso" pos="0 0 1.2"><freejoint name="float"/>'
             '<geom name="torso_geom" type="box" size="0.1 0.15 0.2" mass="12"/>'
             + head + waist + arms + "</body>")
    gears = {"ankle": 120, "knee": 200, "hip": 200, "waist": 150, "shoulder": 30, "elbow": 30,
             "neck": 20}
    names = re.findall(r'<joint name="(\w+)"', torso)
    motors = "".join(f'<motor name="{n}_motor" joint="{n}" ctrlrange="-1 1" '
                     f'gear="{next(g for k, g in gears.items() if k in n)}"/>' for n in names)
    return (f'<mujoco model="torso_rooted"><compiler angle="radian"/><worldbody>{torso}'
            f"</worldbody><actuator>{motors}</actuator></mujoco>\n")


def test_an_mjcf_humanoid_rooted_at_its_torso_stands(tmp_path, capsys):
    model = tmp_path / "humanoid.xml"
    model.write_text(mjcf_humanoid())
    starter = tmp_path / "s.yaml"
    out, robot = _starter(capsys, model, starter)
    for side in ("left", "right"):
        assert (f"leg to {side}_foot: hip {side}_hip_pitch, knee {side}_knee, "
                f"ankle {side}_ankle_pitch") in out
    groups = robot["joint_groups"]
    assert set(groups["torso"]["joints"]) == {"waist_yaw", "waist_pitch", "waist_roll"}
    assert len(groups["legs"]["joints"]) == 12
    assert_stands(run_starter(starter, tmp_path / "r.json"))


def run_starter(starter, report_path) -> dict:
    """``hyon run`` on the starter, its report read back."""
    assert main(["run", str(starter), "--quiet", "--report", str(report_path)]) == 0
    return json.loads(report_path.read_text())


def test_the_starter_stands_5_s(torso_rooted, tmp_path, capsys):
    starter = tmp_path / "s.yaml"
    assert robot_command(capsys, str(torso_rooted), "-o", str(starter))[0] == 0
    assert_stands(run_starter(starter, tmp_path / "r.json"))


def assert_stands(report: dict) -> None:
    """5 s on both feet, each carrying its share, the CoM within 5 mm of its target."""
    assert not report["fell"], report["fall_reason"]
    assert report["sim_time_s"] == pytest.approx(5.0)
    assert report["max_com_horizontal_error_m"] < 0.005
    feet = report["foot_force_z"]
    assert set(feet) == {"left_foot", "right_foot"}
    for foot, f in feet.items():
        assert abs(f["mean_measured_N"] - f["mean_desired_N"]) <= 0.02 * f["mean_desired_N"], foot
    weight = report["mass_kg"] * GRAVITY
    assert sum(f["mean_measured_N"] for f in feet.values()) == pytest.approx(weight, rel=0.01)
