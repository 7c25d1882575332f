"""Tests of the hyon_humanoid model (models/hyon_humanoid)."""

from __future__ import annotations

import importlib.util
import itertools
import math
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from pydrake.geometry import Box, Cylinder, Role, Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.framework import DiagramBuilder

REPO = Path(__file__).resolve().parents[1]
MODELS = REPO / "models"
PACKAGE_XML = MODELS / "hyon_humanoid" / "package.xml"
URDF_PATH = MODELS / "hyon_humanoid" / "hyon_humanoid.urdf"
URL = "package://hyon_humanoid/hyon_humanoid.urdf"

TOTAL_MASS = 93.7
STATURE = 1.58
HIP_HEIGHT = 0.82

CORNERS = [
    f"{side}_sole_{fb}_{io}"
    for side in ("l", "r")
    for fb in ("front", "back")
    for io in ("outer", "inner")
]

EXPECTED_JOINTS = {
    "torso_rotation": ("pelvis", "torso_link1", "z"),
    "torso_adduction": ("torso_link1", "torso_link2", "x"),
    "torso_flexion": ("torso_link2", "torso", "y"),
    "neck_rotation": ("torso", "neck_link1", "z"),
    "neck_adduction": ("neck_link1", "neck_link2", "x"),
    "neck_flexion": ("neck_link2", "head", "y"),
}
for _s in ("l", "r"):
    EXPECTED_JOINTS.update(
        {
            f"{_s}_shoulder_flexion": ("torso", f"{_s}_shoulder_link1", "y"),
            f"{_s}_shoulder_adduction": (f"{_s}_shoulder_link1", f"{_s}_shoulder_link2", "x"),
            f"{_s}_shoulder_rotation": (f"{_s}_shoulder_link2", f"{_s}_upper_arm", "z"),
            f"{_s}_elbow": (f"{_s}_upper_arm", f"{_s}_forearm", "y"),
            f"{_s}_wrist_rotation": (f"{_s}_forearm", f"{_s}_wrist_link1", "z"),
            f"{_s}_wrist_flexion": (f"{_s}_wrist_link1", f"{_s}_wrist_link2", "y"),
            f"{_s}_wrist_adduction": (f"{_s}_wrist_link2", f"{_s}_hand", "x"),
            f"{_s}_hip_rotation": ("pelvis", f"{_s}_hip_link1", "z"),
            f"{_s}_hip_adduction": (f"{_s}_hip_link1", f"{_s}_hip_link2", "x"),
            f"{_s}_hip_flexion": (f"{_s}_hip_link2", f"{_s}_thigh", "y"),
            f"{_s}_knee": (f"{_s}_thigh", f"{_s}_shank", "y"),
            f"{_s}_ankle_rotation": (f"{_s}_shank", f"{_s}_ankle_link1", "z"),
            f"{_s}_ankle_flexion": (f"{_s}_ankle_link1", f"{_s}_ankle_link2", "y"),
            f"{_s}_ankle_inversion": (f"{_s}_ankle_link2", f"{_s}_foot", "x"),
        }
    )
AXES = {"x": [1, 0, 0], "y": [0, 1, 0], "z": [0, 0, 1]}


def _load_generator():
    """Imports models/generate_humanoid.py (the models folder is not a package)."""
    name = "hyon_models_generate_humanoid"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, MODELS / "generate_humanoid.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module  # dataclasses look their module up while defining
        spec.loader.exec_module(module)
    return sys.modules[name]


class Model:
    """The parsed model in the standing posture, soles on z = 0."""

    def __init__(self) -> None:
        builder = DiagramBuilder()
        self.plant, self.scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.001)
        parser = Parser(self.plant)
        parser.package_map().AddPackageXml(str(PACKAGE_XML))
        (self.instance,) = parser.AddModelsFromUrl(URL)
        self.plant.Finalize()
        self.diagram = builder.Build()
        self.diagram_context = self.diagram.CreateDefaultContext()
        self.context = self.plant.GetMyMutableContextFromRoot(self.diagram_context)
        pelvis = self.plant.GetBodyByName("pelvis")
        sole = self.plant.GetFrameByName("l_sole")
        self.plant.SetFreeBodyPose(self.context, pelvis, RigidTransform())
        z_sole = sole.CalcPoseInWorld(self.context).translation()[2]
        self.plant.SetFreeBodyPose(self.context, pelvis, RigidTransform([0.0, 0.0, -z_sole]))

    def world(self, frame_name: str) -> np.ndarray:
        frame = self.plant.GetFrameByName(frame_name)
        return frame.CalcPoseInWorld(self.context).translation()

    def geometries(self, role: Role) -> list:
        """(body, X_WG, shape) for every geometry with ``role``."""
        inspector = self.scene_graph.model_inspector()
        result = []
        for geometry_id in inspector.GetAllGeometryIds(role):
            body = self.plant.GetBodyFromFrameId(inspector.GetFrameId(geometry_id))
            X_WB = self.plant.EvalBodyPoseInWorld(self.context, body)
            X_WG = X_WB @ inspector.GetPoseInFrame(geometry_id)
            result.append((body, X_WG, inspector.GetShape(geometry_id)))
        return result


