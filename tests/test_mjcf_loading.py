"""Loading MJCF models as their authors ship them: includes, default
classes, floors and capsules, actuator limits, .stl meshes, parser warnings."""

from __future__ import annotations

import pytest
import yaml
from pydrake.geometry import Role

from hyon.cli import main
from hyon.scenario.errors import ScenarioError
from tests.robot_models import (
    box_stl,
    build,
    mjcf_biped,
    proximity_count,
    write_scenario,
)


def test_mjcf_floor_and_capsules_leave_contact_and_ctrlrange_times_gear_is_the_limit(
        tmp_path, monkeypatch):
    mjcf_biped(tmp_path, gear=100.0)
    monkeypatch.chdir(tmp_path / "parts")  # the include resolves from the model's folder
    station = build(write_scenario(tmp_path, model="mj_biped.xml"))
    assert proximity_count(station) == 8 + 1  # the spheres and hyon's ground
    assert set(station.robot.tau_max) == {100.0}


def test_a_one_newton_metre_mjcf_actuator_is_an_error_not_a_silent_fall(tmp_path):
    mjcf_biped(tmp_path, gear=1.0)
    with pytest.raises(ScenarioError, match=r"effort limit of 1 N m, below 1.2 x"):
        build(write_scenario(tmp_path, model="mj_biped.xml"))


def test_drake_parse_errors_name_the_mjcf_file(tmp_path):
    (tmp_path / "broken.xml").write_text('<mujoco model="m"><worldbody><body name="b">'
                                         '<joint type="nonsense"/></body></worldbody></mujoco>')
    with pytest.raises(ScenarioError, match=r"Drake cannot parse .*broken.xml"):
        build(write_scenario(tmp_path, model="broken.xml"))


def test_parser_warnings_are_one_line_and_all_of_them_with_verbose(tmp_path, capsys):
    mjcf_biped(tmp_path, gear=100.0)
    text = (tmp_path / "mj_biped.xml").read_text()
    # attributes Drake ignores, with a warning each
    (tmp_path / "mj_biped.xml").write_text(text.replace(
        '<mujoco model="mj_biped">', '<mujoco model="mj_biped"><option timestep="0.002"/>')
        .replace('mass="2"/>', 'mass="2" friction="1 0.1 0.1"/>'))
    path = write_scenario(tmp_path, model="mj_biped.xml")
    assert main(["run", path, "--quiet", "--scenario-text", "{duration: 0.01}"]) == 0
    err = capsys.readouterr().err
    summary = [line for line in err.splitlines() if "parser warnings" in line]
    assert summary == ["hyon: mj_biped.xml: 5 parser warnings; --verbose shows them"]
    assert "warning:" not in err
    assert main(["run", path, "--quiet", "--verbose", "--scenario-text",
                 "{duration: 0.01}"]) == 0
    err = capsys.readouterr().err
    shown = [line for line in err.splitlines() if line.startswith("hyon: drake: ")]
    assert len(shown) == 5 and all("mj_biped.xml" in line for line in shown)


