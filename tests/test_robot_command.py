"""``hyon robot`` on a small URDF biped written here: the survey, the
standing posture checked against Drake's own CoM, and the starter scenario
run as written."""

from __future__ import annotations

import re

import numpy as np
import pytest
import yaml
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from hyon.cli import main
from hyon.scenario.loading import load_scenario
from hyon.sim.run import run

SOLE = {"center": (0.04, 0.0, -0.06), "size": (0.22, 0.1, 0.02)}  # box, in the foot frame


def _inertial(mass: float, size, com=(0.0, 0.0, 0.0)) -> str:
    x, y, z = size
    ixx, iyy, izz = (mass / 12 * (y * y + z * z), mass / 12 * (x * x + z * z),
                     mass / 12 * (x * x + y * y))
    return (f'<inertial><origin xyz="{com[0]} {com[1]} {com[2]}"/><mass value="{mass}"/>'
            f'<inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="0" ixz="0" iyz="0"/>'
            "</inertial>")


def _link(name: str, mass: float, size, com=(0.0, 0.0, 0.0), collision: str = "") -> str:
    inertial = _inertial(mass, size, com) if mass > 0 else ""
    return f'<link name="{name}">{inertial}{collision}</link>'


def _joint(name: str, parent: str, child: str, xyz, axis: str, lower=-2.0, upper=2.0) -> str:
    return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}"/>'
            f'<axis xyz="{axis}"/><limit lower="{lower}" upper="{upper}" effort="150" '
            'velocity="8"/></joint>')


def biped_urdf(mesh_soles: bool = False, knee_axis: str = "0 1 0") -> str:
    """Trunk; per side a leg (hip, knee and ankle pitch, ankle roll) ending in
    a foot with a box sole (or a mesh), and an arm whose elbow range excludes
    0 and whose finger link has no mass."""
    c, s = SOLE["center"], SOLE["size"]
    geometry = ('<mesh filename="sole.obj"/>' if mesh_soles
                else f'<box size="{s[0]} {s[1]} {s[2]}"/>')
    sole = (f'<collision><origin xyz="{c[0]} {c[1]} {c[2]}"/><geometry>{geometry}'
            "</geometry></collision>")
    parts = [_link("trunk", 20.0, (0.2, 0.3, 0.5), (0.0, 0.0, 0.1))]
    for side, y in (("l", 0.1), ("r", -0.1)):
        parts += [
            _link(f"{side}_thigh", 4.0, (0.08, 0.08, 0.35), (0.0, 0.0, -0.175)),
            _joint(f"{side}_hip_pitch", "trunk", f"{side}_thigh", (0, y, -0.25), "0 1 0"),
            _link(f"{side}_shin", 2.5, (0.07, 0.07, 0.35), (0.0, 0.0, -0.175)),
            _joint(f"{side}_knee", f"{side}_thigh", f"{side}_shin", (0, 0, -0.35), knee_axis),
            _link(f"{side}_ankle", 0.2, (0.04, 0.04, 0.04)),
            _joint(f"{side}_ankle_pitch", f"{side}_shin", f"{side}_ankle", (0, 0, -0.35),
                   "0 1 0"),
            _link(f"{side}_foot", 1.0, (0.2, 0.1, 0.04), (0.04, 0.0, -0.04), sole),
            _joint(f"{side}_ankle_roll", f"{side}_ankle", f"{side}_foot", (0, 0, 0), "1 0 0"),
            _link(f"{side}_upper_arm", 1.5, (0.06, 0.06, 0.3), (0.0, 0.0, -0.15)),
            _joint(f"{side}_shoulder_pitch", "trunk", f"{side}_upper_arm", (0, 2 * y, 0.2),
                   "0 1 0"),
            _link(f"{side}_forearm", 1.0, (0.05, 0.05, 0.25), (0.0, 0.0, -0.12)),
            _joint(f"{side}_elbow", f"{side}_upper_arm", f"{side}_forearm", (0, 0, -0.3),
                   "0 1 0", lower=-1.5, upper=-0.2),
            _link(f"{side}_finger_link", 0.0, (0.0, 0.0, 0.0)),
            _joint(f"{side}_finger", f"{side}_forearm", f"{side}_finger_link", (0, 0, -0.25),
                   "0 1 0", lower=0.0, upper=1.0),
        ]
    return '<?xml version="1.0"?>\n<robot name="biped">' + "".join(parts) + "</robot>\n"