@pytest.fixture(scope="module")
def model() -> Model:
    return Model()


def _highest_point(X_WG: RigidTransform, shape) -> float:
    """Largest world z of a box, cylinder or sphere."""
    R = X_WG.rotation().matrix()
    z = X_WG.translation()[2]
    if isinstance(shape, Sphere):
        return z + shape.radius()
    if isinstance(shape, Box):
        half = np.array([shape.width(), shape.depth(), shape.height()]) / 2
        return z + float(np.abs(R[2]) @ half)
    if isinstance(shape, Cylinder):
        a_z = abs(R[2, 2])
        return z + a_z * shape.length() / 2 + shape.radius() * math.sqrt(max(0.0, 1 - a_z**2))
    raise AssertionError(f"unexpected visual shape {shape}")


# (1) The committed file is the generator's output.
def test_committed_urdf_matches_generator():
    generator = _load_generator()
    assert URDF_PATH.read_text() == generator.generate_urdf(), (
        "models/hyon_humanoid/hyon_humanoid.urdf is out of date; "
        "run python models/generate_humanoid.py"
    )


def test_generator_check_mode():
    assert _load_generator().main(["--check"]) == 0


# (2) Parsing, joints, actuators, mass, floating base.
def test_package_resolves_from_folder():
    plant_parser = Parser(AddMultibodyPlantSceneGraph(DiagramBuilder(), 0.001)[0])
    plant_parser.package_map().PopulateFromFolder(str(MODELS))
    assert Path(plant_parser.package_map().GetPath("hyon_humanoid")).resolve() == (
        PACKAGE_XML.parent.resolve()
    )
    assert len(plant_parser.AddModelsFromUrl(URL)) == 1


def test_joints_and_actuators(model):
    plant = model.plant
    joints = [plant.get_joint(i) for i in plant.GetJointIndices(model.instance)]
    revolute = [j for j in joints if j.type_name() == "revolute"]
    assert len(revolute) == 34
    assert {j.name() for j in revolute} == set(EXPECTED_JOINTS)
    for joint in revolute:
        parent, child, axis = EXPECTED_JOINTS[joint.name()]
        assert joint.parent_body().name() == parent
        assert joint.child_body().name() == child
        np.testing.assert_array_equal(joint.revolute_axis(), AXES[axis])
    assert plant.num_actuators() == 34
    actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices()]
    assert {a.name() for a in actuators} == {f"{j.name()}_actuator" for j in revolute}
    for actuator in actuators:
        assert actuator.name() == f"{actuator.joint().name()}_actuator"


def test_total_mass(model):
    mass = model.plant.CalcTotalMass(model.context)
    assert mass == pytest.approx(TOTAL_MASS, rel=1e-6)


def test_floating_base_is_pelvis(model):
    plant = model.plant
    pelvis = plant.GetBodyByName("pelvis")
    assert plant.GetFloatingBaseBodies() == {pelvis.index()}
    assert pelvis.is_floating_base_body()


def test_inertias_are_taken_as_written(model):
    """Drake replaces invalid inertias with a warning; every body must keep its own."""
    root = ET.parse(URDF_PATH).getroot()
    links = root.findall("link")
    assert len(links) == model.plant.num_bodies() - 1  # all but the world body
    for link in links:
        inertial = link.find("inertial")
        mass = float(inertial.find("mass").get("value"))
        p_BoBcm = np.array([float(v) for v in inertial.find("origin").get("xyz").split()])
        i = {k: float(v) for k, v in inertial.find("inertia").attrib.items()}
        I_Bcm = np.array(
            [
                [i["ixx"], i["ixy"], i["ixz"]],
                [i["ixy"], i["iyy"], i["iyz"]],
                [i["ixz"], i["iyz"], i["izz"]],
            ]
        )
        body = model.plant.GetBodyByName(link.get("name"))
        M_BBo: SpatialInertia = body.default_spatial_inertia()
        assert M_BBo.IsPhysicallyValid()
        assert M_BBo.get_mass() == pytest.approx(mass, rel=1e-12)
        np.testing.assert_allclose(M_BBo.get_com(), p_BoBcm, atol=1e-12)
        M_BBcm = M_BBo.Shift(p_BoBcm)
        np.testing.assert_allclose(
            M_BBcm.CalcRotationalInertia().CopyToFullMatrix3(), I_Bcm, atol=1e-12
        )
        assert min(np.linalg.eigvalsh(I_Bcm)) > 0


def test_mass_matrix_is_positive_definite(model):
    M = model.plant.CalcMassMatrix(model.context)
    assert min(np.linalg.eigvalsh(M)) > 1e-5