def test_mjcf_stl_meshes_load_with_their_mass_and_names(tmp_path, monkeypatch, notes):
    mjcf_biped(tmp_path, gear=100.0)
    (tmp_path / "assets").mkdir()
    box_stl(tmp_path / "assets" / "Trunk.STL", (0.2, 0.3, 0.3))
    box_stl(tmp_path / "assets" / "foot.stl", (0.2, 0.1, 0.02), binary=False)
    text = (tmp_path / "mj_biped.xml").read_text()
    text = text.replace('<geom type="box" size="0.1 0.15 0.15" mass="10"/>',
                        '<geom type="mesh" mesh="Trunk"/>')
    text = text.replace("<worldbody>", '<asset><mesh file="Trunk.STL"/>'
                        '<mesh name="foot_mesh" file="foot.stl"/></asset><worldbody>', 1)
    text = text.replace('<geom type="box" pos="0.03 0 -0.01" size="0.1 0.05 0.01" mass="1"/>',
                        '<geom type="mesh" mesh="foot_mesh" pos="0.03 0 -0.01" mass="1"/>')
    (tmp_path / "mj_biped.xml").write_text(text)
    (tmp_path / "parts" / "defaults.xml").write_text(
        '<mujoco><compiler angle="radian" meshdir="assets"/></mujoco>')
    for path in [*tmp_path.rglob("*.xml"), *tmp_path.rglob("*.STL"), *tmp_path.rglob("*.stl")]:
        path.chmod(0o444)  # installed read-only
    monkeypatch.chdir(tmp_path / "assets")
    corners = [{"p_BS": [x, y, -0.02]} for x in (0.13, -0.07) for y in (0.05, -0.05)]
    data = {"duration": 0.5, "robot": {
        "model": "mj_biped.xml", "floating_base": "trunk",
        "contacts": [{"body": f"{s}_foot", "points": corners} for s in "lr"],
        "initial_posture": {"l_knee": 0.2, "r_knee": 0.2}}}
    (tmp_path / "mesh.yaml").write_text(yaml.safe_dump(data))
    station = build(str(tmp_path / "mesh.yaml"))
    trunk = station.plant.GetBodyByName("trunk")
    assert trunk.default_mass() == pytest.approx(1000.0 * 0.2 * 0.3 * 0.3, rel=1e-6)
    assert station.plant.GetBodyByName("l_foot").default_mass() == pytest.approx(1.0)
    assert any("read 2 .stl meshes as .obj" in m for m in notes)


def test_collision_model_keeps_the_robot_geometry_but_not_the_mjcf_floor(tmp_path):
    mjcf_biped(tmp_path, gear=100.0)
    station = build(write_scenario(tmp_path, model="mj_biped.xml", points=True,
                                   collision="model"))
    plant = station.plant
    inspector = station.station.GetSubsystemByName("scene_graph").model_inspector()
    world = plant.GetBodyFrameIdOrThrow(plant.world_body().index())
    on_world = [inspector.GetName(g) for g in inspector.GetAllGeometryIds(Role.kProximity)
                if inspector.GetFrameId(g) == world]
    assert on_world == ["ground"]  # hyon's ground, not the model's plane
    # the trunk's box and per leg two capsules and a box, all the model's own
    assert len(inspector.GetAllGeometryIds(Role.kProximity)) == 1 + 1 + 2 * 3


def test_the_effort_limits_each_format_writes():
    import xml.etree.ElementTree as ET

    from hyon.model.parsing import joint_efforts

    sdf = ET.ElementTree(ET.fromstring(
        "<sdf><model name='m'>"
        "<joint name='a'><axis><limit><effort>-1</effort></limit></axis></joint>"
        "<joint name='b'><axis><limit><effort>42</effort></limit></axis></joint>"
        "</model></sdf>"))
    assert joint_efforts(sdf, "sdf") == {"b": 42.0}  # -1: no limit given
    urdf = ET.ElementTree(ET.fromstring(
        "<robot name='r'><joint name='a'><limit effort='0'/></joint>"
        "<joint name='b'><limit effort='7.5'/></joint><joint name='c'/></robot>"))
    assert joint_efforts(urdf, "urdf") == {"b": 7.5}
    mjcf = ET.ElementTree(ET.fromstring(
        "<mujoco><default><motor ctrlrange='-1 1'/><default class='strong'>"
        "<motor gear='150'/></default></default><actuator>"
        "<motor joint='a' gear='40'/><motor joint='b' class='strong'/>"
        "<motor joint='c' forcerange='-0.5 0.5' gear='40'/>"
        "<motor joint='d' ctrllimited='false' gear='40'/>"
        "<position joint='e' ctrlrange='-3 3' forcerange='-2 2' gear='10'/></actuator>"
        "</mujoco>"))
    # torque = gear x force; a motor's force is its control, a position
    # actuator's control is an angle
    assert joint_efforts(mjcf, "mjcf") == {"a": 40.0, "b": 150.0, "c": 20.0, "e": 20.0}