@pytest.fixture
def biped(tmp_path):
    path = tmp_path / "biped.urdf"
    path.write_text(biped_urdf())
    return path


def robot_command(capsys, *argv) -> tuple[int, str, str]:
    code = main(["robot", *argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_summary_names_base_joints_feet_and_welds(biped, capsys):
    code, out, _ = robot_command(capsys, str(biped))
    assert code == 0
    assert re.search(r"^mass: 40\.40 kg", out, re.M)  # 20 + 2 (4 + 2.5 + 0.2 + 1 + 1.5 + 1)
    assert "floating base candidates (free root bodies): trunk" in out
    assert "joints: 14 with one degree of freedom, 14 actuated" in out
    assert re.search(r"^  l_elbow +revolute +-1\.500 +-0\.200 +150$", out, re.M)
    welds = re.search(r"^weld candidates \(hands, fingers, massless links\): (.*)$", out, re.M)
    assert welds.group(1).split(", ") == ["l_finger", "r_finger"]
    # the box sole's four bottom corners, in the foot frame
    assert ("left_foot: l_foot, sole points [0.1500, 0.0500, -0.0700], [0.1500, -0.0500, "
            "-0.0700], [-0.0700, 0.0500, -0.0700], [-0.0700, -0.0500, -0.0700]") in out
    assert "right_foot: r_foot" in out
    assert "leg to l_foot: hip l_hip_pitch, knee l_knee, ankle l_ankle_pitch" in out


def test_starter_posture_puts_the_com_over_the_soles(biped, tmp_path, capsys):
    starter = tmp_path / "starter.yaml"
    code, out, _ = robot_command(capsys, str(biped), "-o", str(starter))
    assert code == 0
    robot = yaml.safe_load(starter.read_text())["robot"]
    posture = robot["initial_posture"]
    assert posture["l_knee"] == pytest.approx(0.3)
    assert -1.5 <= posture["l_elbow"] <= -0.2  # moved into its range
    assert robot["welds"] == ["l_finger", "r_finger"]
    assert robot["model"] == "biped.urdf"
    # Independently, with Drake: the CoM over the corners' centre, soles flat.
    plant = MultibodyPlant(0.0)
    Parser(plant).AddModels(str(biped))
    plant.Finalize()
    context = plant.CreateDefaultContext()
    plant.SetFreeBodyPose(context, plant.GetBodyByName("trunk"), RigidTransform())
    for name, angle in posture.items():
        plant.GetJointByName(name).set_angle(context, angle)
    corners = np.array([p["p_BS"] for c in robot["contacts"] for p in c["points"]])
    soles = np.vstack([plant.CalcPointsPositions(
        context, plant.GetBodyByName(c["body"]).body_frame(),
        np.array([p["p_BS"] for p in c["points"]]).T, plant.world_frame()).T
        for c in robot["contacts"]])
    assert len(corners) == 8
    p_WCm = plant.CalcCenterOfMassPositionInWorld(context)
    # 0.1 mm: the posture is written with four decimals
    np.testing.assert_allclose(p_WCm[:2], soles[:, :2].mean(axis=0), atol=1e-4)
    for side in ("l", "r"):
        R_WF = plant.GetBodyByName(f"{side}_foot").EvalPoseInWorld(context).rotation()
        np.testing.assert_allclose(R_WF.matrix(), np.eye(3), atol=1e-3)


def test_starter_scenario_stands(biped, tmp_path, capsys):
    starter = tmp_path / "starter.yaml"
    robot_command(capsys, str(biped), "-o", str(starter))
    scenario = load_scenario(starter, "{duration: 2.0}")
    report = run(scenario=scenario, base_dir=tmp_path, where=str(starter),
                 progress=False).report
    assert not report["fell"]
    assert report["max_com_horizontal_error_m"] < 0.005
    weight = report["mass_kg"] * 9.81
    measured = sum(f["mean_measured_N"] for f in report["foot_force_z"].values())
    assert measured == pytest.approx(weight, rel=0.01)


def test_mesh_soles_are_named_with_the_points_to_add(tmp_path, capsys):
    model = tmp_path / "biped.urdf"
    model.write_text(biped_urdf(mesh_soles=True))
    starter = tmp_path / "starter.yaml"
    code, out, _ = robot_command(capsys, str(model), "-o", str(starter))
    assert code == 0
    assert "l_foot has no box or sphere collision geometry" in out
    assert re.search(r"add the sole's corner points of l_foot under robot.contacts", out)
    text = starter.read_text()
    assert "l_foot's collision is not a box or spheres" in text
    contacts = yaml.safe_load(text)["robot"]["contacts"]
    assert [c["body"] for c in contacts] == ["l_foot", "r_foot"]
    assert all("points" not in c for c in contacts)


def test_knees_bend_forward_whichever_way_their_axis_points(tmp_path, capsys):
    model = tmp_path / "biped.urdf"
    model.write_text(biped_urdf(knee_axis="0 -1 0"))  # range -2..2: the sign is free
    starter = tmp_path / "starter.yaml"
    code, _, _ = robot_command(capsys, str(model), "-o", str(starter))
    assert code == 0
    posture = yaml.safe_load(starter.read_text())["robot"]["initial_posture"]
    assert posture["l_knee"] == pytest.approx(-0.3)
    plant = MultibodyPlant(0.0)
    Parser(plant).AddModels(str(model))
    plant.Finalize()
    context = plant.CreateDefaultContext()
    for name, angle in posture.items():
        plant.GetJointByName(name).set_angle(context, angle)

    def x(body: str) -> float:
        return plant.GetBodyByName(body).EvalPoseInWorld(context).translation()[0]

    # the knee ahead of both the hip and the ankle, as a human's bends
    assert x("l_shin") > x("l_thigh") + 0.02 and x("l_shin") > x("l_ankle") + 0.02


def test_the_starter_never_replaces_a_model_or_base_even_with_force(biped, tmp_path, capsys):
    starter = tmp_path / "starter.yaml"
    assert robot_command(capsys, str(biped), "-o", str(starter))[0] == 0
    top = tmp_path / "top.yaml"
    top.write_text("base_scenario: starter.yaml\n")
    link = tmp_path / "link.yaml"
    link.symlink_to(starter)
    texts = {p: p.read_bytes() for p in (biped, starter, top)}
    for model, output, words in [
            (str(biped), str(biped), "unknown format '.urdf'; valid choices: .yaml, .yml"),
            (str(top), f"{tmp_path}/./starter.yaml", "is an input of this run"),  # the base
            (str(top), str(link), "is an input of this run")]:
        code, _, err = robot_command(capsys, model, "-o", output, "--force")
        assert code == 2 and len(err.strip().splitlines()) == 1, err
        assert f"-o {output}: {words}" in err, err
    assert {p: p.read_bytes() for p in texts} == texts and link.is_symlink()
    # the scenario itself may be written again from itself, when forced
    assert robot_command(capsys, str(starter), "-o", str(starter), "--force")[0] == 0


def test_a_starter_gets_the_usual_permissions_and_never_replaces_a_fifo(biped, tmp_path,
                                                                         capsys):
    import os
    import stat

    from hyon.outputs import new_file_mode

    starter = tmp_path / "starter.yaml"
    assert robot_command(capsys, str(biped), "-o", str(starter))[0] == 0
    assert stat.S_IMODE(starter.stat().st_mode) == new_file_mode()  # not mkstemp's 0o600
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    code, _, err = robot_command(capsys, str(biped), "-o", str(fifo), "--force")
    assert code == 2 and "is a FIFO" in err and stat.S_ISFIFO(os.lstat(fifo).st_mode)
    code, _, err = robot_command(capsys, "")
    assert code == 2 and "the model path is empty" in err, err