# (3) Standing geometry.
def test_sole_corners_on_ground(model):
    for name in CORNERS:
        assert model.plant.GetFrameByName(name).body().name() == f"{name[0]}_foot"
        assert abs(model.world(name)[2]) < 1e-9


def test_soles_are_rectangles(model):
    centres = {}
    for side, outward in (("l", 1.0), ("r", -1.0)):
        p = {
            f"{fb}_{io}": model.world(f"{side}_sole_{fb}_{io}")
            for fb, io in itertools.product(("front", "back"), ("outer", "inner"))
        }
        for io in ("outer", "inner"):
            np.testing.assert_allclose(p[f"front_{io}"] - p[f"back_{io}"], [0.22, 0, 0], atol=1e-9)
        for fb in ("front", "back"):
            np.testing.assert_allclose(
                p[f"{fb}_outer"] - p[f"{fb}_inner"], [0, outward * 0.10, 0], atol=1e-9
            )
        centre = np.mean(list(p.values()), axis=0)
        np.testing.assert_allclose(model.world(f"{side}_sole"), centre, atol=1e-9)
        centres[side] = centre
    np.testing.assert_allclose(centres["l"] - centres["r"], [0, 0.20, 0], atol=1e-9)


def test_sole_rectangle_relative_to_ankle(model):
    for side in ("l", "r"):
        ankle = model.plant.GetJointByName(f"{side}_ankle_flexion")
        p_ankle = ankle.frame_on_child().CalcPoseInWorld(model.context).translation()
        front = model.world(f"{side}_sole_front_outer")
        back = model.world(f"{side}_sole_back_outer")
        assert front[0] - p_ankle[0] == pytest.approx(0.15, abs=1e-9)
        assert back[0] - p_ankle[0] == pytest.approx(-0.07, abs=1e-9)
        assert model.world(f"{side}_sole")[1] == pytest.approx(p_ankle[1], abs=1e-9)
        assert p_ankle[2] == pytest.approx(0.08, abs=0.01)


def test_height_and_hip_height(model):
    top = max(
        _highest_point(X_WG, shape) for _, X_WG, shape in model.geometries(Role.kIllustration)
    )
    assert top == pytest.approx(STATURE, abs=0.01)
    for side in ("l", "r"):
        hip = model.plant.GetJointByName(f"{side}_hip_flexion")
        p_hip = hip.frame_on_child().CalcPoseInWorld(model.context).translation()
        assert p_hip[2] == pytest.approx(HIP_HEIGHT, abs=0.01)
        assert abs(p_hip[1]) == pytest.approx(0.10, abs=1e-9)


def test_centre_of_mass_over_support(model):
    p_com = model.plant.CalcCenterOfMassPositionInWorld(model.context)
    corners = np.array([model.world(name) for name in CORNERS])
    assert corners[:, 0].min() < p_com[0] < corners[:, 0].max()
    assert corners[:, 1].min() < p_com[1] < corners[:, 1].max()
    assert abs(p_com[1]) < 1e-9


# (4) Collision geometry: one small sphere per sole corner, nothing else.
def test_collision_geometry_is_corner_spheres(model):
    geometries = model.geometries(Role.kProximity)
    assert len(geometries) == 8
    unmatched = set(CORNERS)
    for body, X_WG, shape in geometries:
        assert isinstance(shape, Sphere)
        assert shape.radius() == pytest.approx(0.005, abs=1e-12)
        p = X_WG.translation()
        assert p[2] - shape.radius() == pytest.approx(0.0, abs=1e-9)
        match = [n for n in unmatched if np.allclose(model.world(n)[:2], p[:2], atol=1e-9)]
        assert len(match) == 1
        assert body.name() == f"{match[0][0]}_foot"
        unmatched.remove(match[0])
    assert not unmatched
    inspector = model.scene_graph.model_inspector()
    assert inspector.NumGeometriesWithRole(Role.kProximity) == 8


# (5) Limits.
def test_joint_limits_are_finite(model):
    plant = model.plant
    for index in plant.GetJointIndices(model.instance):
        joint = plant.get_joint(index)
        if joint.type_name() != "revolute":
            continue
        lower, upper = joint.position_lower_limits()[0], joint.position_upper_limits()[0]
        assert math.isfinite(lower) and math.isfinite(upper), joint.name()
        assert lower < 0.0 < upper, joint.name()  # the standing posture is inside
        v_lo, v_hi = joint.velocity_lower_limits()[0], joint.velocity_upper_limits()[0]
        assert math.isfinite(v_lo) and math.isfinite(v_hi) and v_lo < 0 < v_hi, joint.name()
        assert joint.default_damping() > 0, joint.name()
    for index in plant.GetJointActuatorIndices():
        actuator = plant.get_joint_actuator(index)
        assert math.isfinite(actuator.effort_limit()) and actuator.effort_limit() > 0


def test_knee_flexes_positive(model):
    knee = model.plant.GetJointByName("l_knee")
    assert knee.position_lower_limits()[0] < 0.1
    assert knee.position_upper_limits()[0] > 2.0
