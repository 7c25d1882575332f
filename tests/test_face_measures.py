"""The report with a hand on a scene face: the CoM error, the lift and tilt
figures and the feet's force tracking are the ground feet's; the face
contact's force is reported apart (``face_normal_force``); the checks before
a run count the feet alone."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
from pydrake.geometry import AddContactMaterial, ProximityProperties, Sphere
from pydrake.geometry import Box as BoxShape
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, CoulombFriction
from pydrake.multibody.tree import SpatialInertia, UnitInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from hyon.cli import main
from hyon.measure.monitor import ContactMonitor, desired_pushes
from hyon.model.checks.standing import static_torques
from tests.conftest import SCENARIOS, scenario
from tests.test_contact_faces import STAND, X_WH, hand_on_box, stand_plant  # noqa: F401


def test_a_hand_on_a_box_is_measured_apart_from_the_feet(X_WH, tmp_path):  # noqa: F811, N803
    text = json.loads(hand_on_box(X_WH, tilted=False))
    text["duration"] = 1.0
    report = tmp_path / "r.json"
    assert main(["run", str(SCENARIOS / STAND), "--quiet", "--report", str(report),
                 "--scenario-text", json.dumps(text)]) == 0
    r = json.loads(report.read_text())
    # About the feet's centre the CoM stands within a millimetre (about all
    # points, the hand's included, it would be ~0.1 m off).
    assert r["max_com_horizontal_error_m"] < 1e-3
    assert set(r["contact_bodies"]) == {"left_foot", "right_foot"}
    assert set(r["foot_force_z"]) == {"left_foot", "right_foot"}
    assert set(r["foot_force_rms_error_of_weight"]) == {"left_foot", "right_foot"}
    hand = r["face_normal_force"]["right_hand"]
    assert hand["mean_desired_N"] > 50.0
    assert abs(hand["mean_measured_N"] - hand["mean_desired_N"]) < 0.05 * hand["mean_desired_N"]


def test_the_standing_checks_count_the_feet_alone(X_WH):  # noqa: F811, N803
    sc = scenario(STAND, hand_on_box(X_WH, tilted=False))
    plant, robot = stand_plant(sc)
    assert robot.on_face == (False, False, True)
    assert [c.body for c in robot.ground_sets] == ["l_foot", "r_foot"]
    feet_plant, feet = stand_plant(scenario(STAND))
    # The static torques are those of the feet alone, as without the hand.
    np.testing.assert_allclose(
        static_torques(plant, plant.CreateDefaultContext(), robot.instance, robot.ground_sets,
                       robot.joint_names, sc.controller),
        static_torques(feet_plant, feet_plant.CreateDefaultContext(), feet.instance,
                       feet.contact_sets, feet.joint_names, sc.controller), atol=1e-9)


# A 2 kg block of 0.1 m on the contact spheres at its lower corners, resting
# on a slope of 0.4 rad (friction 1 > tan 0.4: it sticks).
SLOPE, BLOCK_KG, EDGE, RADIUS = 0.4, 2.0, 0.1, 0.005


def test_a_face_contact_is_measured_along_its_face_normal():
    """The contact monitor's figure for a face contact is the face's push
    along its normal, m g cos(theta) for a block at rest on a slope; on a
    foot it stays the vertical reaction, m g (the normal and friction parts
    together)."""
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 1e-3)
    block = plant.AddRigidBody("block", SpatialInertia(
        BLOCK_KG, np.zeros(3), UnitInertia.SolidCube(EDGE)))
    props = ProximityProperties()
    AddContactMaterial(friction=CoulombFriction(1.0, 1.0), properties=props)
    for k, (x, y) in enumerate([(1, 1), (1, -1), (-1, 1), (-1, -1)]):  # its corner spheres
        plant.RegisterCollisionGeometry(block, RigidTransform([x * EDGE / 2, y * EDGE / 2,
                                                              -EDGE / 2]),
                                        Sphere(RADIUS), f"corner{k}", props)
    X_WSlope = RigidTransform(RollPitchYaw(SLOPE, 0.0, 0.0), np.zeros(3))
    plant.RegisterCollisionGeometry(plant.world_body(), X_WSlope.multiply(
        RigidTransform([0.0, 0.0, -0.5])), BoxShape(2.0, 2.0, 1.0), "slope", props)
    plant.Finalize()
    n_W = X_WSlope.rotation().matrix()[:, 2]
    monitors = []
    for normal in (n_W, None):  # the block as a face contact, then as a foot
        robot = SimpleNamespace(instance=block.model_instance(), on_face=(normal is not None,),
                                contact_sets=[SimpleNamespace(body="block")])
        monitor = builder.AddSystem(ContactMonitor(
            plant, robot, None if normal is None else [normal]))
        builder.Connect(plant.get_contact_results_output_port(), monitor.get_input_port())
        monitors.append(monitor)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant.SetFreeBodyPose(plant.GetMyMutableContextFromRoot(context), block, RigidTransform(
        X_WSlope.rotation(), (EDGE / 2 + RADIUS - 1e-4) * n_W))
    simulator.AdvanceTo(1.0)
    face, foot = (m.get_output_port().Eval(m.GetMyContextFromRoot(context))[0]
                  for m in monitors)
    weight = BLOCK_KG * plant.gravity_field().gravity_vector()[2] * -1.0
    # At rest the contact force is the weight, exactly up to the block's
    # residual motion (3e-7 relative seen; the vertical force is 8.6 % more
    # than the normal one): tolerances 1e-4 of the weight.
    assert face == pytest.approx(weight * np.cos(SLOPE), rel=1e-4)
    assert foot == pytest.approx(weight, rel=1e-4)


def test_the_desired_push_of_a_face_is_along_its_normal():
    rng = np.random.default_rng(3)
    f_S = rng.normal(size=(3 * 6, 5))  # a foot of 4 points, a face contact of 2
    n = np.array([0.0, -np.sin(0.3), np.cos(0.3)])
    out = desired_pushes(f_S, np.array([0, 4, 6]), [None, n])
    f = f_S.reshape(6, 3, 5)
    np.testing.assert_array_equal(out[0], -f[:4, 2].sum(axis=0))  # the feet's, as before
    np.testing.assert_allclose(out[1], -(n @ f[4] + n @ f[5]), rtol=1e-14)
