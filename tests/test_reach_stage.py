"""The reach as a catalogue stage (``controller.reach``): its hand point from
the contact kinematics, the gate that keeps the hand's contact off until
arrival, the allocator's share read every tick, and
scenarios/reach_to_table.yaml, where the shipped humanoid brings its right
hand from a hanging arm onto the table and ramps its 20 % share in."""

from __future__ import annotations

import numpy as np
import pytest

from hyon.sim.run import run
from systems.allocation.allocator import Allocator
from systems.allocation.wrench.whole_wrench import LoadShare, pyramids_from_normals
from systems.contacts.hand_point import ContactGate, HandPoint
from tests.conftest import SCENARIOS, scenario

SHARE = 0.2


def test_the_hand_point_is_the_mean_of_its_contacts_points():
    rng = np.random.default_rng(1)
    alpha, n, points = 6, 4, [3, 4, 5]
    p, J = rng.normal(size=(alpha, 3)), rng.normal(size=(alpha, 3, n))
    qdot, v_C = rng.normal(size=n), rng.normal(size=3)
    hand = HandPoint(alpha, n, points)
    ctx = hand.CreateDefaultContext()
    for port, value in (("contact_positions", p.reshape(-1)), ("contact_jacobian", J.reshape(-1)),
                        ("joint_velocities", qdot), ("com_velocity", v_C)):
        hand.GetInputPort(port).FixValue(ctx, value)
    J_H = J[points].mean(axis=0)
    np.testing.assert_allclose(hand.get_hand_position_output_port().Eval(ctx),
                               p[points].mean(axis=0), rtol=1e-14)
    np.testing.assert_allclose(hand.get_hand_jacobian_output_port().Eval(ctx),
                               J_H.reshape(-1), rtol=1e-14)
    np.testing.assert_allclose(hand.get_hand_velocity_output_port().Eval(ctx),
                               J_H @ qdot + v_C, rtol=1e-13)
    gate = ContactGate(alpha, points)
    ctx = gate.CreateDefaultContext()
    gate.get_support_active_contacts_input_port().FixValue(ctx, np.ones(alpha))
    for arrived, want in ((0.0, [1, 1, 1, 0, 0, 0]), (1.0, [1] * 6)):
        gate.get_arrived_input_port().FixValue(ctx, [arrived])
        np.testing.assert_array_equal(gate.get_active_contacts_output_port().Eval(ctx), want)


def test_the_allocator_reads_the_share_every_tick():
    feet = np.array([[x, y, 0.0] for y in (0.05, -0.05, 0.15, -0.15) for x in (0.15, -0.07)])
    hand = np.array([[0.4, -0.2, 0.8], [0.45, -0.2, 0.8]])
    p_WS = np.vstack([feet, hand])
    ground = np.array([True] * 8 + [False] * 2)
    pyramids = pyramids_from_normals(np.tile([0.0, 0.0, 1.0], (10, 1)), 0.8)
    stage = Allocator(10, "feasible", 0.8, pyramids=pyramids, ground=ground,
                      shares=[LoadShare((8, 9), 0.2)], dynamic_shares=True)
    ctx = stage.CreateDefaultContext()
    for port, value in (("desired_gaf", [0.0, 0.0, -900.0]), ("desired_cop", [0.04, 0.0, 0.0]),
                        ("contact_positions", p_WS.reshape(-1)), ("active_contacts", np.ones(10)),
                        ("com_position", [0.04, 0.0, 0.9])):
        stage.GetInputPort(port).FixValue(ctx, value)
    for share in (0.0, 0.1, 0.2):
        stage.GetInputPort("face_shares").FixValue(ctx, [share])
        f_S = stage.get_contact_forces_output_port().Eval(ctx).reshape(-1, 3)
        assert -f_S[8:, 2].sum() == pytest.approx(share * 900.0, abs=1e-9)


@pytest.fixture(scope="module")
def reached():
    """4.5 s of the scenario (its report from 3 s on), every sample kept."""
    sc = scenario("reach_to_table.yaml", "{duration: 4.5}")
    return run(scenario=sc, base_dir=SCENARIOS, where="reach_to_table.yaml", progress=False,
               drop_chunks=False)


def test_the_hand_is_brought_onto_the_table_and_takes_its_share(reached):
    report, log = reached.report, reached.log
    assert not report["fell"]
    assert all(n == 0 for n in report["faults"]["stage_fault_samples"].values())
    weight = report["mass_kg"] * 9.81
    desired = log["fz_desired.right_hand"]
    t = log.t
    # Off until arrival (measured at 2.0 s), then the share ramped in over 0.5 s.
    arrival = t[np.argmax(desired > 0.0)]
    assert 1.5 < arrival < 2.5
    assert np.all(desired[t < arrival] == 0.0)
    assert desired[t > arrival + 0.55] == pytest.approx(SHARE * weight, rel=1e-9)
    hand = report["face_normal_force"]["right_hand"]
    # Measured 2.0 % over the share (the reach's spring presses the hand down
    # 3.6 mm past the rest height) and an rms error of 0.41 % of the weight.
    assert abs(hand["mean_measured_N"] / (SHARE * weight) - 1.0) < 0.04
    assert hand["rms_error_N"] < 0.01 * weight
    total = hand["mean_measured_N"] + sum(f["mean_measured_N"]
                                          for f in report["foot_force_z"].values())
    assert total == pytest.approx(weight, rel=1e-3)


@pytest.mark.parametrize("change, words", [
    ("{controller: {reach: {contact: left_hand}}}",
     "key 'controller.reach.contact': unknown contact 'left_hand'"),
    ("{controller: {reach: {contact: left_foot}}}",
     "key 'controller.reach.contact': unknown contact with a face 'left_foot'"),
])
def test_bad_reach_keys_are_one_line(tmp_path, capsys, change, words):
    from hyon.cli import main
    code = main(["run", str(SCENARIOS / "reach_to_table.yaml"), "--quiet", "--report",
                 str(tmp_path / "r.json"), "--scenario-text", change])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and words in err[0], err
