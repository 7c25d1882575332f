"""Loading models as their authors ship them (URDF models the tests write).

Each test builds the whole station from a scenario file, so every check the
loader makes before a run takes part.
"""

from __future__ import annotations

import importlib.metadata
import re

import numpy as np
import pytest
import yaml
from pydrake.geometry import Role

from hyon.cli import main
from hyon.scenario.errors import ScenarioError
from tests.robot_models import (
    biped_urdf,
    build,
    joint_xml,
    link_xml,
    proximity_count,
    write_scenario,
)


def test_contact_points_come_from_the_box_sole_and_the_model_collision_is_dropped(tmp_path):
    (tmp_path / "biped.urdf").write_text(biped_urdf())
    station = build(write_scenario(tmp_path))
    p_BS = station.robot.contact_sets[0].p_BS
    np.testing.assert_allclose(p_BS, [[0.13, 0.05, -0.03], [0.13, -0.05, -0.03],
                                      [-0.07, 0.05, -0.03], [-0.07, -0.05, -0.03]], atol=1e-12)
    # 8 contact spheres and the ground: the two box soles no longer collide
    assert proximity_count(station) == 8 + 1


def test_package_names_map_to_folders_without_package_xml(tmp_path, monkeypatch):
    meshes = tmp_path / "vendor" / "meshes"
    meshes.mkdir(parents=True)
    (meshes / "trunk.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    model_dir = tmp_path / "vendor" / "urdf"
    model_dir.mkdir()
    (model_dir / "biped.urdf").write_text(biped_urdf(mesh="package://other-name/meshes/trunk.obj"))
    path = write_scenario(tmp_path, model="package://other-name/urdf/biped.urdf",
                          packages={"other-name": "vendor"})
    monkeypatch.chdir(meshes)  # wherever hyon runs from
    station = build(path)
    assert station.plant.num_actuators() == 6


def test_a_missing_distribution_says_how_to_install_it(tmp_path):
    (tmp_path / "biped.urdf").write_text(biped_urdf())
    path = write_scenario(tmp_path, packages={"x": "dist://no-such-distribution-hyon/share"})
    with pytest.raises(ScenarioError, match=r"robot.packages.x.*not installed.*"
                       r"pip install no-such-distribution-hyon"):
        build(path)


@pytest.mark.skipif(not any(d.metadata["Name"] == "example-robot-data"
                            for d in importlib.metadata.distributions()),
                    reason="the robots extra is not installed")
def test_an_installed_distribution_is_a_package_folder(tmp_path):
    (tmp_path / "biped.urdf").write_text(biped_urdf())
    path = write_scenario(tmp_path, packages={
        "erd": "dist://example-robot-data/cmeel.prefix/share/example-robot-data"})
    assert build(path).plant.num_actuators() == 6


def test_relative_meshes_resolve_from_the_model_file_not_the_working_folder(tmp_path,
                                                                            monkeypatch):
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "trunk.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    # an unloadable collision mesh makes the loader parse a corrected copy
    bad = '<collision><geometry><mesh filename="meshes/trunk.stl"/></geometry></collision>'
    text = biped_urdf(mesh="meshes/trunk.obj").replace(
        '<link name="l_thigh"><inertial>', f'<link name="l_thigh">{bad}<inertial>')
    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "biped.urdf").write_text(text.replace("meshes/", "../meshes/"))
    monkeypatch.chdir(tmp_path / "meshes")
    station = build(write_scenario(tmp_path, model="models/biped.urdf"))
    inspector = station.station.GetSubsystemByName("scene_graph").model_inspector()
    meshes = [g for g in inspector.GetAllGeometryIds(Role.kIllustration)
              if "trunk.obj" in str(inspector.GetShape(g))]
    assert meshes


def test_mimic_on_a_fixed_joint_is_dropped_with_one_line(tmp_path, notes):
    hand = (link_xml("hand", 0.5) + link_xml("finger", 0.1) + joint_xml("wrist", "trunk", "hand",
                                                                "0.2 0 0")
            + joint_xml("finger_joint", "hand", "finger", "0.05 0 0", kind="fixed",
                     extra='<mimic joint="wrist" multiplier="1"/>'))
    (tmp_path / "biped.urdf").write_text(biped_urdf(hand=hand))
    station = build(write_scenario(tmp_path))
    assert station.plant.num_actuators() == 7  # the wrist too
    mimic = [m for m in notes if "mimic" in m]
    assert len(mimic) == 1 and "finger_joint" in mimic[0]


