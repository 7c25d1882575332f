"""Contacts on a scene face (``robot.contacts[i].face``): the face's normal
and pyramid, the keys' errors, and the controller with the shipped humanoid's
right hand on a box beside its feet: the whole-wrench allocation's forces
hold the robot statically, and with the hand inactive the feet take today's
law bit for bit."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable

from hyon.cli import main
from hyon.model.loader import add_robot, finalize_robot
from hyon.scenario.schema import FACE_SIDES, SceneBox
from hyon.sim.controller import make_controller
from hyon.sim.support import contact_pyramids, face_axes
from systems.allocation.allocator import Allocator, allocate
from systems.allocation.feasible import AllocationKind
from systems.allocation.wrench.request import allocate_any_normals
from systems.balancer import Balancer, balancer_user_force, support_center
from systems.cop_clamp import CopClamp, desired_gaf_and_cop
from tests.conftest import SCENARIOS, scenario

STAND = "stand.yaml"
RADIUS = 0.005  # the contact spheres', stand.yaml's default
# The right hand's box (0.08 x 0.03 x 0.16 m, hanging below its frame): the
# corners of its lower face.
CORNERS = np.array([[x, y, -0.16] for x in (-0.04, 0.04) for y in (-0.015, 0.015)])
BOX_SIZE = np.array([0.2, 0.1, 0.3])
FEET = yaml.safe_load((SCENARIOS / STAND).read_text())["robot"]["contacts"]


def stand_plant(sc, where: str = STAND):
    plant = MultibodyPlant(0.0)
    instance = add_robot(plant, sc.robot, SCENARIOS, where)
    plant.Finalize()
    return plant, finalize_robot(plant, sc.robot, instance, where, sc.controller)


@pytest.fixture(scope="module")
def X_WH() -> RigidTransform:  # noqa: N802 (monogram notation)
    """The right hand's pose in stand.yaml's initial posture."""
    plant, _ = stand_plant(scenario(STAND))
    return plant.GetBodyByName("r_hand").EvalPoseInWorld(plant.CreateDefaultContext())


def hand_on_box(X_WH: RigidTransform, tilted: bool, face: dict | None = None) -> str:
    """stand.yaml's feet and the right hand on the +z face of a box whose top
    is at the hand's height: level, under the corners' lowest point (the
    hand's points then level with it, below the tilted hand by up to 3 cm),
    or turned with the hand, its four corners on the face."""
    if tilted:
        p_BS = CORNERS
        center = X_WH.multiply(np.array([0.0, 0.0, -0.16 - RADIUS - BOX_SIZE[2] / 2]))
        rpy = RollPitchYaw(X_WH.rotation()).vector()
    else:
        p_W = X_WH.multiply(CORNERS.T).T
        p_W[:, 2] = p_W[:, 2].min()
        p_BS = X_WH.inverse().multiply(p_W.T).T
        center = p_W.mean(axis=0) - [0.0, 0.0, RADIUS + BOX_SIZE[2] / 2]
        rpy = np.zeros(3)
    hand = {"name": "right_hand", "body": "r_hand",
            "points": [{"p_BS": p.tolist()} for p in p_BS],
            "face": {"box": "rest", "side": "+z", **(face or {})}}
    return json.dumps({"robot": {"contacts": [*FEET, hand]},
                       "scene": {"boxes": [{"name": "rest", "size": BOX_SIZE.tolist(),
                                            "center": center.tolist(), "rpy": rpy.tolist()}]}})


def test_a_face_gives_its_points_its_normal_and_edges():
    box = SceneBox(name="wall", size=[0.1, 2.0, 2.0], center=[0.5, 0.0, 1.0],
                   rpy=[0.3, -0.2, 1.1])
    R_WBox = RollPitchYaw(box.rpy).ToRotationMatrix().matrix()
    for side in FACE_SIDES:
        n, t1, t2 = face_axes(box, side)
        sign = 1.0 if side[0] == "+" else -1.0
        np.testing.assert_allclose(n, sign * R_WBox[:, "xyz".index(side[1])], atol=1e-15)
        np.testing.assert_allclose(np.array([n, t1, t2]) @ np.array([n, t1, t2]).T,
                                   np.eye(3), atol=1e-15)
        np.testing.assert_allclose(np.cross(t1, t2), n, atol=1e-15)
    level = SceneBox(name="table")
    np.testing.assert_array_equal(face_axes(level, "+z"), np.eye(3)[[2, 0, 1]])
    np.testing.assert_array_equal(face_axes(level, "-x")[0], [-1.0, 0.0, 0.0])


def test_the_scenarios_contacts_give_the_allocator_its_pyramids(X_WH):
    for face, mu in (({}, 0.8), ({"friction": 0.3}, 0.3)):  # default: the feet's
        sc = scenario(STAND, hand_on_box(X_WH, tilted=True, face=face))
        _, robot = stand_plant(sc)
        pyramids, ground = contact_pyramids(sc, robot)
        np.testing.assert_array_equal(ground, [True] * 8 + [False] * 4)
        np.testing.assert_array_equal(pyramids.mu, [0.8] * 8 + [mu] * 4)
        np.testing.assert_array_equal(pyramids.n_W[:8], np.tile([0.0, 0.0, 1.0], (8, 1)))
        np.testing.assert_array_equal(pyramids.t1_W[:8], np.tile([1.0, 0.0, 0.0], (8, 1)))
        np.testing.assert_allclose(pyramids.n_W[8:], np.tile(
            X_WH.rotation().matrix()[:, 2], (4, 1)), atol=1e-12)


@pytest.mark.parametrize("change, words", [
    ({"box": "desk"}, "key 'robot.contacts[2].face.box': unknown box 'desk': the name of a "
                      "scene.boxes entry; valid choices: rest"),
    ({"box": ""}, "key 'robot.contacts[2].face.box': is required"),
    ({"side": "+w"}, "key 'robot.contacts[2].face.side' is '+w'; valid choices: "
                     "+x, +y, +z, -x, -y, -z"),
    ({"friction": -0.1}, "key 'robot.contacts[2].face.friction' must be >= 0"),
    ({"corner": 1}, "unknown key 'robot.contacts[2].face.corner'"),
    ("{controller: {allocation: pseudo_inverse}}",
     "key 'controller.allocation': is 'pseudo_inverse', the paper's rule for feet on the "
     "ground, but robot.contacts[2] ('right_hand') presses on a scene face; valid choices "
     "with a face: feasible"),
    ("{controller: {stepping: {enabled: true}}}", "key 'controller.stepping.enabled'"),
])
def test_bad_faces_are_one_line(X_WH, tmp_path, capsys, change, words):
    text = hand_on_box(X_WH, tilted=False)
    if isinstance(change, dict):
        data = json.loads(text)
        data["robot"]["contacts"][2]["face"].update(change)
        text = json.dumps(data)
    else:
        data = {**json.loads(text), **yaml.safe_load(change)}
        text = json.dumps(data)
    report = tmp_path / "r.json"
    code = main(["run", str(SCENARIOS / STAND), "--quiet", "--report", str(report),
                 "--scenario-text", text])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("hyon: error: "), err
    assert words in err[0], err[0]
    assert not report.exists()


# The box level or turned with the hand, the face's friction (the feet's 0.8
# by default) and the allocation status: at 0.1 and 0 the hand's pyramids bind.
CASES = {"level": (False, {}, AllocationKind.CLOSED_FORM),
         "tilted": (True, {}, AllocationKind.CLOSED_FORM),
         "tilted, mu 0.1": (True, {"friction": 0.1}, AllocationKind.CONSTRAINED),
         "level, frictionless": (False, {"friction": 0.0}, AllocationKind.CONSTRAINED)}


@pytest.fixture(scope="module", params=sorted(CASES))
def hand_controller(request, X_WH):
    """The scenario, the controller and its Context at the initial posture at
    rest, with the right hand on the box."""
    where = f"hand on a box ({request.param})"
    tilted, face, kind = CASES[request.param]
    sc = scenario(STAND, hand_on_box(X_WH, tilted, face))
    plant, robot = stand_plant(sc, where)
    controller = make_controller(sc, robot, SCENARIOS, where)
    context = controller.CreateDefaultContext()
    # The posture's CoM is 14 um off the feet's centre (its angles' rounding):
    # without the balancer's gains the desired GAF is the weight exactly.
    controller.stage("balancer").set_gains(
        controller.GetMutableSubsystemContext(controller.stage("balancer"), context), 0.0, 0.0)
    x = plant.GetPositionsAndVelocities(plant.CreateDefaultContext())
    controller.get_state_input_port().FixValue(context, x)
    return sc, controller, context, x, kind


def test_the_hands_forces_hold_the_robot_statically(hand_controller):
    sc, controller, context, x, kind = hand_controller
    plant = controller.plant
    ctx = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(ctx, x)
    clamp = controller.stage("cop_clamp")
    f_P = clamp.get_desired_gaf_output_port().Eval(controller.GetSubsystemContext(clamp, context))
    r_P = controller.get_desired_cop_output_port().Eval(context)
    f_S = controller.get_contact_forces_output_port().Eval(context).reshape(-1, 3)
    tau = controller.get_desired_torque_output_port().Eval(context)
    assert np.all(controller.get_faults_output_port().Eval(context) == 0.0)
    m_g = controller.mass * 9.81
    np.testing.assert_allclose(f_P, [0.0, 0.0, -m_g], rtol=1e-15)

    # The points, their pyramids, and the CoM, from the controller's own plant.
    _, robot = stand_plant(sc)
    pyramids, ground = contact_pyramids(sc, robot)
    W, kV = plant.world_frame(), JacobianWrtVariable.kV
    frames = [plant.GetBodyByName(c.body).body_frame() for c in robot.contact_sets]
    p_WS = np.vstack([plant.CalcPointsPositions(ctx, f, c.p_BS.T, W).T
                      for f, c in zip(frames, robot.contact_sets, strict=True)])
    J_WS = np.vstack([plant.CalcJacobianTranslationalVelocity(ctx, kV, f, c.p_BS.T, W, W)
                      for f, c in zip(frames, robot.contact_sets, strict=True)])
    p_WC = plant.CalcCenterOfMassPositionInWorld(ctx)

    # The CoP is the feet's: D.6 and D.9 over the feet's points alone.
    feet_f_P, feet_r_P, _ = desired_gaf_and_cop(np.zeros(3), p_WC, p_WS[ground],
                                                controller.mass, plant.gravity_field()
                                                .gravity_vector(), sc.controller.cop_margin)
    np.testing.assert_array_equal(r_P, feet_r_P)
    np.testing.assert_array_equal(f_P, feet_f_P)

    # Push-only, inside each pyramid, the hand carrying a share of the weight.
    n, t1, t2, mu = pyramids
    push = np.einsum("ij,ij->i", f_S, n)
    tol = 1e-9 * m_g
    assert np.all(push <= tol)
    assert np.all(np.abs(np.einsum("ij,ij->i", f_S, t1)) <= -mu * push + tol)
    assert np.all(np.abs(np.einsum("ij,ij->i", f_S, t2)) <= -mu * push + tol)
    assert push[~ground].sum() < -0.05 * m_g
    status = controller.get_allocation_status_output_port().Eval(context)
    assert status[0] == kind and status[2] == pytest.approx(push.max(), rel=1e-12)

    # The whole wrench: f_P, and about the CoM the moment f_P has at r_P (the
    # request: zero, without the trunk term).
    N_C = np.cross(r_P - p_WC, f_P)
    assert np.abs(N_C).max() < 1e-12 * m_g
    np.testing.assert_allclose(f_S.sum(axis=0), f_P, rtol=0.0, atol=1e-9 * m_g)
    length = np.sqrt(((p_WS - p_WC) ** 2).sum(axis=1).mean())
    np.testing.assert_allclose(np.cross(p_WS - p_WC, f_S).sum(axis=0), N_C, rtol=0.0,
                               atol=1e-9 * m_g * length)

    # At rest in the initial posture eq (25) is J_S^T f_S (no damping, the
    # posture springs at their rest angles): with the reactions -f_S at the
    # points, every row of the floating base and the joints is in balance.
    B = plant.MakeActuationMatrix()
    tau_g = plant.CalcGravityGeneralizedForces(ctx)
    residual = tau_g + B @ tau - J_WS.T @ f_S.reshape(-1)
    assert np.abs(residual).max() < 1e-9 * np.abs(tau_g).max()


def test_feet_alone_take_todays_law_and_a_face_the_whole_wrench(hand_controller):
    """The allocator stage alone: with the hand's points inactive, today's
    allocation bit for bit; with them active, the whole wrench."""
    sc, controller, context, _, _ = hand_controller
    _, robot = stand_plant(sc)
    pyramids, ground = contact_pyramids(sc, robot)
    c = sc.controller
    alpha = len(ground)
    stage = Allocator(alpha, c.allocation, c.friction_coefficient, pyramids=pyramids,
                      ground=ground)
    feet_only = Allocator(alpha, c.allocation, c.friction_coefficient)
    assert stage.HasInputPort("com_position") and not feet_only.HasInputPort("com_position")
    rng = np.random.default_rng(4)
    kinematics = controller.stage("kinematics")
    p_WS = kinematics.get_contact_positions_output_port().Eval(
        controller.GetSubsystemContext(kinematics, context)).reshape(-1, 3)
    p_WC = kinematics.get_com_position_output_port().Eval(
        controller.GetSubsystemContext(kinematics, context))
    for _ in range(5):
        f_P = np.array([*rng.normal(scale=60.0, size=2), -900.0])
        r_P = np.array([*(p_WC[:2] + rng.normal(scale=0.02, size=2)), p_WS[ground, 2].mean()])
        for active in (ground.astype(float), np.ones(alpha)):
            ctx = stage.CreateDefaultContext()
            for port, value in (("desired_gaf", f_P), ("desired_cop", r_P),
                                ("contact_positions", p_WS.reshape(-1)),
                                ("active_contacts", active), ("com_position", p_WC)):
                stage.GetInputPort(port).FixValue(ctx, value)
            f_S = stage.get_contact_forces_output_port().Eval(ctx).reshape(-1, 3)
            status = stage.get_allocation_status_output_port().Eval(ctx)
            if active.all():
                want, kind, worst, commanded, _ = allocate_any_normals(p_WS, pyramids, p_WC, f_P,
                                                                    r_P)
                np.testing.assert_array_equal(status, [kind, worst, commanded])
                np.testing.assert_array_equal(f_S, want)
            else:
                want, kind, worst = allocate(c.allocation, p_WS[ground], f_P, r_P,
                                             c.friction_coefficient)
                np.testing.assert_array_equal(f_S[ground], want)
                np.testing.assert_array_equal(f_S[~ground], 0.0)
                np.testing.assert_array_equal(status, [kind, worst, f_S[:, 2].max()])


def test_the_cop_clamp_and_the_balancer_keep_to_the_feet():
    """With a face contact the support polygon, the ground height and the CoM
    target are the active feet's; with no foot active, all active points'."""
    rng = np.random.default_rng(7)
    feet = np.c_[rng.uniform(-0.1, 0.1, (8, 2)), np.zeros(8)]
    hand = np.array([[0.4, -0.3, 0.6]] * 2) + [[0.0, 0.0, 0.0], [0.05, 0.0, 0.0]]
    p_WS = np.vstack([feet, hand])
    ground = np.array([True] * 8 + [False] * 2)
    p_WC, v_WC = np.array([0.03, 0.02, 0.9]), np.array([0.1, -0.2, 0.0])
    mass, kp, kd = 90.0, 50.0, 10.0
    f_u = np.array([40.0, 90.0, 0.0])
    clamp = CopClamp(mass, np.array([0.0, 0.0, -9.81]), 10, 0.01, ground=ground)
    balancer = Balancer(mass, 10, kp, kd, ground=ground)
    for active, points in ((np.ones(10), ground), (ground.astype(float), ground),
                           (~ground * 1.0, ~ground)):
        ctx = clamp.CreateDefaultContext()
        for port, value in (("user_force", f_u), ("com_position", p_WC),
                            ("contact_positions", p_WS.reshape(-1)), ("active_contacts", active)):
            clamp.GetInputPort(port).FixValue(ctx, value)
        f_P, r_P, _ = desired_gaf_and_cop(f_u, p_WC, p_WS[points], mass, [0.0, 0.0, -9.81], 0.01)
        np.testing.assert_array_equal(clamp.get_desired_gaf_output_port().Eval(ctx), f_P)
        np.testing.assert_array_equal(clamp.get_desired_cop_output_port().Eval(ctx), r_P)
        ctx = balancer.CreateDefaultContext()
        for port, value in (("com_position", p_WC), ("com_velocity", v_WC),
                            ("contact_positions", p_WS.reshape(-1)),
                            ("com_target_weights", active)):
            balancer.GetInputPort(port).FixValue(ctx, value)
        want = balancer_user_force(p_WC, v_WC, support_center(p_WS[points]), mass, kp, kd)
        np.testing.assert_allclose(balancer.get_user_force_output_port().Eval(ctx), want,
                                   rtol=1e-14, atol=1e-12)
