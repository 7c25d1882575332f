"""The one model loader (hyon.model.loader.load_robot) behind ``hyon run``
and ``hyon robot``: a package:// name nothing maps is found from a folder of
that name above the model, else from the installed Python distribution of
that name, in both, and each says so in one note."""

from __future__ import annotations

import importlib.metadata
import shutil

import numpy as np
import pytest
import yaml
from pydrake.geometry import Role
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.framework import DiagramBuilder

from hyon.cli import main
from hyon.model.loader import SURVEY, LoadOptions, load_robot
from hyon.scenario.errors import ScenarioError
from hyon.scenario.loading import load_scenario
from hyon.scenario.schema import Robot
from hyon.sim.run import run
from tests.conftest import NEEDS_ROBOTS, SCENARIOS
from tests.robot_models import biped_urdf, build, write_scenario

G1 = "cmeel.prefix/share/example-robot-data/robots/g1_description/urdf/g1_29dof_rev_1_0.urdf"
TRIANGLE = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"



def _vendor_biped(tmp_path):
    """A biped whose trunk mesh is ``package://vendor_pkg/...``, the model in
    ``vendor_pkg/urdf`` and no package.xml anywhere."""
    meshes = tmp_path / "vendor_pkg" / "meshes"
    meshes.mkdir(parents=True)
    (meshes / "trunk.obj").write_text(TRIANGLE)
    (tmp_path / "vendor_pkg" / "urdf").mkdir()
    model = tmp_path / "vendor_pkg" / "urdf" / "biped.urdf"
    model.write_text(biped_urdf(mesh="package://vendor_pkg/meshes/trunk.obj"))
    return model


def _plant():
    return AddMultibodyPlant(MultibodyPlantConfig(time_step=0.001), DiagramBuilder())[0]


def test_a_package_is_found_from_the_folder_of_its_name_above_the_model(tmp_path):
    model = _vendor_biped(tmp_path)
    robot = Robot(model=str(model), floating_base="trunk")
    loaded = load_robot(_plant(), robot, tmp_path, "test", LoadOptions(log_notes=False))
    folder = tmp_path / "vendor_pkg"
    assert loaded.packages["vendor_pkg"] == str(folder)
    assert loaded.package_names == ["vendor_pkg"]
    assert f"package vendor_pkg: the folder above the model named so ({folder})" \
        in loaded.notes


def test_the_survey_and_a_run_load_the_same_robot(tmp_path):
    """One sequence: the same joints, actuators and effort limits; the
    survey reads every body's soles and drops all of the model's collision."""
    model = _vendor_biped(tmp_path)
    station = build(write_scenario(tmp_path, model="vendor_pkg/urdf/biped.urdf"))
    plant, scene_graph = AddMultibodyPlant(MultibodyPlantConfig(time_step=0.001),
                                           DiagramBuilder())
    surveyed = load_robot(plant, Robot(model=str(model)), tmp_path, "test", SURVEY)
    plant.Finalize()

    def actuators(plant):
        return {plant.get_joint_actuator(a).joint().name():
                plant.get_joint_actuator(a).effort_limit()
                for a in plant.GetJointActuatorIndices()}

    assert actuators(surveyed.plant) == actuators(station.plant)
    assert surveyed.plant.num_bodies() == station.plant.num_bodies()
    np.testing.assert_allclose(surveyed.sole_points["l_foot"],
                               station.robot.contact_sets[0].p_BS, atol=1e-12)
    assert surveyed.sole_points["trunk"] is None
    assert not scene_graph.model_inspector().GetAllGeometryIds(Role.kProximity)


def test_a_package_nothing_maps_is_one_error_naming_how_to_map_it(tmp_path, capsys):
    (tmp_path / "biped.urdf").write_text(biped_urdf(mesh="package://nowhere-hyon/m/t.obj"))
    with pytest.raises(ScenarioError, match=r"uses unknown packages nowhere-hyon; map each "
                       r"in robot.packages \(a folder or dist://DISTRIBUTION/PATH\)$"):
        build(write_scenario(tmp_path, points=True))
    assert main(["robot", str(tmp_path / "biped.urdf")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].endswith("uses unknown packages nowhere-hyon; give each "
                                             "as --package NAME=FOLDER (or "
                                             "NAME=dist://DISTRIBUTION/PATH)"), err


@NEEDS_ROBOTS
def test_a_copy_of_a_packaged_model_finds_its_package_installed_and_stands(tmp_path, notes,
                                                                         capsys):
    """The G1's URDF copied out of example-robot-data, its meshes still
    ``package://example-robot-data/...``, and the shipped g1.yaml without
    robot.packages: the package is the installed distribution's folder."""
    installed = importlib.metadata.distribution("example-robot-data").locate_file(G1)
    shutil.copy(installed, tmp_path / "g1.urdf")
    data = yaml.safe_load((SCENARIOS / "robots" / "g1.yaml").read_text())
    del data["robot"]["packages"]
    data["robot"]["model"] = "g1.urdf"
    path = tmp_path / "g1.yaml"
    path.write_text(yaml.safe_dump(data))
    scenario = load_scenario(path, "{duration: 1.0}")
    report = run(scenario=scenario, base_dir=tmp_path, where=str(path), progress=False).report
    assert not report["fell"], report["fall_reason"]
    assert report["sim_time_s"] == pytest.approx(1.0)
    assert report["max_com_horizontal_error_m"] < 0.005
    found = [n for n in notes if n.startswith("package example-robot-data:")]
    assert found == ["package example-robot-data: the installed distribution "
                     "example-robot-data (dist://example-robot-data/cmeel.prefix/share/"
                     "example-robot-data)"]
    # hyon robot finds it the same way and says so in the same line
    assert main(["robot", str(tmp_path / "g1.urdf")]) == 0
    assert f"loader: {found[0]}" in capsys.readouterr().out.splitlines()