def test_joints_without_a_declared_actuator_get_one_and_effort_zero_is_not_given(tmp_path,
                                                                                  notes):
    (tmp_path / "biped.urdf").write_text(biped_urdf(transmission=True, r_ankle_effort=0.0))
    station = build(write_scenario(tmp_path, default_effort_limit=150.0))
    robot = station.robot
    assert sorted(robot.joint_names) == sorted(["l_hip", "l_knee", "l_ankle", "r_hip",
                                                "r_knee", "r_ankle"])
    limits = dict(zip(robot.joint_names, robot.tau_max, strict=True))
    assert limits["r_ankle"] == 150.0 and limits["l_knee"] == 300.0
    added = [m for m in notes if "added actuators" in m]
    assert len(added) == 1 and "5 joints" in added[0] and "l_hip," not in added[0]


def test_an_effort_limit_below_the_static_torque_is_an_error_unless_overridden(tmp_path):
    (tmp_path / "biped.urdf").write_text(biped_urdf(knee_effort=0.5))
    path = write_scenario(tmp_path)
    with pytest.raises(ScenarioError, match=r"joint '[lr]_knee' has an effort limit of 0.5 N m"
                       r", below 1.2 x its static standing torque"):
        build(path)
    override = "{robot: {joint_groups: {knees: {joints: [l_knee, r_knee], effort_limit: 80}}}}"
    station = build(path, override)
    limits = dict(zip(station.robot.joint_names, station.robot.tau_max, strict=True))
    assert limits["l_knee"] == 80.0
    plant_limit = station.plant.GetJointActuatorByName("l_knee_actuator").effort_limit()
    assert plant_limit == 80.0  # the plant does not clamp below the scenario's limit


def test_a_posture_outside_the_limits_names_the_joint_and_the_limit(tmp_path):
    (tmp_path / "biped.urdf").write_text(biped_urdf(knee_lower=0.26))
    path = write_scenario(tmp_path)
    with pytest.raises(ScenarioError, match=r"initial_posture.l_knee': 0.2 rad is outside "
                       r"the joint's limits \[0.26, 2\]"):
        build(path)


def test_zero_inertia_links_are_an_error_suggesting_welds_and_welds_fix_them(tmp_path):
    hand = (link_xml("palm", 0.0, 0.0) + link_xml("finger", 0.0, 0.0)
            + joint_xml("palm_joint", "trunk", "palm", "0.2 0 0")
            + joint_xml("finger_joint", "palm", "finger", "0.05 0 0"))
    (tmp_path / "biped.urdf").write_text(biped_urdf(hand=hand))
    path = write_scenario(tmp_path)
    with pytest.raises(ScenarioError, match=r"robot.welds.*palm_joint, finger_joint"):
        build(path)
    station = build(path, "{robot: {welds: ['palm*', 'finger_joint']}}")
    assert "palm_joint" not in station.robot.joint_names
    assert station.plant.num_actuators() == 6


def test_unknown_bodies_show_the_closest_names_and_the_count(tmp_path):
    (tmp_path / "biped.urdf").write_text(biped_urdf())
    path = write_scenario(tmp_path, floating_base="trunc")
    with pytest.raises(ScenarioError) as error:
        build(path)
    message = str(error.value)
    assert "unknown body 'trunc'; closest of the model's 7 bodies: trunk" in message
    assert len(message) < 300


def test_a_bad_model_in_scenario_text_is_blamed_on_scenario_text(tmp_path, capsys):
    (tmp_path / "biped.urdf").write_text(biped_urdf())
    path = write_scenario(tmp_path)
    status = main(["run", path, "--scenario-text", "{robot: {model: nowhere.urdf}}"])
    assert status == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith("hyon: error: --scenario-text: key 'robot.model': no such file")


