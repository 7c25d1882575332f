"""Hostile and odd robot models, kind by kind, through ``hyon robot MODEL``
and ``hyon run SCENARIO`` in-process: each refusal is exit status 2 and
one line ``hyon: error: ...``, no input file changes and nothing is
written; the odd but legal ones load."""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.metadata
import os
import re
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.framework import DiagramBuilder

from hyon.cli import main
from hyon.model.checks.files import MAX_FILE_BYTES
from hyon.model.loader import load_robot
from hyon.scenario.loading import load_scenario
from tests.conftest import NEEDS_ROBOTS, SCENARIOS
from tests.robot_models import biped_urdf, mjcf_biped, write_scenario

BIPED = biped_urdf()
INERTIA = 'ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"'
THIGH = '<joint name="l_knee"'  # the first joint whose line names l_knee
G1 = "cmeel.prefix/share/example-robot-data/robots/g1_description/urdf/g1_29dof_rev_1_0.urdf"


def _urdf(old: str, new: str, count: int = 1) -> Callable[[Path], str]:
    """A biped whose first ``count`` ``old`` are ``new``."""
    def write(folder: Path) -> str:
        assert old in BIPED, old
        (folder / "robot.urdf").write_text(BIPED.replace(old, new, count))
        return "robot.urdf"
    return write


def _file(name: str, data: bytes | str, **others: str) -> Callable[[Path], str]:
    def write(folder: Path) -> str:
        for other, text in others.items():
            (folder / other.replace("__", ".")).write_text(text)
        target = folder / name
        target.write_bytes(data) if isinstance(data, bytes) else target.write_text(data)
        return name
    return write


def _mjcf(change: Callable[[str], str]) -> Callable[[Path], str]:
    def write(folder: Path) -> str:
        mjcf_biped(folder, gear=100.0)
        path = folder / "mj_biped.xml"
        path.write_text(change(path.read_text()))
        return "mj_biped.xml"
    return write


LAUGHS = ('<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "aaaaaaaaaa">'
          + "".join(f'<!ENTITY {chr(98 + k)} "{("&" + chr(97 + k) + ";") * 10}">'
                    for k in range(8))
          + ']><robot name="&i;"><link name="x"/></robot>')
SDF_LINK = '<link name="{n}"><inertial><mass>1</mass></inertial></link>'


def _sdf(body: str) -> str:
    return f'<sdf version="1.9"><model name="m">{SDF_LINK.format(n="a")}{body}</model></sdf>'


def _joint(name: str, parent: str, child: str) -> str:
    return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child '
            f'link="{child}"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="9" '
            'velocity="1"/></joint>')


def _chain(n: int) -> str:
    links = "".join(f'<link name="l{i}"><inertial><mass value="1"/><inertia {INERTIA}/>'
                    "</inertial></link>" for i in range(n))
    joints = "".join(_joint(f"j{i}", f"l{i - 1}", f"l{i}") for i in range(1, n))
    return f'<robot name="c">{links}{joints}</robot>'


def _include_bomb(folder: Path) -> str:
    for k in range(12):
        inner = f'<include file="b{k + 1}.xml"/>' * 2 if k < 11 else ""
        (folder / f"b{k}.xml").write_text(f"<mujoco>{inner}</mujoco>")
    (folder / "bomb.xml").write_text('<mujoco model="m"><include file="b0.xml"/></mujoco>')
    return "bomb.xml"


def _include_bulk(folder: Path) -> str:
    """A 2 MiB file included 20 times: each file small enough, the expansion not."""
    (folder / "big.xml").write_text(f"<mujoco><!--{'x' * 2 * 2**20}--></mujoco>")
    (folder / "bulk.xml").write_text('<mujoco model="m">' + '<include file="big.xml"/>' * 20
                                     + "</mujoco>")
    return "bulk.xml"


def _package_escape(folder: Path) -> str:
    (folder / "pkg").mkdir()
    (folder / "pkg" / "package.xml").write_text("<package><name>pkg</name></package>")
    (folder / "pkg" / "robot.urdf").write_text(BIPED.replace(
        '<link name="trunk"><inertial>', '<link name="trunk"><visual><geometry><mesh '
        'filename="package://pkg/../../../../../../etc/hostname"/></geometry></visual><inertial>'))
    return "pkg/robot.urdf"


