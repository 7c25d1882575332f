"""The upper-body strategy: the force D.9 cuts kept as a moment about the
CoM, within the lean budget."""

from __future__ import annotations

import numpy as np
import pytest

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
