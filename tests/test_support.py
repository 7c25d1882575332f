"""Active sets (P4, P7), weights, null-space damping (eq 26), and the
feasible allocation against the paper's rule in a simulation."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ZeroOrderHold

from hyon.sim.run import run
from systems.allocation.allocator import Allocator
from systems.support_schedule import SupportPhase, SupportSchedule, phase_values
from systems.torque_mapping import null_space_torques
from tests.conftest import SCENARIOS, noting_stops, scenario

MASS_G = 93.7 * 9.81
FEET = np.array([[x, y, 0.0] for y0 in (0.1, -0.1) for x in (0.15, -0.07)
                 for y in (y0 + 0.05, y0 - 0.05)])
LEFT = np.array([1.0] * 4 + [0.0] * 4)


def test_phase_values_ramp_the_target_and_held_angles():
    both = SupportPhase(0.0, np.ones(8), np.ones(8), np.zeros(2), np.array([0.1, 0.2]))
    left = SupportPhase(1.0, LEFT, LEFT, np.array([1.0, 0.0]), np.array([0.5, 0.2]), ramp=2.0)
    active, weights, held, angles = phase_values(0.5, [both, left])
    assert np.all(active == 1.0) and np.all(held == 0.0)
    active, weights, held, angles = phase_values(2.0, [both, left])  # half way
    assert active.tolist() == LEFT.tolist()
    assert weights == pytest.approx(0.5 * np.ones(8) / 8 + 0.5 * LEFT / 4)
    assert angles == pytest.approx([0.3, 0.2])
    _, weights, _, angles = phase_values(5.0, [both, left])
    assert weights == pytest.approx(LEFT / 4) and angles == pytest.approx([0.5, 0.2])


def test_the_schedule_sets_each_tick_before_it():
    """At each control tick a publish (after AdvanceTo) and a discrete update
    there (a ZeroOrderHold) read the values of that tick; during the ramp the
    simulator stops at the ticks alone, and half a tick before each phase."""
    period = 2e-3
    both = SupportPhase(0.0, np.ones(8), np.ones(8), np.zeros(2), np.array([0.1, 0.2]))
    left = SupportPhase(0.011, LEFT, LEFT, np.array([1.0, 0.0]), np.array([0.5, 0.2]),
                        ramp=0.02)
    builder = DiagramBuilder()
    support = builder.AddSystem(SupportSchedule([both, left], period))
    hold = builder.AddSystem(ZeroOrderHold(period, 8))
    builder.Connect(support.get_com_target_weights_output_port(), hold.get_input_port())
    simulator = Simulator(builder.Build())
    context = simulator.get_mutable_context()
    stops = noting_stops(simulator)
    simulator.Initialize()
    for k in range(25):
        simulator.AdvanceTo(k * period)
        _, weights, _, angles = phase_values(k * period, [both, left])
        support_context = support.GetMyContextFromRoot(context)
        assert support.get_com_target_weights_output_port().Eval(
            support_context).tolist() == weights.tolist(), k
        assert support.get_held_angles_output_port().Eval(
            support_context).tolist() == angles.tolist(), k
        if k > 0:  # what the hold sampled at the tick before
            _, previous, _, _ = phase_values((k - 1) * period, [both, left])
            assert hold.GetMyContextFromRoot(context).get_discrete_state(
                0).value().tolist() == previous.tolist(), k
    off_ticks = [t for t in stops if abs(t / period - round(t / period)) > 1e-6]
    assert off_ticks == pytest.approx([0.011])


def allocator_forces(allocator, active, cop=(0.04, 0.05)):
    ctx = allocator.CreateDefaultContext()
    allocator.GetInputPort("desired_gaf").FixValue(ctx, [0.0, 0.0, -MASS_G])
    allocator.GetInputPort("desired_cop").FixValue(ctx, [cop[0], cop[1], 0.0])
    allocator.GetInputPort("contact_positions").FixValue(ctx, FEET.reshape(-1))
    allocator.GetInputPort("active_contacts").FixValue(ctx, active)
    f_S = allocator.GetOutputPort("contact_forces").Eval(ctx).reshape(-1, 3)
    return f_S, allocator.GetOutputPort("allocation_status").Eval(ctx)


@pytest.mark.parametrize("method", ["pseudo_inverse", "feasible"])
def test_inactive_points_carry_nothing(method):
    f_S, _ = allocator_forces(Allocator(8, method, 0.8), LEFT, cop=(0.04, 0.1))
    assert np.all(f_S[4:] == 0.0)
    assert f_S[:4, 2].sum() == pytest.approx(-MASS_G)


def test_paper_rule_pulls_where_the_feasible_one_pushes():
    # the CoP above the left foot: eq (22) asks the right foot's outer corners to pull
    f_paper, status_paper = allocator_forces(Allocator(8, "pseudo_inverse", 0.8), np.ones(8),
                                             cop=(0.04, 0.1))
    f_feasible, status = allocator_forces(Allocator(8, "feasible", 0.8), np.ones(8),
                                          cop=(0.04, 0.1))
    assert f_paper[:, 2].max() > 0.0 and status_paper[2] > 0.0
    assert f_feasible[:, 2].max() <= 1e-9 and status[2] <= 1e-9
    assert status[0] == 1.0  # the constrained optimum, not the closed form
    assert status[1] == pytest.approx(f_paper[:, 2].max())  # what the paper would ask
    for f_S in (f_paper, f_feasible):  # both produce the desired CoP
        assert FEET[:, 1] @ f_S[:, 2] / f_S[:, 2].sum() == pytest.approx(0.1)


def test_weights_unload_a_leg():
    w = np.array([1.0] * 4 + [4.0] * 4)  # W penalises the right foot's forces
    f_S, _ = allocator_forces(Allocator(8, "feasible", 0.8, weights=w), np.ones(8),
                              cop=(0.04, 0.05))
    f_even, _ = allocator_forces(Allocator(8, "feasible", 0.8), np.ones(8), cop=(0.04, 0.05))
    assert -f_S[4:, 2].sum() < -f_even[4:, 2].sum()


def test_null_space_damping_leaves_the_contact_forces_alone():
    rng = np.random.default_rng(1)
    J_S = rng.normal(size=(24, 34))
    f_S = rng.normal(size=24)
    zeta = rng.normal(size=34)
    tau = null_space_torques(J_S, f_S, zeta)
    extra = tau - J_S.T @ f_S
    # the joint-space term produces no force at the contacts ...
    assert np.linalg.lstsq(J_S.T, extra, rcond=None)[0] == pytest.approx(np.zeros(24),
                                                                         abs=1e-9)
    # ... and is what is left of zeta after removing its contact-space part
    assert np.linalg.norm(extra) < np.linalg.norm(zeta)


def test_single_support_stands_five_seconds_on_one_foot():
    result = run(scenario=scenario("single_support.yaml"), base_dir=SCENARIOS,
                 where="single_support.yaml", progress=False)
    report, log = result.report, result.log
    assert not report["fell"]
    last5 = log.t >= log.t[-1] - 5.0
    assert np.all(log["fz_measured.right_foot"][last5] < 0.005 * MASS_G)  # lifted
    assert np.mean(log["fz_measured.left_foot"][last5]) == pytest.approx(MASS_G, rel=0.02)
    assert report["final_com_horizontal_error_m"] < 0.01  # over the left foot
    # The lifted leg's position servos hold it still: near the held angles
    # (the sag under the leg's weight is ~0.04 rad at 300 N m/rad), and their
    # torques change smoothly rather than chattering at the sampling rate.
    held = scenario("single_support.yaml").controller.support_schedule[-1].held_joints
    assert held
    for joint, angle in held.items():
        assert np.abs(log[f"q.{joint}"][last5] - angle).max() < 0.06, joint
        assert np.abs(np.diff(log[f"tau.{joint}"][last5])).max() < 5.0, joint


def test_feasible_allocation_tracks_the_cop_better_under_a_sustained_push():
    reports = {}
    for method in ("pseudo_inverse", "feasible"):
        text = f"{{controller: {{allocation: {method}}}}}"
        reports[method] = run(scenario=scenario("sustained_push.yaml", text),
                              base_dir=SCENARIOS, where=method, progress=False).report
    paper, feasible = reports["pseudo_inverse"], reports["feasible"]
    assert not paper["fell"] and not feasible["fell"]
    assert paper["allocation"]["min_commanded_ground_reaction_N"] < -10.0  # asks to pull
    assert feasible["allocation"]["min_commanded_ground_reaction_N"] >= -1e-6  # never
    assert feasible["allocation"]["constrained_samples"] > 0
    assert feasible["cop_tracking_rms_error_m"] < paper["cop_tracking_rms_error_m"]
