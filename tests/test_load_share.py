"""A face contact's load share and tangential weight (``face.share``,
``face.tangential_weight``): with the shipped humanoid's right hand on a box
beside its feet at rest, the hand carries exactly its share of the weight,
and the tangential weight stops the least-norm forces from squeezing the
robot between hand and feet; the whole wrench is produced either way."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hyon.cli import main
from hyon.model.checks.standing import static_torques
from hyon.sim.controller import make_controller
from hyon.sim.support import contact_pyramids, face_allocation
from systems.allocation.wrench.whole_wrench import (
    LoadShare,
    pyramids_from_normals,
    whole_wrench_allocation,
)
from tests.conftest import SCENARIOS, scenario
from tests.test_contact_faces import STAND, X_WH, hand_on_box, stand_plant  # noqa: F401


def forces_at_rest(X_WH_hand, face: dict) -> tuple[np.ndarray, float]:  # noqa: N803
    """f_S (12, 3) at rest in the initial posture (the balancer's gains
    zeroed, as in tests/test_contact_faces.py), and the weight m g."""
    sc = scenario(STAND, hand_on_box(X_WH_hand, tilted=False, face=face))
    plant, robot = stand_plant(sc)
    controller = make_controller(sc, robot, SCENARIOS, "hand")
    context = controller.CreateDefaultContext()
    controller.stage("balancer").set_gains(
        controller.GetMutableSubsystemContext(controller.stage("balancer"), context), 0.0, 0.0)
    controller.get_state_input_port().FixValue(
        context, plant.GetPositionsAndVelocities(plant.CreateDefaultContext()))
    assert np.all(controller.get_faults_output_port().Eval(context) == 0.0)
    f_S = controller.get_contact_forces_output_port().Eval(context).reshape(-1, 3)
    return f_S, controller.mass * 9.81


def test_the_share_is_carried_and_the_squeeze_is_gone(X_WH):  # noqa: F811, N803
    squeeze = {}
    for weight in (1.0, 100.0):
        f_S, m_g = forces_at_rest(X_WH, {"share": 0.2, "tangential_weight": weight})
        hand = f_S[8:].sum(axis=0)
        assert -hand[2] == pytest.approx(0.2 * m_g, rel=1e-12)
        np.testing.assert_allclose(f_S.sum(axis=0), [0.0, 0.0, -m_g], atol=1e-9 * m_g)
        squeeze[weight] = np.linalg.norm(hand[:2])
    # Measured: 86.5 N across the box at weight 1, 12.2 N at 100.
    assert squeeze[1.0] > 80.0 and squeeze[100.0] < 15.0


def test_tangential_weights_keep_the_wrench_and_the_pyramids():
    # Two soles' corners, and a hand on a face turned 0.64 rad toward the robot.
    feet = np.array([[x, y, 0.0] for y in (0.1, -0.1) for x in (0.15, -0.07)
                     for y in (y - 0.05, y + 0.05)])
    hand = np.array([[0.4, -0.3, 0.6], [0.45, -0.3, 0.6], [0.4, -0.25, 0.62]])
    p_WS = np.vstack([feet, hand])
    n = np.vstack([np.tile([0.0, 0.0, 1.0], (8, 1)), np.tile([0.0, 0.6, 0.8], (3, 1))])
    pyramids = pyramids_from_normals(n, 0.8)
    p_WC, f_P = np.array([0.02, -0.05, 0.9]), np.array([20.0, -30.0, -900.0])
    N_C = np.array([5.0, -3.0, 1.0])
    shares = [LoadShare((8, 9, 10), 0.25)]
    plain = whole_wrench_allocation(p_WS, pyramids, p_WC, f_P, N_C, shares=shares)
    same = whole_wrench_allocation(p_WS, pyramids, p_WC, f_P, N_C, shares=shares,
                                   tangential_weights=np.ones(11))
    np.testing.assert_array_equal(same.f_S, plain.f_S)  # ones: the law as before
    c = np.r_[np.ones(8), np.full(3, 100.0)]
    heavy = whole_wrench_allocation(p_WS, pyramids, p_WC, f_P, N_C, shares=shares,
                                    tangential_weights=c)
    for result in (plain, heavy):
        f = result.f_S
        np.testing.assert_allclose(f.sum(axis=0), f_P, atol=1e-9 * 900.0)
        np.testing.assert_allclose(np.cross(p_WS - p_WC, f).sum(axis=0), N_C, atol=1e-8 * 900.0)
        push = np.einsum("ij,ij->i", f, pyramids.n_W)
        assert np.sum(push[8:]) == pytest.approx(0.25 * f_P[2], rel=1e-12)
        for t in (pyramids.t1_W, pyramids.t2_W):
            assert np.all(np.abs(np.einsum("ij,ij->i", f, t)) <= -0.8 * push + 1e-9 * 900.0)

    def across(f):
        return np.linalg.norm(f[8:] - np.einsum("ij,ij->i", f[8:], n[8:])[:, None] * n[8:])
    assert across(heavy.f_S) < 0.2 * across(plain.f_S)


@pytest.mark.parametrize("change, words", [
    ({"share": 1.5}, "key 'robot.contacts[2].face.share'"),
    ({"tangential_weight": 0.0}, "key 'robot.contacts[2].face.tangential_weight'"),
])
def test_bad_shares_are_one_line(X_WH, tmp_path, capsys, change, words):  # noqa: F811, N803
    data = json.loads(hand_on_box(X_WH, tilted=False, face=change))
    code = main(["run", str(SCENARIOS / STAND), "--quiet", "--report", str(tmp_path / "r.json"),
                 "--scenario-text", json.dumps(data)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and words in err[0], err


def test_the_static_torques_carry_the_hands_share():
    """The pre-run effort check's torques with a face contact
    (``check_face_static_torques``): the hand's share is its arm's to hold.
    lean_on_table.yaml's 20 % needs 81.2 N m at the right shoulder, 30 %
    132 N m (its limit, from the arms' cylinder, 105 N m)."""
    shoulder = {}
    for share in (0.0, 0.2, 0.3):
        sc = scenario("lean_on_table.yaml")
        sc.robot.contacts[2].face.share = share
        plant, robot = stand_plant(sc, "lean_on_table.yaml")
        faces = (*contact_pyramids(sc, robot), *face_allocation(sc, robot))
        tau = static_torques(plant, plant.CreateDefaultContext(), robot.instance,
                             robot.contact_sets, robot.joint_names, sc.controller, faces)
        shoulder[share] = abs(tau[robot.joint_names.index("r_shoulder_flexion")])
    assert shoulder[0.2] == pytest.approx(81.2, abs=0.1)
    assert shoulder[0.3] == pytest.approx(131.6, abs=0.1)
    assert shoulder[0.0] == pytest.approx(6.7, abs=0.1)  # the arm itself, the hand unloaded