def test_malformed_package_uris_and_redefined_materials_are_corrected(tmp_path, notes):
    (tmp_path / "pkg" / "meshes").mkdir(parents=True)
    (tmp_path / "pkg" / "meshes" / "trunk.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    text = biped_urdf(mesh="package:///pkg/meshes/trunk.obj")
    grey = '<material name="grey"><color rgba="{} {} {} 1"/></material>'
    text = text.replace("</geometry></visual>", "</geometry>" + grey.format(.5, .5, .5)
                        + "</visual>", 1)
    # the thighs use "grey" before it is defined and then define it otherwise
    thigh = '<link name="{s}_thigh"><visual><geometry><box size="0.1 0.1 0.1"/></geometry>{m}' \
            "</visual><inertial>"
    text = text.replace('<link name="l_thigh"><inertial>',
                        thigh.format(s="l", m='<material name="grey"/>'))
    text = text.replace('<link name="r_thigh"><inertial>',
                        thigh.format(s="r", m=grey.format(.2, .2, .2)))
    (tmp_path / "biped.urdf").write_text(text)
    path = write_scenario(tmp_path, packages={"pkg": "pkg"})
    station = build(path)
    assert "biped.urdf: filled the empty host of 1 package:/// URIs" in notes
    assert any(m.startswith("biped.urdf: renamed 1 visual materials") for m in notes)
    assert station.plant.num_actuators() == 6


def test_a_model_named_by_its_installed_distribution_finds_its_package_by_folder(tmp_path):
    if not any(d.metadata["Name"] == "example-robot-data"
               for d in importlib.metadata.distributions()):
        pytest.skip("the robots extra is not installed")
    model = ("dist://example-robot-data/cmeel.prefix/share/example-robot-data/robots/"
             "g1_description/urdf/g1_29dof_rev_1_0.urdf")
    data = {"duration": 0.5, "robot": {
        "model": model, "floating_base": "pelvis",
        "contacts": [{"body": "left_ankle_roll_link"}, {"body": "right_ankle_roll_link"}]}}
    (tmp_path / "g1.yaml").write_text(yaml.safe_dump(data))
    station = build(str(tmp_path / "g1.yaml"))
    # the mesh URIs' package "example-robot-data" is the folder above the model
    np.testing.assert_allclose(station.robot.contact_sets[0].p_BS[:, 2], -0.035, atol=1e-9)
    assert len(station.robot.joint_names) == 29


def test_an_error_after_notes_is_still_the_only_line(tmp_path, capsys):
    hand = link_xml("hand", 0.5) + joint_xml("wrist", "trunk", "hand", "0.2 0 0")
    (tmp_path / "biped.urdf").write_text(biped_urdf(hand=hand, knee_effort=0.5))
    path = write_scenario(tmp_path)  # the wrist gets an actuator: a note, then an error
    assert main(["run", path, "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "static standing torque" in err[0]


def test_a_hydraulic_actuator_lifts_the_model_limit(tmp_path):
    (tmp_path / "biped.urdf").write_text(biped_urdf(knee_effort=0.5))
    cylinder = {"piston_area": 5.0e-4, "moment_arm": 0.04}
    text = yaml.safe_dump({"robot": {"joint_groups": {"knees": {
        "joints": ["l_knee", "r_knee"], "actuator": cylinder}}}})
    station = build(write_scenario(tmp_path), text)
    limits = dict(zip(station.robot.joint_names, station.robot.tau_max, strict=True))
    assert limits["l_knee"] == pytest.approx(21.0e6 * 5.0e-4 * 0.04)  # stall torque
    assert station.plant.GetJointActuatorByName("l_knee_actuator").effort_limit() == np.inf


def test_collision_model_with_meshes_drake_cannot_load_suggests_contact_points(tmp_path):
    bad = '<collision><geometry><mesh filename="trunk.stl"/></geometry></collision>'
    text = biped_urdf().replace('<link name="l_thigh"><inertial>',
                                f'<link name="l_thigh">{bad}<inertial>')
    (tmp_path / "trunk.stl").write_bytes(b"\0" * 84)
    (tmp_path / "biped.urdf").write_text(text)
    with pytest.raises(ScenarioError, match=r"unsupported extension '.stl'.*or use "
                       r"robot.collision: contact_points$"):
        build(write_scenario(tmp_path, points=True, collision="model"))


def test_a_joint_group_naming_a_welded_joint_says_so(tmp_path):
    (tmp_path / "biped.urdf").write_text(biped_urdf())
    text = "{robot: {welds: [l_ankle], joint_groups: {legs: {joints: [l_ankle]}}}}"
    with pytest.raises(ScenarioError, match=r"legs.joints': unknown actuated joint 'l_ankle'"
                       r"; closest .* l_knee.*welds and fixed joints have no actuator"):
        build(write_scenario(tmp_path, points=True), text)


def test_without_the_robots_extra_the_error_says_how_to_install_it(tmp_path, monkeypatch,
                                                                   capsys):
    real = importlib.metadata.distribution

    def missing(name):
        if name == "example-robot-data":
            raise importlib.metadata.PackageNotFoundError(name)
        return real(name)

    monkeypatch.setattr(importlib.metadata, "distribution", missing)
    model = "dist://example-robot-data/cmeel.prefix/share/example-robot-data/robots/x.urdf"
    path = write_scenario(tmp_path, model=model, points=True)
    assert main(["run", path, "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"hyon: error: {path}: key 'robot.model': the Python distribution "
                   "'example-robot-data' is not installed; install it with: "
                   "pip install 'hyon[robots]'"]


def test_the_static_torques_hold_the_robot_at_rest_on_the_allocated_forces(tmp_path,
                                                                         monkeypatch):
    """M vdot = 0: gravity, the joint torques and the ground's forces (minus
    the forces f_S the robot puts on it) balance in every row, base included."""
    from pydrake.multibody.tree import JacobianWrtVariable

    from hyon.model.checks import standing as standing_checks
    from hyon.scenario.controller_config import ControllerConfig

    (tmp_path / "biped.urdf").write_text(biped_urdf())
    station = build(write_scenario(tmp_path))
    plant, robot = station.plant, station.robot
    context = plant.CreateDefaultContext()
    forces = {}
    law = standing_checks.contact_torques

    def keep_forces(J_S, f_S, *args):
        forces["f_S"] = f_S
        return law(J_S, f_S, *args)

    monkeypatch.setattr(standing_checks, "contact_torques", keep_forces)
    tau = standing_checks.static_torques(plant, context, robot.instance, robot.contact_sets,
                                         robot.joint_names, ControllerConfig())
    W = plant.world_frame()
    J_WS = np.vstack([plant.CalcJacobianTranslationalVelocity(
        context, JacobianWrtVariable.kV, plant.GetBodyByName(c.body).body_frame(), c.p_BS.T,
        W, W) for c in robot.contact_sets])
    u = np.zeros(plant.num_actuators())
    for name, value in zip(robot.joint_names, tau, strict=True):
        u[plant.GetJointActuatorByName(f"{name}_actuator").input_start()] = value
    residual = (plant.MakeActuationMatrix() @ u + plant.CalcGravityGeneralizedForces(context)
                - J_WS.T @ forces["f_S"])
    weight = plant.CalcTotalMass(context) * 9.81
    assert np.abs(residual).max() < 1e-9 * weight
    assert np.abs(tau).max() > 1.0  # the knees do carry the robot


@pytest.mark.parametrize("robot,message", [
    ({"welds": ["*thumb*"]}, r"robot.welds\[0\]': '\*thumb\*' matches no movable joint"),
    ({"welds": [""]}, r"robot.welds\[0\]': must be a joint name or pattern"),
    ({"packages": {"p": ""}}, r"robot.packages.p': give a package name and a folder"),
    ({"packages": {"p": "no/such/folder"}}, r"robot.packages.p': no such folder"),
    ({"packages": {"p": "http://example.com/x"}}, r"robot.packages.p': .* is neither a folder"),
    ({"joint_groups": {"g": {"joints": ["l_knee"], "effort_limit": -1.0}}},
     r"robot.joint_groups.g.effort_limit' must be >= 0"),
    ({"model": "package://nowhere/biped.urdf"}, r"robot.model': unknown package 'nowhere'"),
])
def test_bad_loading_keys_are_one_line_errors(tmp_path, capsys, robot, message):
    (tmp_path / "biped.urdf").write_text(biped_urdf())
    path = write_scenario(tmp_path, points=True)
    assert main(["run", path, "--quiet", "--scenario-text",
                 yaml.safe_dump({"robot": robot}, default_flow_style=True)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("hyon: error: "), err
    assert re.search(message, err[0]), err[0]


def test_mimics_of_joints_left_moving_survive_welding_others(tmp_path, notes):
    hand = (link_xml("palm", 0.2) + link_xml("jaw_a", 0.1) + link_xml("jaw_b", 0.1)
            + joint_xml("palm_joint", "trunk", "palm", "0.2 0 0")
            + joint_xml("jaw_a_joint", "palm", "jaw_a", "0.05 0 0")
            + joint_xml("jaw_b_joint", "palm", "jaw_b", "0.05 0 0",
                     extra='<mimic joint="jaw_a_joint" multiplier="-1" offset="0"/>'))
    (tmp_path / "biped.urdf").write_text(biped_urdf(hand=hand))
    path = write_scenario(tmp_path, points=True)
    station = build(path)
    assert station.plant.num_constraints() == 1  # Drake's own coupler from the file
    station = build(path, "{robot: {welds: [palm_joint]}}")
    assert station.plant.num_constraints() == 1  # re-added after the weld
    assert "palm_joint" not in station.robot.joint_names
    assert "jaw_b_joint" in station.robot.joint_names


def test_two_joints_turning_one_inertia_about_one_axis_are_both_named(tmp_path):
    """The massless palm's joint and the finger's coincide: no diagonal entry
    is zero, but the mass matrix is singular; its null space names both."""
    hand = (link_xml("palm", 0.0, 0.0) + link_xml("finger", 0.2, 0.001)
            + joint_xml("palm_joint", "trunk", "palm", "0.2 0 0")
            + joint_xml("finger_joint", "palm", "finger", "0 0 0"))
    (tmp_path / "biped.urdf").write_text(biped_urdf(hand=hand))
    path = write_scenario(tmp_path, points=True)
    with pytest.raises(ScenarioError, match=r"joints moving no inertia: palm_joint, "
                       r"finger_joint; weld them, e.g. robot.welds: \['palm_joint', "
                       r"'finger_joint'\]"):
        build(path)
    assert build(path, "{robot: {welds: [palm_joint]}}").plant.num_actuators() == 7


def test_a_material_used_before_its_definition_gets_its_colour(tmp_path, notes):
    visual = '<visual><geometry><box size="0.1 0.1 0.1"/></geometry>{}</visual><inertial>'
    text = biped_urdf().replace('<link name="trunk"><inertial>', '<link name="trunk">'
                                + visual.format('<material name="blue"/>'))
    text = text.replace('<link name="l_thigh"><inertial>', '<link name="l_thigh">' + visual.format(
        '<material name="blue"><color rgba="0 0 1 1"/></material>'))
    (tmp_path / "biped.urdf").write_text(text)
    station = build(write_scenario(tmp_path, points=True))
    assert "biped.urdf: filled in the colour of 1 materials used before their definition" \
        in notes
    assert station.plant.num_actuators() == 6


def test_a_welded_joint_holds_its_child_where_the_joint_would_at_that_angle(tmp_path):
    paths = []
    for name, posture, welds in (("free", {"l_knee": 0.5, "r_knee": 0.3}, []),
                                 ("welded", {"l_knee": 0.5}, ["?_knee"])):
        folder = tmp_path / name
        folder.mkdir()
        (folder / "biped.urdf").write_text(biped_urdf(knee_lower=0.3))
        paths.append(write_scenario(folder, points=True, initial_posture=posture, welds=welds))
    free, welded = build(paths[0]), build(paths[1])
    assert "l_knee" in free.robot.joint_names and "l_knee" not in welded.robot.joint_names
    for foot in ("l_foot", "r_foot"):  # r_knee, not given, is welded at 0.3, its limit
        poses = []
        for station in (free, welded):
            plant = station.plant
            context = plant.CreateDefaultContext()
            X_WT = plant.GetBodyByName("trunk").EvalPoseInWorld(context)
            X_WF = plant.GetBodyByName(foot).EvalPoseInWorld(context)
            poses.append(X_WT.InvertAndCompose(X_WF).GetAsMatrix4())
        np.testing.assert_allclose(poses[1], poses[0], atol=1e-12)


def test_a_bad_package_folder_in_scenario_text_is_blamed_on_scenario_text(tmp_path, capsys):
    (tmp_path / "biped.urdf").write_text(biped_urdf())
    path = write_scenario(tmp_path, points=True)
    assert main(["run", path, "--quiet", "--scenario-text",
                 "{robot: {packages: {p: no/such/folder}}}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith("hyon: error: --scenario-text: key 'robot.packages.p': no such "
                             "folder")