def _mesh_at(target: Callable[[Path], None], where: str = "visual") -> Callable[[Path], str]:
    """A biped whose trunk has a mesh ``odd.obj`` that ``target`` makes."""
    def write(folder: Path) -> str:
        target(folder / "odd.obj")
        (folder / "robot.urdf").write_text(BIPED.replace(
            '<link name="trunk"><inertial>', f'<link name="trunk"><{where}><geometry><mesh '
            f'filename="odd.obj"/></geometry></{where}><inertial>'))
        return "robot.urdf"
    return write


def _sparse(path: Path) -> None:  # large without being written
    with path.open("wb") as f:
        f.truncate(65 * 2**20)


# name -> (writes the model into a folder and returns its name, words the line holds)
CASES: dict[str, tuple[Callable[[Path], str], str]] = {
    "empty file": (_file("robot.urdf", ""), "not valid XML"),
    "broken XML": (_file("robot.urdf", BIPED[: len(BIPED) // 2]), "not valid XML"),
    "not UTF-8": (_file("robot.urdf", '<robot name="\xe9"/>'.encode("latin-1")),
                  "not valid XML"),
    "binary": (_file("robot.urdf", bytes(range(256)) * 4), "not valid XML"),
    "billion laughs": (_file("robot.urdf", LAUGHS), "entity"),
    "external entity": (_file("robot.urdf", '<!DOCTYPE r [<!ENTITY x SYSTEM "/etc/passwd">]>'
                              '<robot name="&x;"/>'), "entity"),
    "huge file": (_file("robot.urdf", BIPED.replace(
        "</robot>", f"<!--{'x' * MAX_FILE_BYTES}--></robot>")), "MiB"),
    "deep nesting": (_file("robot.urdf", '<robot name="r">' + "<a>" * 3000 + "</a>" * 3000
                           + "</robot>"), "deep"),
    "too many bodies": (_file("robot.urdf", _chain(400)), "400 bodies"),
    "too many geometries": (_urdf('<link name="trunk"><inertial>', '<link name="trunk">' + (
        '<visual><geometry><box size="1 1 1"/></geometry></visual>' * 1200) + "<inertial>"),
        "geometries"),
    "MJCF includes itself": (_file("m.xml", '<mujoco model="m"><include file="m.xml"/>'
                                   "</mujoco>"), "include loop: m.xml -> m.xml"),
    "MJCF include pair": (_file("a.xml", '<mujoco model="m"><include file="b.xml"/></mujoco>',
                                b__xml='<mujoco><include file="a.xml"/></mujoco>'),
                          "include loop: a.xml -> b.xml -> a.xml"),
    "MJCF include loop with meshes": (_mjcf(lambda t: t.replace(
        "<worldbody>", '<asset><mesh name="s" file="s.stl"/></asset><include file='
        '"mj_biped.xml"/><worldbody>')), "include loop"),
    "MJCF include missing": (_file("m.xml", '<mujoco model="m"><include file="no.xml"/>'
                                   "</mujoco>"), "no such file"),
    "MJCF include a device": (_file("m.xml", '<mujoco model="m"><include file="/dev/null"/>'
                                    "</mujoco>"), "not a regular file"),
    "MJCF include broken": (_file("m.xml", '<mujoco model="m"><include file="p.xml"/>'
                                  "</mujoco>", p__xml="<mujoco>"), "not valid XML"),
    "MJCF include bomb": (_include_bomb, "more than"),
    "MJCF include bulk": (_include_bulk, "MiB of text"),
    "SDF includes itself": (_file("m.sdf", _sdf("<include><uri>m.sdf</uri><name>x</name>"
                                                "</include>")), "include loop"),
    "negative mass": (_urdf('<mass value="2.0"/>', '<mass value="-2"/>'), "negative masses"),
    "NaN mass": (_urdf('<mass value="2.0"/>', '<mass value="nan"/>'), "l_thigh"),
    "all masses zero": (_urdf('<mass value="', '<mass value="0" x="', 20), "zero mass"),
    "no inertial anywhere": (lambda folder: _file("robot.urdf", re.sub(
        r"<inertial>.*?</inertial>", "", BIPED, flags=re.S))(folder), "have no mass"),
    "inertia negative": (_urdf(INERTIA, INERTIA.replace('ixx="0.01"', 'ixx="-0.01"')),
                         "negative diagonal entry ixx"),
    "inertia triangle": (_urdf(INERTIA, INERTIA.replace('izz="0.01"', 'izz="0.05"')),
                         "triangle inequality"),
    "inertia not positive definite": (_urdf(INERTIA, INERTIA.replace('ixy="0"', 'ixy="0.02"')),
                                      "not positive definite"),
    "inertia NaN": (_urdf(INERTIA, INERTIA.replace('iyy="0.01"', 'iyy="nan"')), "iyy"),
    "MJCF inertia": (_mjcf(lambda t: t.replace(
        '<geom type="box" size="0.1 0.15 0.15" mass="10"/>',
        '<inertial pos="0 0 0" mass="10" diaginertia="0.1 0.1 0.5"/>')), "link 'trunk'"),
    "SDF inertia": (_file("m.sdf", _sdf('<link name="b"><inertial><mass>1</mass><inertia><ixx>'
                                        "-1</ixx></inertia></inertial></link>")),
                    "link 'b'"),
    "lower above upper": (_urdf('lower="-2.0" upper="2"', 'lower="3" upper="2"'),
                          "joint 'l_hip': lower limit 3 is above"),
    "negative velocity": (_urdf('velocity="10"', 'velocity="-1"'), "velocity limit"),
    "negative effort": (_urdf('effort="300.0"', 'effort="-1"'), "effort limit"),
    "NaN limit": (_urdf('lower="-2.0"', 'lower="nan"'), "joint 'l_hip'"),
    "MJCF range reversed": (_mjcf(lambda t: t.replace('range="-2 2"', 'range="2 -2"', 1)),
                            "joint 'l_hip'"),
    "SDF limits reversed": (_file("m.sdf", _sdf(
        SDF_LINK.format(n="b") + '<joint name="j" type="revolute"><parent>a</parent><child>b'
        "</child><axis><xyz>0 1 0</xyz><limit><lower>2</lower><upper>1</upper></limit></axis>"
        "</joint>")), "joint 'j'"),
    "zero axis": (_urdf('<axis xyz="0 1 0"/>', '<axis xyz="0 0 0"/>'), "axis"),
    "NaN axis": (_urdf('<axis xyz="0 1 0"/>', '<axis xyz="0 nan 1"/>'), "axis"),
    "MJCF zero axis": (_mjcf(lambda t: t.replace('axis="0 1 0"', 'axis="0 0 0"', 1)), "axis"),
    "mimic of no joint": (_urdf(f'{THIGH} type="revolute">', f'{THIGH} type="revolute">'
                                '<mimic joint="l_kne"/>'), "names no joint"),
    "mimic of itself": (_urdf(f'{THIGH} type="revolute">', f'{THIGH} type="revolute">'
                              '<mimic joint="l_knee"/>'), "itself"),
    "transmission of no joint": (_urdf("</robot>", '<transmission name="t"><type>'
                                       "transmission_interface/SimpleTransmission</type><joint "
                                       'name="nope"/><actuator name="m"/></transmission>'
                                       "</robot>"), "'nope'"),
    "actuator names twice": (_urdf("</robot>", "".join(
        f'<transmission name="t{j}"><type>transmission_interface/SimpleTransmission</type>'
        f'<joint name="{j}"/><actuator name="m"/></transmission>' for j in ("l_hip", "r_hip"))
        + "</robot>"), "used twice"),
    "MJCF motor of no joint": (_mjcf(lambda t: t.replace('joint="l_hip"', 'joint="l_hop"')),
                               "'l_hop'"),
    "no links": (_file("robot.urdf", '<robot name="r"/>'), "no links"),
    "two roots": (_urdf("</robot>", f'<link name="extra"><inertial><mass value="1"/><inertia '
                        f"{INERTIA}/></inertial></link></robot>"), "2 separate"),
    "kinematic loop": (_urdf("</robot>", _joint("loop", "l_foot", "r_thigh") + "</robot>"),
                       "loop"),
    "a box": (_file("robot.urdf", f'<robot name="b"><link name="trunk"><inertial><mass '
                    f'value="5"/><inertia {INERTIA}/></inertial></link></robot>'),
              "no joint to actuate"),
    "every joint fixed": (_urdf('type="revolute"', 'type="fixed"', 6), "no joint to actuate"),
    "package:// escape": (_package_escape, "climbs out"),
    "mesh a FIFO": (_mesh_at(os.mkfifo), "not a regular file"),
    "MJCF mesh a FIFO": (lambda folder: (os.mkfifo(folder / "odd.obj"), _mjcf(lambda t: t.replace(
        "<worldbody>", '<asset><mesh name="m" file="odd.obj"/></asset><worldbody>'))(folder))[1],
                         "not a regular file"),
    "mesh a folder": (_mesh_at(Path.mkdir, "collision"), "a folder"),
    "mesh a symlink loop": (_mesh_at(lambda p: p.symlink_to(p), "collision"), "cannot open"),
    "mesh too large": (_mesh_at(_sparse), "MiB a mesh file may be"),
    "joint 1e308 m away": (_urdf('<origin xyz="0 0 -0.3"/>', '<origin xyz="0 1e308 -0.3"/>'),
                           "joint 'l_knee': its origin in the parent link"),
    "MJCF mass 1e308": (_mjcf(lambda t: t.replace('mass="10"', 'mass="1e308"')),
                        "link 'trunk': mass"),
    "MJCF geometry 1e308 m away": (_mjcf(lambda t: t.replace('pos="0.03 0 -0.01"',
                                                             'pos="0.03 1e308 -0.01"', 1)),
                                   "link 'l_foot'"),
    "joint damping 1e308": (_urdf('<axis xyz="0 1 0"/>', '<axis xyz="0 1 0"/><dynamics '
                                  'damping="1e308"/>'), "damping"),
    "a prop welded to the world": (_mjcf(lambda t: t.replace(
        "<worldbody>", '<worldbody><body name="table" pos="2 0 0.4"><geom type="box" '
        'size="0.3 0.3 0.4" mass="5"/></body>')), "link 'table' is welded to the world"),
    "a leg hung from the world": (_urdf('<parent link="trunk"/>', '<parent link="world"/>'),
                                  "joint 'l_hip' moves a link on the world"),
    "joint without a name": (_urdf('<joint name="l_knee"', '<joint name=""'), "no name"),
    "joint without a type": (_urdf(f'{THIGH} type="revolute"', THIGH), "joint 'l_knee': no type"),
    "robot without a name": (_urdf('<robot name="biped">', '<robot name="">'), "<robot>"),
    "missing mesh": (_urdf('<link name="trunk"><inertial>', '<link name="trunk"><visual>'
                           '<geometry><mesh filename="none.obj"/></geometry></visual><inertial>'),
                     "none.obj"),
}



def _hashes(folder: Path) -> dict[str, str]:
    return {str(p): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _refused(capsys, folder: Path, argv: list[str], words: str, output: Path) -> str:
    before = _hashes(folder)
    try:
        code = main(argv)
    except SystemExit as e:  # argparse's errors
        code = e.code
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("hyon: error: "), captured
    assert "Traceback" not in captured.err + captured.out
    assert words in lines[0], lines[0]
    assert _hashes(folder) == before and not output.exists()
    return lines[0]


@pytest.mark.parametrize("command", ["robot", "run"])
@pytest.mark.parametrize("case", list(CASES))
def test_a_hostile_model_is_one_line(tmp_path, capsys, case, command):
    write, words = CASES[case]
    model = write(tmp_path)
    if command == "robot":
        output = tmp_path / "starter.yaml"
        argv = ["robot", str(tmp_path / model), "-o", str(output)]
    else:
        output = tmp_path / "report.json"
        argv = ["run", write_scenario(tmp_path, model=model, points=True), "--quiet",
                "--report", str(output)]
    _refused(capsys, tmp_path, argv, words, output)


def test_a_robot_without_joints_is_refused_before_the_run(tmp_path, capsys):
    (tmp_path / "box.urdf").write_text(
        f'<robot name="b"><link name="trunk"><inertial><mass value="5"/><inertia {INERTIA}/>'
        '</inertial><collision><geometry><box size="0.2 0.1 0.02"/></geometry></collision>'
        "</link></robot>")
    scenario = tmp_path / "box.yaml"
    scenario.write_text("duration: 0.05\nrobot: {model: box.urdf, floating_base: trunk, "
                        "contacts: [{body: trunk}]}\n")
    _refused(capsys, tmp_path, ["run", str(scenario), "--quiet"], "no joint to actuate",
             tmp_path / "none")


def test_a_weld_outside_the_joints_limits_is_one_line(tmp_path, capsys):
    (tmp_path / "biped.urdf").write_text(BIPED)
    scenario = write_scenario(tmp_path, points=True, welds=["l_knee"])
    _refused(capsys, tmp_path, ["run", scenario, "--quiet", "--scenario-text",
                                "{robot: {initial_posture: {l_knee: 3.0}}}"],
             "robot.initial_posture.l_knee", tmp_path / "none")


def test_welding_every_joint_is_one_line_naming_the_welds(tmp_path, capsys):
    (tmp_path / "biped.urdf").write_text(BIPED)
    scenario = write_scenario(tmp_path, points=True, welds=["*"])
    line = _refused(capsys, tmp_path, ["run", scenario, "--quiet"], "robot.welds",
                    tmp_path / "none")
    assert "welds every joint of the model (6)" in line, line


@NEEDS_ROBOTS
@pytest.mark.parametrize("value", [
    "dist://example-robot-data/../../../../../../../../{tmp}/robot.urdf",
    "dist://example-robot-data/cmeel.prefix/../../../../../../../../../{tmp}/robot.urdf",
    "dist://example-robot-data//{tmp}/robot.urdf",
])
def test_a_dist_path_stays_inside_the_distribution(tmp_path, capsys, value):
    (tmp_path / "robot.urdf").write_text(BIPED)
    model = value.format(tmp=str(tmp_path).lstrip("/"))
    _refused(capsys, tmp_path, ["robot", model], "leaves the files of example-robot-data",
             tmp_path / "none")
    _refused(capsys, tmp_path, ["robot", str(tmp_path / "robot.urdf"), "--package",
                                f"x={model.rpartition('/')[0]}"], "leaves the files",
             tmp_path / "none")


@NEEDS_ROBOTS
def test_a_copy_of_a_packaged_model_finds_its_installed_distribution(tmp_path, capsys):
    copy = tmp_path / "mine" / "g1.urdf"
    copy.parent.mkdir()
    shutil.copy(importlib.metadata.distribution("example-robot-data").locate_file(G1), copy)
    assert main(["robot", str(copy)]) == 0
    out = capsys.readouterr().out
    assert re.search(r"^package example-robot-data: .*example-robot-data$", out, re.M), out
    scenario = tmp_path / "g1.yaml"
    scenario.write_text(f"base_scenario: {SCENARIOS / 'robots' / 'g1.yaml'}\n"
                        f"duration: 0.01\nrobot: {{model: {copy}, packages: {{}}}}\n")
    assert main(["run", str(scenario), "--quiet"]) == 0, capsys.readouterr().err


def test_an_actuator_name_the_model_gave_another_joint_is_not_taken_twice(tmp_path, capsys):
    # the model names l_hip's actuator as hyon would name l_knee's
    (tmp_path / "robot.urdf").write_text(BIPED.replace("</robot>", (
        '<transmission name="t"><type>transmission_interface/SimpleTransmission</type>'
        '<joint name="l_hip"/><actuator name="l_knee_actuator"/></transmission></robot>')))
    assert main(["robot", str(tmp_path / "robot.urdf")]) == 0, capsys.readouterr().err


def test_a_weld_of_any_one_joint_of_the_shipped_humanoid_loads():
    robot = load_scenario(SCENARIOS / "stand.yaml").robot
    names = re.findall(r'<joint name="([^"]+)" type="revolute"',
                       (SCENARIOS.parent / "models" / "hyon_humanoid" /
                        "hyon_humanoid.urdf").read_text())
    assert len(names) == 34
    for name in names:
        plant, _ = AddMultibodyPlant(MultibodyPlantConfig(time_step=0.001), DiagramBuilder())
        welded = dataclasses.replace(robot, welds=[name], contacts=list(robot.contacts))
        loaded = load_robot(plant, welded, SCENARIOS, "stand.yaml")
        actuated = {plant.get_joint_actuator(a).joint().name()
                    for a in plant.GetJointActuatorIndices()
                    if plant.get_joint_actuator(a).model_instance() == loaded.instance}
        assert actuated == set(names) - {name}, name


def test_the_parts_drake_leaves_out_are_named(tmp_path, capsys):
    model = _mjcf(lambda t: t.replace("</mujoco>", '<tendon><fixed name="t"><joint '
                                      'joint="l_knee" coef="1"/></fixed></tendon><equality>'
                                      '<weld body1="l_foot" body2="r_foot"/></equality>'
                                      "</mujoco>"))(tmp_path)
    assert main(["robot", str(tmp_path / model)]) == 0
    out = capsys.readouterr()
    line = [n for n in (out.out + out.err).splitlines() if "leaves out of the simulation" in n]
    assert len(line) == 1 and "<mujoco><tendon>" in line[0] and "<equality><weld>" in line[0]


@pytest.mark.parametrize("model", ["package://", "dist://", "dist:///robot.urdf",
                                   "robot\0.urdf"])
def test_a_model_naming_no_package_or_distribution_is_one_line(tmp_path, capsys, model):
    _refused(capsys, tmp_path, ["robot", model], "", tmp_path / "none")
    scenario = write_scenario(tmp_path, model=model, points=True)
    _refused(capsys, tmp_path, ["run", scenario, "--quiet"], "robot.model", tmp_path / "none")


def test_package_paths_crawl_skips_link_loops(tmp_path, capsys):
    (tmp_path / "biped.urdf").write_text(BIPED)
    (tmp_path / "pkgs" / "a").mkdir(parents=True)
    (tmp_path / "pkgs" / "a" / "loop").symlink_to(tmp_path / "pkgs")
    scenario = write_scenario(tmp_path, points=True, package_paths=["pkgs"])
    assert main(["run", scenario, "--quiet", "--scenario-text", "{duration: 0.05}"]) == 0, \
        capsys.readouterr().err


def test_a_refusal_after_the_load_prints_no_loader_notes(tmp_path, capsys):
    # the notes (actuators added) wait until the whole diagram is built: the
    # initial support's check refuses one foot under a CoM beside it
    (tmp_path / "biped.urdf").write_text(BIPED)
    scenario = write_scenario(tmp_path, points=True)
    text = '{robot: {contacts: [{body: l_foot, points: [{p_BS: [0.13, 0.05, -0.03]}, ' \
        '{p_BS: [-0.07, 0.05, -0.03]}, {p_BS: [0.13, -0.05, -0.03]}]}]}}'
    line = _refused(capsys, tmp_path, ["run", scenario, "--quiet", "--scenario-text", text],
                    "robot.contacts", tmp_path / "none")
    assert "support polygon" in line, line


def test_a_posture_for_a_joint_of_several_dofs_names_its_kind(tmp_path, capsys):
    write = _urdf('<joint name="l_knee" type="revolute"', '<joint name="l_knee" type="planar"')
    write(tmp_path)
    _refused(capsys, tmp_path, ["run", write_scenario(tmp_path, model="robot.urdf",
                                                      points=True), "--quiet"],
             "joint 'l_knee' is a planar joint with 3 positions", tmp_path / "none.json")


@pytest.mark.parametrize("contacts, words", [
    ([{"name": "t", "body": "trunk", "points": [{"p_BS": [0.1, 0.1, -0.2]},
                                                 {"p_BS": [-0.1, 0.1, -0.2]},
                                                 {"p_BS": [0.0, -0.1, -0.2]}]}],
     "body 'l_foot' starts 0.492 m below it"),
    ([{"name": "a", "body": "l_foot"}, {"name": "b", "body": "l_foot"},
      {"name": "r", "body": "r_foot"}],
     "key 'robot.contacts[1].points': point 0 is at [0.13, 0.05, -0.03] on body 'l_foot', "
     "as point 0 of contact 'a' is"),
])
def test_contacts_that_are_not_the_feet_or_share_points_are_one_line(tmp_path, capsys,
                                                                    contacts, words):
    (tmp_path / "biped.urdf").write_text(BIPED)
    scenario = write_scenario(tmp_path, points=True, contacts=contacts)
    _refused(capsys, tmp_path, ["run", scenario, "--quiet"], words, tmp_path / "none.json")
