"""The capture-point step planner on fixed states: trigger, foot choice,
landing point within reach and clear of the stance foot."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hyon.scenario.controller_config import SteppingConfig
from systems.stepping.planner import (
    capture_point,
    capture_point_at,
    headroom,
    needs_step,
    outside_distance,
    pendulum_frequency,
    plan_step,
)
from systems.stepping.records import StepSettings
from systems.support_polygon import convex_hull

# Two feet 0.2 m apart, points from x = -0.07 to 0.15, 0.1 m wide.
LEFT = np.array([[x, y] for x in (0.15, -0.07) for y in (0.15, 0.05)])
RIGHT = LEFT - [0.0, 0.2]
BOTH = np.vstack([LEFT, RIGHT])
MASS, Z = 93.7, 0.88
OMEGA = pendulum_frequency(Z)
COM = np.array([0.04, 0.0, Z])
D_FORWARD = 0.15 - 0.04  # CoM to the front edge


def test_capture_point_and_its_divergence():
    xi = capture_point(COM, np.array([0.334, 0.0, 0.0]), 3.34)
    assert xi == pytest.approx([0.14, 0.0])
    # xi(T) - r_P grows as e^(omega T); xi = r_P stays put
    r_P = np.array([0.15, 0.0])
    assert capture_point_at(xi, r_P, 3.34, 0.3) - r_P == pytest.approx(
        (xi - r_P) * math.exp(3.34 * 0.3))
    assert capture_point_at(r_P, r_P, 3.34, 1.0) == pytest.approx(r_P)


def test_a_push_of_80_percent_of_the_bound_never_triggers():
    """An impulse J gives v = J / m, xi - p_C = J / (m omega): 80 % of
    m omega d leaves xi 0.2 d inside the edge, in every direction."""
    for angle in np.linspace(0.0, 2.0 * math.pi, 16, endpoint=False):
        u = np.array([math.cos(angle), math.sin(angle)])
        # distance from the CoM to the support edge along u, bisected to
        # 1e-8 m (the polygon is convex and holds the CoM: one crossing)
        lo, hi = 0.0, 0.5
        assert needs_step(COM[:2] + (hi + 1e-4) * u, BOTH, 0.0)
        while hi - lo > 1e-8:
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if needs_step(COM[:2] + (mid + 1e-4) * u, BOTH, 0.0) else (mid, hi)
        d = hi
        v = 0.8 * MASS * OMEGA * d / MASS * u
        xi = capture_point(COM, np.append(v, 0.0), OMEGA)
        assert not needs_step(xi, BOTH, 0.01), angle
        # and 120 % does
        xi = capture_point(COM, np.append(1.2 * v / 0.8, 0.0), OMEGA)
        assert needs_step(xi, BOTH, 0.01), angle


def test_trigger_at_the_shrunk_edge():
    margin = 0.02
    inside = np.array([0.15 - margin - 0.001, 0.0])
    outside = np.array([0.15 - margin + 0.001, 0.0])
    assert not needs_step(inside, BOTH, margin)
    assert needs_step(outside, BOTH, margin)
    assert needs_step(np.array([0.04, 0.3]), BOTH, margin)  # sideways too


def test_forward_step_lands_at_the_predicted_capture_point_within_reach():
    v = 1.6 * OMEGA * D_FORWARD
    xi = capture_point(COM, np.array([v, 0.0, 0.0]), OMEGA)
    plan = plan_step(xi, [LEFT, RIGHT], OMEGA, 0.3, max_step_length=0.5, clearance=0.15)
    stance = RIGHT if plan.swing == 0 else LEFT
    r_P = np.array([0.15, stance[:, 1].min() if plan.swing == 1 else stance[:, 1].max()])
    # the CoP waits at the stance foot's front corner nearest xi
    assert plan.predicted_xi == pytest.approx(capture_point_at(xi, r_P, OMEGA, 0.3))
    assert plan.capturable
    assert plan.landing[0] == pytest.approx(plan.predicted_xi[0])  # only moved sideways
    assert abs(plan.landing[1] - stance[:, 1].mean()) >= 0.15 - 1e-12
    assert plan.landing[0] > 0.15  # ahead of the front edge
    assert plan.reach <= 0.5 + 1e-12


def test_reach_limits_the_step_and_says_it_is_not_capturable():
    xi = capture_point(COM, np.array([3.0 * OMEGA * D_FORWARD * 3, 0.0, 0.0]), OMEGA)
    plan = plan_step(xi, [LEFT, RIGHT], OMEGA, 0.3, max_step_length=0.4, clearance=0.15)
    assert plan.reach == pytest.approx(0.4)
    assert not plan.capturable


def test_sideways_push_swings_the_pushed_side_foot_clear_of_the_stance_foot():
    """A push to the left (+y): the capture point is nearer the left foot,
    so the left foot swings out to the left and the right foot stands."""
    xi = capture_point(COM, np.array([0.0, 0.6, 0.0]), OMEGA)
    assert needs_step(xi, BOTH, 0.01)
    plan = plan_step(xi, [LEFT, RIGHT], OMEGA, 0.2, max_step_length=0.4, clearance=0.15)
    assert plan.swing == 0
    right_centre = RIGHT.mean(axis=0)
    assert plan.landing[1] - right_centre[1] >= 0.15 - 1e-12
    assert plan.reach <= 0.4 + 1e-12


def test_inward_push_keeps_the_swing_foot_on_its_side():
    """Whichever foot swings, it lands at least the clearance outboard of the
    stance foot, never across it."""
    xi = np.array([0.3, -0.05])
    plan = plan_step(xi, [LEFT, RIGHT], OMEGA, 0.3, max_step_length=0.4, clearance=0.15)
    stance_centre = (RIGHT if plan.swing == 0 else LEFT).mean(axis=0)
    swing_centre = (LEFT if plan.swing == 0 else RIGHT).mean(axis=0)
    side = np.sign(swing_centre[1] - stance_centre[1])
    assert side * (plan.landing[1] - stance_centre[1]) >= 0.15 - 1e-12


def test_a_negative_margin_triggers_only_that_far_outside():
    """margin -m: a step once xi is more than m outside the polygon (the
    feet alone hold a capture point a little past the edge)."""
    assert not needs_step(np.array([0.15 + 0.029, 0.0]), BOTH, -0.03)
    assert needs_step(np.array([0.15 + 0.031, 0.0]), BOTH, -0.03)
    # measured from the nearest point: beyond a corner, diagonally
    corner = np.array([0.15, 0.15])
    u = np.array([1.0, 1.0]) / math.sqrt(2.0)
    assert not needs_step(corner + 0.029 * u, BOTH, -0.03)
    assert needs_step(corner + 0.031 * u, BOTH, -0.03)
    assert outside_distance(corner + 0.031 * u, convex_hull(BOTH)) == pytest.approx(0.031)
    assert outside_distance(np.array([0.0, 0.0]), convex_hull(BOTH)) == 0.0


def test_default_trigger_stays_clear_of_pushes_the_feet_hold():
    """The default margin (-0.03 m) against the largest capture point
    excursion past the polygon the feet alone recovered (docs/sweeps.md:
    0.027 m at the forward limit, 41 N s)."""
    margin = StepSettings().margin
    assert margin == SteppingConfig().margin
    assert not needs_step(np.array([0.15 + 0.027, 0.0]), BOTH, margin)


def test_diagonal_push_swings_the_foot_with_headroom():
    """A push forward and to the left: with xi just past the left foot's
    front-left corner either foot captures it, but the push may still be
    driving xi; the left foot's step keeps capturing it much further out
    (the right foot cannot cross over), so the left foot swings."""
    xi = np.array([0.153, 0.113])
    feet = [LEFT, RIGHT]
    args = (OMEGA, 0.2, 0.45, 0.15)
    rooms = [headroom(k, xi, feet, *args) for k in (0, 1)]
    assert rooms[0] > 1.5 > rooms[1] >= 1.0
    assert plan_step(xi, feet, *args).swing == 0
    # past the right foot's headroom its step no longer captures
    c = np.vstack(feet).mean(axis=0)
    further = c + 1.2 * rooms[1] * (xi - c)
    assert not plan_step(further, feet, *args, swing=1).capturable
    assert plan_step(further, feet, *args, swing=0).capturable


def test_pure_forward_push_has_equal_headroom_for_either_foot():
    xi = np.array([0.2, 0.0])
    rooms = [headroom(k, xi, [LEFT, RIGHT], OMEGA, 0.2, 0.45, 0.15) for k in (0, 1)]
    assert rooms[0] == pytest.approx(rooms[1], abs=1e-3)
