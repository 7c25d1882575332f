"""Tests of the feasible allocation's yaw row (systems.allocation.yaw): the
yaw moment about the vertical through the CoP is the one asked for, checked
against the same problem solved by a general QP solver (Clarabel through
MathematicalProgram), on one and two feet in random poses."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from systems.allocation.closed_form import pseudo_inverse_allocation
from systems.allocation.feasible import AllocationKind, feasible_allocation
from systems.allocation.reference import ReferenceInfeasibleError, reference_allocation
from systems.allocation.yaw import yaw_moment
from tests.test_allocation import FOOT_LENGTH, FOOT_WIDTH, MASS, G, two_feet


def foot(rng: np.random.Generator, centre_y: float) -> np.ndarray:
    """A rectangular foot's corners and, at random, some edge midpoints."""
    corners = [(sx * FOOT_LENGTH / 2, centre_y + sy * FOOT_WIDTH / 2)
               for sx in (1, -1) for sy in (1, -1)]
    midpoints = [(0.0, centre_y + FOOT_WIDTH / 2), (FOOT_LENGTH / 2, centre_y)]
    extra = [m for m in midpoints if rng.random() < 0.5]
    return np.array(corners + extra)


@st.composite
def wrench_problems(draw: st.DrawFn):
    """(p_xy, f_P, r_P, mu, weights, tau): one or two feet in a random pose,
    a CoP inside the support, horizontal forces from none to beyond
    friction, a desired yaw moment from zero to beyond what friction allows."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    if draw(st.booleans()):
        p = foot(rng, 0.0)
    else:
        half = rng.uniform(0.06, 0.15)
        p = np.vstack([foot(rng, half), foot(rng, -half)])
    th = rng.uniform(-np.pi, np.pi)
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    p = p @ R.T + rng.uniform(-2, 2, 2)
    k = len(p)
    f_z = -rng.uniform(10.0, 2000.0)
    horizontal = draw(st.sampled_from((0.0, 0.1, 0.3, 1.5)))
    f_P = np.array([*(rng.uniform(-1, 1, 2) * horizontal * abs(f_z)), f_z])
    r_P = rng.dirichlet(np.full(k, 0.5)) @ p
    mu = draw(st.floats(0.3, 1.2))
    weights = rng.uniform(0.2, 5.0, k) if draw(st.booleans()) else None
    # Up to about twice the yaw the pyramids carry (mu N times a foot's size).
    tau = draw(st.sampled_from((0.0, 1.0))) * rng.uniform(-1, 1) * 0.2 * mu * abs(f_z) * 0.1
    return p, f_P, r_P, mu, weights, tau


SETTINGS = settings(max_examples=150, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(wrench_problems())
def test_whole_wrench_matches_general_qp(problem) -> None:
    p, f_P, r_P, mu, weights, tau = problem
    result = feasible_allocation(p, f_P, r_P, mu, weights, moment=np.array([0.0, 0.0, tau]))
    f = result.f_S
    scale = np.linalg.norm(f_P)
    N = -f_P[2]
    assert result.kind != AllocationKind.CLAMPED_COP

    # Force first: reproduced (or saturated beyond friction); push-only and
    # inside the pyramids; the CoP as asked.
    assert f[:, 2].max() <= 1e-9 * scale
    assert (np.abs(f[:, :2]).max(axis=1) + mu * f[:, 2]).max() <= 1e-9 * scale
    carried = np.clip(f_P[:2], -mu * N, mu * N)
    np.testing.assert_allclose(f.sum(axis=0), [*carried, f_P[2]], rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(p.T @ f[:, 2] / f[:, 2].sum(), r_P, rtol=0, atol=1e-9)

    yaw = yaw_moment(p, f, r_P)
    try:
        expected = reference_allocation(p, f_P, r_P, mu, weights, yaw=tau)
    except ReferenceInfeasibleError:
        expected = None
    if expected is not None:
        # Feasible: the yaw moment exactly, and the same optimum.
        assert abs(yaw - tau) <= 1e-9 * scale * 1.0
        np.testing.assert_allclose(f, expected, rtol=0, atol=1e-6 * scale)
    else:
        # Then yaw: a share of the request, in its direction.
        assert abs(yaw) < abs(tau)
        assert yaw * np.sign(tau) >= -1e-9 * scale * 1.0


@settings(max_examples=100, deadline=None)
@given(wrench_problems())
def test_yaw_row_moves_horizontal_forces_only(problem) -> None:
    """The vertical forces are (V)'s whatever the yaw request, hence the
    closed form's (eq 22) wherever it needs no pulling; roll and pitch
    requests are the CoP's to carry and change nothing."""
    p, f_P, r_P, mu, weights, tau = problem
    paper = feasible_allocation(p, f_P, r_P, mu, weights, yaw_row=False)
    with_yaw = feasible_allocation(p, f_P, r_P, mu, weights, moment=np.array([0.0, 0.0, tau]))
    assert np.array_equal(with_yaw.f_S[:, 2], paper.f_S[:, 2])
    np.testing.assert_allclose(with_yaw.r_P, paper.r_P, rtol=0, atol=1e-12)
    closed = pseudo_inverse_allocation(p, f_P, r_P, weights)
    if closed[:, 2].max() <= 0.0:
        assert np.array_equal(with_yaw.f_S[:, 2], closed[:, 2])
    tilted = feasible_allocation(p, f_P, r_P, mu, weights, moment=np.array([30.0, -20.0, tau]))
    assert np.array_equal(tilted.f_S, with_yaw.f_S)


