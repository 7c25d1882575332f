"""The upper-body strategy: the force D.9 cuts kept as a moment about the
CoM, within the lean budget."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from hyon.assembly import make_assembly
from hyon.errors import ScenarioError
from systems.cop_clamp import desired_gaf_and_cop
from systems.upper_body import lean_allowance, upper_body_gaf
from tests.conftest import SCENARIOS, scenario

FEET = np.array([[0.15, 0.15, 0.0], [0.15, -0.15, 0.0], [-0.07, 0.15, 0.0],
                 [-0.07, -0.15, 0.0]])
GRAVITY = np.array([0.0, 0.0, -9.81])
UPRIGHT = np.zeros(6)


def test_cut_force_is_kept_and_its_moment_is_the_ground_reactions_miss():
    p_WCm = np.array([0.05, 0.0, 0.88])
    f_u = np.array([500.0, 100.0, 0.0])
    f_P, r_P, s = desired_gaf_and_cop(f_u, p_WCm, FEET, 90.0, GRAVITY, 0.01)
    assert 0.0 < s < 1.0  # D.9 cut it
    f_full = f_u + 90.0 * GRAVITY
    f_kept, N_u = upper_body_gaf(f_full, f_P, r_P, p_WCm, UPRIGHT, 0.3, 2.0)
    np.testing.assert_allclose(f_kept, f_full, atol=1e-9)  # the CoM gets all of it
    # N_u is the whole GAF's moment at the CoP about the CoM (roll, pitch)
    np.testing.assert_allclose(N_u[:2], np.cross(r_P - p_WCm, f_full)[:2], atol=1e-9)
    assert N_u[2] == 0.0
    assert N_u[1] < 0.0  # forward: the trunk is turned forward (about +y)


def test_nothing_to_do_inside_the_support():
    p_WCm = np.array([0.0, 0.0, 0.88])
    f_u = np.array([20.0, 0.0, 0.0])
    f_P, r_P, s = desired_gaf_and_cop(f_u, p_WCm, FEET, 90.0, GRAVITY, 0.01)
    assert s == 1.0
    f_kept, N_u = upper_body_gaf(f_u + 90.0 * GRAVITY, f_P, r_P, p_WCm, UPRIGHT, 0.3, 2.0)
    np.testing.assert_array_equal(f_kept, f_P)
    np.testing.assert_array_equal(N_u, np.zeros(3))


def test_lean_budget():
    N = np.array([0.0, -100.0, 0.0])  # turns the trunk about +y
    assert lean_allowance(N, np.zeros(3), np.zeros(3), 0.3, 2.0) == 1.0
    assert lean_allowance(N, np.array([0.0, 0.15, 0.0]), np.zeros(3), 0.3, 2.0) == \
        pytest.approx(0.5)
    assert lean_allowance(N, np.zeros(3), np.array([0.0, 1.5, 0.0]), 0.3, 2.0) == \
        pytest.approx(0.25)
    assert lean_allowance(N, np.array([0.0, 0.4, 0.0]), np.zeros(3), 0.3, 2.0) == 0.0
    # leaning the other way leaves the whole budget
    assert lean_allowance(N, np.array([0.0, -0.2, 0.0]), np.zeros(3), 0.3, 2.0) == 1.0
    assert lean_allowance(np.zeros(3), np.zeros(3), np.zeros(3), 0.3, 2.0) == 0.0


def test_needs_the_trunk_term():
    sc = scenario("stand.yaml", "{controller: {upper_body: {enabled: true}}}")
    with pytest.raises(ScenarioError, match="controller.upper_body.enabled"):
        make_assembly(sc, SCENARIOS, "stand.yaml")


def test_wired_when_on():
    sc = scenario("stand.yaml", "{controller: {trunk: {enabled: true, body: torso}, "
                                "upper_body: {enabled: true}}}")
    station = make_assembly(sc, SCENARIOS, "stand.yaml")
    controller = station.controller
    assert controller.HasSubsystemNamed("upper_body_torque")
    context = station.diagram.CreateDefaultContext()
    clamp = controller.stage("cop_clamp")
    # standing still: no cut, no strategy moment
    moment = clamp.GetOutputPort("strategy_moment").Eval(clamp.GetMyContextFromRoot(context))
    np.testing.assert_array_equal(moment, np.zeros(3))


def test_lean_is_braked_before_it_would_overrun_the_budget():
    """theta_stop = theta + omega^2 / (2 a): at 0.1 rad, 2 rad/s and 20 rad/s^2
    B would stop at 0.2 rad, so a third of the moment is left; where it would
    stop past the budget the moment reverses (g < 0), down to g_min."""
    N = np.array([0.0, -100.0, 0.0])  # turns the trunk about +y
    lean, rate = np.array([0.0, 0.1, 0.0]), np.array([0.0, 1.0, 0.0])
    assert lean_allowance(N, lean, 2.0 * rate, 0.3, 10.0, 20.0, -1.0) == \
        pytest.approx(1.0 / 3.0)
    # without the prediction the same state keeps two thirds
    assert lean_allowance(N, lean, 2.0 * rate, 0.3, 10.0) == pytest.approx(2.0 / 3.0)
    # 0.2 rad at 2 rad/s would stop at 0.3 rad plus: braked
    g = lean_allowance(N, 2.0 * lean, 2.2 * rate, 0.3, 4.0, 20.0, -1.0)
    assert -1.0 < g < 0.0
    assert lean_allowance(N, 2.0 * lean, 3.0 * rate, 0.3, 4.0, 20.0, -0.4) == -0.4
    # returning (omega < 0): no stopping distance, the fade by the lean alone
    assert lean_allowance(N, 2.0 * lean, -rate, 0.3, 4.0, 20.0, -1.0) == \
        pytest.approx(1.0 / 3.0)


def test_braking_never_turns_the_horizontal_force_around():
    p_WCm = np.array([0.05, 0.0, 0.88])
    f_u = np.array([500.0, 0.0, 0.0])
    f_P, r_P, s = desired_gaf_and_cop(f_u, p_WCm, FEET, 90.0, GRAVITY, 0.01)
    f_full = f_u + 90.0 * GRAVITY
    leaning = np.array([0.0, 0.35, 0.0, 0.0, 1.0, 0.0])  # past the budget, still going
    f_kept, N_u = upper_body_gaf(f_full, f_P, r_P, p_WCm, leaning, 0.3, 2.0, 20.0)
    assert 0.0 <= f_kept[0] < f_P[0]  # less than D.9's, the same direction
    assert f_kept[0] == pytest.approx(max(0.0, (2.0 * s - 1.0) * f_full[0]))
    assert N_u[1] > 0.0  # the moment reversed: it turns the trunk back
    np.testing.assert_array_equal(f_kept[2], f_P[2])


def _torso_lean_peak(push_force: list[float], upper_body: str, until: float) -> float:
    """The largest angle [rad] the torso turns from its initial orientation,
    sampled every 5 ms, under a 0.1 s push at the pelvis from 0.5 s."""
    sc = scenario("hip_push.yaml", (
        "{controller: {trunk: {enabled: true, body: torso, kp: 10.0, kd: 5.0}, "
        f"upper_body: {upper_body}}}, pushes: [{{body: pelvis, p_BQ: [0, 0, 0], "
        f"force: {push_force}, start: 0.5, duration: 0.1}}]}}"))
    station = make_assembly(sc, SCENARIOS, "hip_push.yaml")
    simulator = Simulator(station.diagram)
    simulator.Initialize()
    context = simulator.get_context()
    plant = station.plant
    torso = plant.GetBodyByName("torso")
    plant_context = plant.GetMyContextFromRoot(context)
    R0 = torso.EvalPoseInWorld(plant_context).rotation()
    peak = 0.0
    for t in np.arange(0.5, until, 0.005):
        simulator.AdvanceTo(t)
        R = torso.EvalPoseInWorld(plant_context).rotation()
        peak = max(peak, R.multiply(R0.transpose()).ToAngleAxis().angle())
    return peak


def test_sideways_push_keeps_the_torso_within_the_lean_budget():
    """A 56 N s sideways push (more than the 52.3 N s recovered without the
    strategy, docs/sweeps.md): braked, the torso's peak lean stays within 3 %
    of the 0.3 rad budget (measured 0.306 rad); with the fade alone (the
    rate-free bound before the prediction) it reached 0.386 rad."""
    peak = _torso_lean_peak([0.0, 560.0, 0.0],
                            "{enabled: true, max_lean: 0.3, max_rate: 2.0, max_decel: 20.0}",
                            1.6)
    assert 0.25 < peak < 0.31