def test_spurious_yaw_on_random_cops_falls_to_rounding() -> None:
    """The stand scenario's feet, 5,000 random CoPs in the support and
    horizontal forces up to 0.15 m g: eqs 23-24 leave several N m of yaw
    about the CoP; the yaw row leaves rounding."""
    p = two_feet()
    rng = np.random.default_rng(0)
    lo, hi = p.min(axis=0), p.max(axis=0)
    left = {"feasible": [], "feasible_paper": [], "pseudo_inverse": []}
    for _ in range(5000):
        r_P = rng.uniform(lo, hi)
        f_P = np.array([*rng.uniform(-0.15, 0.15, 2) * MASS * G, -MASS * G])
        left["feasible"].append(yaw_moment(p, feasible_allocation(p, f_P, r_P, 0.8).f_S, r_P))
        left["feasible_paper"].append(yaw_moment(
            p, feasible_allocation(p, f_P, r_P, 0.8, yaw_row=False).f_S, r_P))
        left["pseudo_inverse"].append(yaw_moment(p, pseudo_inverse_allocation(p, f_P, r_P), r_P))
    worst = {name: float(np.abs(values).max()) for name, values in left.items()}
    assert worst["feasible_paper"] > 10.0
    assert worst["pseudo_inverse"] > 25.0
    assert worst["feasible"] <= 1e-9 * MASS * G * 1.0


def test_yaw_request_beyond_friction_keeps_the_force() -> None:
    """A yaw request the pyramids cannot carry: the force is still produced
    and the yaw moment is the largest the pyramids allow in its direction."""
    p = two_feet()
    mu = 0.5
    f_P = np.array([100.0, 0.0, -MASS * G])
    small = feasible_allocation(p, f_P, np.zeros(2), mu, moment=np.array([0.0, 0.0, 20.0]))
    assert abs(yaw_moment(p, small.f_S, np.zeros(2)) - 20.0) <= 1e-9 * MASS * G
    huge = feasible_allocation(p, f_P, np.zeros(2), mu, moment=np.array([0.0, 0.0, 1e4]))
    np.testing.assert_allclose(huge.f_S.sum(axis=0), f_P, rtol=0, atol=1e-9 * MASS * G)
    assert (np.abs(huge.f_S[:, :2]).max(axis=1) + mu * huge.f_S[:, 2]).max() <= 1e-9 * MASS * G
    reached = yaw_moment(p, huge.f_S, np.zeros(2))
    # Each point's |f_x|, |f_y| <= mu n_j: the yaw is below mu N (|x| + |y|)_max.
    assert 20.0 < reached < mu * MASS * G * np.abs(p).sum(axis=1).max()
    # Slightly more than what was reached is infeasible for the general solver.
    try:
        reference_allocation(p, f_P, np.zeros(2), mu, yaw=reached * (1 + 1e-6))
    except ReferenceInfeasibleError:
        pass
    else:
        raise AssertionError("the general solver carries more yaw than the allocation reached")
    reference_allocation(p, f_P, np.zeros(2), mu, yaw=reached * (1 - 1e-6))
