"""Tests of the contact-force allocation (systems.allocation.closed_form,
systems.allocation.feasible).

The feasible allocation is checked for its constraints on random support
sets and against the same lexicographic problem, (V) then (H), solved by a
general QP solver through pydrake's MathematicalProgram (Clarabel, an
interior-point solver, with tight tolerances).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from systems.allocation.closed_form import pseudo_inverse_allocation
from systems.allocation.feasible import AllocationKind, AllocationResult, feasible_allocation
from systems.allocation.reference import reference_allocation
from systems.allocation.yaw import yaw_moment

MASS = 93.7
G = 9.81
FOOT_LENGTH = 0.22
FOOT_WIDTH = 0.10
FOOT_SEPARATION = 0.2


def two_feet(separation: float = FOOT_SEPARATION) -> np.ndarray:
    """Eight corner points: left foot (points 0-3) at y = +separation / 2,
    right foot (points 4-7) at y = -separation / 2."""
    points = []
    for cy in (separation / 2, -separation / 2):
        for sx in (0.5, -0.5):
            for sy in (0.5, -0.5):
                points.append((sx * FOOT_LENGTH, cy + sy * FOOT_WIDTH))
    return np.array(points)


def reference_for(result: AllocationResult, p_xy: np.ndarray, f_P: np.ndarray,
                  r_P: np.ndarray, mu: float, weights: np.ndarray | None) -> np.ndarray:
    """The reference at the CoP the allocation claims to be producible. At a
    clamped CoP (on the hull boundary) only the points on the supporting
    line through it can carry load, so the reference is solved on those (the
    full problem has no strictly feasible point, which interior-point
    solvers handle poorly)."""
    if result.kind != AllocationKind.CLAMPED_COP:
        return reference_allocation(p_xy, f_P, r_P, mu, weights)
    normal = (r_P - result.r_P) / np.linalg.norm(r_P - result.r_P)
    on_line = (p_xy - result.r_P) @ normal >= -1e-9 * length_scale(p_xy)
    idx = np.flatnonzero(on_line)
    sub = reference_allocation(p_xy[idx], f_P, result.r_P, mu,
                               None if weights is None else weights[idx])
    out = np.zeros((len(p_xy), 3))
    out[idx] = sub
    return out


# ---------------------------------------------------------------------------
# Random problems
# ---------------------------------------------------------------------------

GEOMETRIES = ("scattered", "collinear", "one_location", "duplicates", "feet", "feet_subset")


def length_scale(p_xy: np.ndarray) -> float:
    return max(float(np.ptp(p_xy, axis=0).max()), 0.1)


@st.composite
def problems(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, np.ndarray, float,
                                       np.ndarray | None, str]:
    """(p_xy, f_P, r_P, mu, weights, geometry name)."""
    geometry = draw(st.sampled_from(GEOMETRIES))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    k = draw(st.integers(2, 16))
    if geometry == "scattered":
        p = rng.uniform(-0.3, 0.3, (k, 2))
    elif geometry == "collinear":
        u = rng.normal(size=2)
        if draw(st.booleans()):
            u = np.array([1.0, 0.0]) if draw(st.booleans()) else np.array([0.0, 1.0])
        p = rng.uniform(-1, 1, 2) + np.outer(rng.uniform(-0.3, 0.3, k), u / np.linalg.norm(u))
    elif geometry == "one_location":
        k = draw(st.integers(1, 16))
        p = np.tile(rng.uniform(-1, 1, 2), (k, 1))
    elif geometry == "duplicates":
        p = rng.uniform(-0.3, 0.3, (k, 2))
        p[k // 2:] = p[0]
    else:
        # Two rectangular feet: corners and edge midpoints, in a random pose.
        base = []
        for cy in (1.0, -1.0):
            for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1), (1, 0), (-1, 0), (0, 1), (0, -1)):
                y = cy * rng.uniform(0.06, 0.15) + sy * FOOT_WIDTH / 2
                base.append((sx * FOOT_LENGTH / 2, y))
        base = np.array(base)
        k = max(k, 3)
        sel = rng.choice(16, size=k, replace=False) if geometry == "feet_subset" else np.arange(k)
        th = rng.uniform(-np.pi, np.pi)
        R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
        p = base[sel] @ R.T + rng.uniform(-2, 2, 2)
    k = len(p)

    f_z = -rng.uniform(1.0, 2000.0)
    horizontal = draw(st.sampled_from((0.0, 0.2, 1.5)))
    f_P = np.array([*(rng.uniform(-1, 1, 2) * horizontal * abs(f_z)), f_z])

    cop_mode = draw(st.sampled_from(("around", "inside", "on_segment", "at_point")))
    if cop_mode == "around":
        r_P = p.mean(axis=0) + rng.uniform(-0.3, 0.3, 2)
    elif cop_mode == "inside":
        r_P = rng.dirichlet(np.full(k, 0.3)) @ p
    else:
        i, j = rng.integers(0, k, 2)
        t = 0.0 if cop_mode == "at_point" else draw(st.sampled_from((0.5, rng.random())))
        r_P = (1 - t) * p[i] + t * p[j]
    mu = draw(st.floats(0.2, 1.5))
    weights = rng.uniform(0.2, 5.0, k) if draw(st.booleans()) else None
    return p, f_P, r_P, mu, weights, geometry


def closed_form_is_feasible(p: np.ndarray, f_P: np.ndarray, r_P: np.ndarray, mu: float,
                            f: np.ndarray) -> bool:
    """Strictly: pushing, inside the pyramids, and the CoP and sums met."""
    scale = np.linalg.norm(f_P)
    if f[:, 2].max() > 0.0 or (np.abs(f[:, :2]).max(axis=1) + mu * f[:, 2]).max() > 0.0:
        return False
    cop = p.T @ f[:, 2] / f[:, 2].sum()
    return (np.linalg.norm(cop - r_P) <= 1e-12 * length_scale(p)
            and np.abs(f.sum(axis=0) - f_P).max() <= 1e-12 * scale)


SETTINGS = settings(max_examples=400, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])


# ---------------------------------------------------------------------------
# Properties
# ---------------------------------------------------------------------------


@SETTINGS
@given(problems())
def test_feasible_allocation_constraints(problem) -> None:
    p, f_P, r_P, mu, weights, _ = problem
    result = feasible_allocation(p, f_P, r_P, mu, weights)
    f = result.f_S
    scale = np.linalg.norm(f_P)
    L = length_scale(p)
    N = -f_P[2]
    assert f.shape == (len(p), 3)
    assert isinstance(result.kind, AllocationKind)

    # No point pulls; friction pyramids hold.
    assert f[:, 2].max() <= 1e-9 * scale
    assert (np.abs(f[:, :2]).max(axis=1) + mu * f[:, 2]).max() <= 1e-9 * scale

    # Sums: vertical always, horizontal unless beyond what friction carries.
    assert abs(f[:, 2].sum() - f_P[2]) <= 1e-9 * scale
    for axis in range(2):
        carried = float(np.clip(f_P[axis], -mu * N, mu * N))
        assert abs(f[:, axis].sum() - carried) <= 1e-9 * scale
    np.testing.assert_allclose(result.f_P, f.sum(axis=0), rtol=0, atol=1e-9 * scale)

    # The reported CoP is the one produced; it is the request when producible.
    cop = p.T @ f[:, 2] / f[:, 2].sum()
    assert np.linalg.norm(cop - result.r_P) <= 1e-9 * L
    if result.kind == AllocationKind.CLAMPED_COP:
        # Certificate that r_P is outside the hull and result.r_P is its
        # projection: result.r_P is in the hull (pushing forces produce it)
        # and no point lies beyond the line through it normal to r_P - r.
        gap = np.linalg.norm(r_P - result.r_P)
        assert gap > 0.0
        assert ((p - result.r_P) @ (r_P - result.r_P)).max() <= 1e-9 * gap * L
    else:
        assert np.linalg.norm(result.r_P - r_P) <= 1e-9 * L

    # No yaw moment about the vertical through the CoP (the yaw row's default).
    assert abs(yaw_moment(p, f, result.r_P)) <= 1e-9 * scale * 1.0

    # Without the yaw row the closed form is returned exactly whenever it is
    # feasible; with it, its vertical forces are, and (V) never depends on
    # the horizontal request.
    closed = pseudo_inverse_allocation(p, f_P, r_P, weights)
    paper = feasible_allocation(p, f_P, r_P, mu, weights, yaw_row=False)
    assert result.min_closed_form_fz == paper.min_closed_form_fz == closed[:, 2].max()
    if closed_form_is_feasible(p, f_P, r_P, mu, closed):
        assert paper.kind == AllocationKind.CLOSED_FORM
    if paper.kind == AllocationKind.CLOSED_FORM:
        assert np.array_equal(paper.f_S, closed)
    if result.kind == AllocationKind.CLOSED_FORM:
        assert np.array_equal(f[:, 2], closed[:, 2])
    assert np.array_equal(f[:, 2], paper.f_S[:, 2])


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(problems())
def test_feasible_allocation_matches_general_qp(problem) -> None:
    p, f_P, r_P, mu, weights, _ = problem
    result = feasible_allocation(p, f_P, r_P, mu, weights, yaw_row=False)
    expected = reference_for(result, p, f_P, r_P, mu, weights)
    np.testing.assert_allclose(result.f_S, expected, rtol=0, atol=1e-6 * np.linalg.norm(f_P))


# Two points 2.6 mm apart: the forces reach 6e4 N for a 991 N request.
NEAR_PAIR = (np.array([[-1.63006653, -1.32015336], [-1.66036649, -1.08591288],
                       [-1.66289784, -1.08528323]]), np.array([-0.0, 0.0, -991.32997549]),
             np.array([-1.79157624, -1.20732778]), 1.0, None, "feet_subset")


@settings(max_examples=200, deadline=None)
@given(problems())
@example(NEAR_PAIR)
def test_pseudo_inverse_is_the_paper_rule(problem) -> None:
    """Eqs 22-24 with A^# = W^-1 A^T (A W^-1 A^T)^-1 on points that span the
    plane; on any support set, the minimum-norm least-squares solution of
    the rows written relative to the weighted centroid. Both ways round off
    in proportion to the forces, which near-coincident points make far
    larger than the request."""
    p, f_P, r_P, _, weights, geometry = problem
    k = len(p)
    w = np.ones(k) if weights is None else weights
    Winv = np.diag(1 / w)
    f = pseudo_inverse_allocation(p, f_P, r_P, weights)
    scale = np.linalg.norm(f_P)
    x, y, one = p[:, 0], p[:, 1], np.ones(k)
    sv = np.linalg.svd(p - p.mean(axis=0), compute_uv=False)
    if geometry in ("scattered", "feet", "feet_subset") and sv[-1] > 1e-6 * sv[0]:
        for axis, A, target in ((2, np.vstack([x, y, one]), [*r_P, 1.0]),
                                (0, np.vstack([x, one]), [r_P[0], 1.0]),
                                (1, np.vstack([y, one]), [r_P[1], 1.0])):
            b = np.array(target) * f_P[axis]
            expected = Winv @ A.T @ np.linalg.solve(A @ Winv @ A.T, b)
            np.testing.assert_allclose(f[:, axis], expected, rtol=0,
                                       atol=1e-8 * max(scale, np.abs(expected).max()))
    c = (p / w[:, None]).sum(axis=0) / (1 / w).sum()
    d = p - c
    Wh = np.sqrt(Winv)
    for axis, A, target in ((2, np.vstack([d.T, one]), [*(r_P - c), 1.0]),
                            (0, np.vstack([d[:, 0], one]), [r_P[0] - c[0], 1.0]),
                            (1, np.vstack([d[:, 1], one]), [r_P[1] - c[1], 1.0])):
        b = np.array(target) * f_P[axis]
        expected = Wh @ np.linalg.pinv(A @ Wh, rcond=1e-9) @ b
        np.testing.assert_allclose(f[:, axis], expected, rtol=0, atol=1e-8 * scale)
    np.testing.assert_allclose(f.sum(axis=0), f_P, rtol=0, atol=1e-9 * scale)


@settings(max_examples=100, deadline=None)
@given(problems(), st.data())
def test_explicit_points(problem, data) -> None:
    """Fixed points keep their forces; the rest is the allocation of what is
    left, at the CoP that together with the fixed forces gives r_P."""
    p, f_P, r_P, mu, weights, _ = problem
    k = len(p)
    if k < 2:
        return
    chosen = data.draw(st.sets(st.integers(0, k - 1), min_size=1, max_size=k - 1))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    fixed = {}
    for j in chosen:
        fz = f_P[2] * rng.uniform(0.0, 0.3) / len(chosen)
        fixed[j] = np.array([*(rng.uniform(-0.5, 0.5, 2) * mu * abs(fz)), fz])
    rest = [j for j in range(k) if j not in fixed]
    f_fixed = np.array([fixed[j] for j in sorted(fixed)])
    p_fixed = p[sorted(fixed)]
    f_rest = f_P - f_fixed.sum(axis=0)
    r_rest = (r_P * f_P[2] - p_fixed.T @ f_fixed[:, 2]) / f_rest[2]
    w_rest = None if weights is None else weights[rest]

    # The yaw row holds for all points about the total CoP produced: the
    # rest's target about their own CoP is what the fixed forces leave (with
    # the force and CoP the rest produce, which the yaw does not change).
    result = feasible_allocation(p, f_P, r_P, mu, weights, fixed=fixed)
    produced = feasible_allocation(p[rest], f_rest, r_rest, mu, w_rest, yaw_row=False)
    d = result.r_P - produced.r_P
    rest_yaw = (-yaw_moment(p_fixed, f_fixed, result.r_P)
                + d[0] * produced.f_P[1] - d[1] * produced.f_P[0])
    alone = feasible_allocation(p[rest], f_rest, r_rest, mu, w_rest,
                                moment=np.array([0.0, 0.0, rest_yaw]))
    closed = pseudo_inverse_allocation(p, f_P, r_P, weights, fixed=fixed)
    closed_alone = pseudo_inverse_allocation(p[rest], f_rest, r_rest, w_rest)
    for j, f in fixed.items():
        assert np.array_equal(result.f_S[j], f)
        assert np.array_equal(closed[j], f)
    scale = np.linalg.norm(f_P)
    np.testing.assert_allclose(result.f_S[rest], alone.f_S, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(closed[rest], closed_alone, rtol=0, atol=1e-9 * scale)
    assert result.kind == alone.kind
    np.testing.assert_allclose(result.f_P, result.f_S.sum(axis=0), rtol=0, atol=1e-9 * scale)
    cop = p.T @ result.f_S[:, 2] / result.f_S[:, 2].sum()
    np.testing.assert_allclose(result.r_P, cop, rtol=0, atol=1e-9 * length_scale(p))
    np.testing.assert_allclose(result.f_P, alone.f_P + f_fixed.sum(axis=0), rtol=0,
                               atol=1e-9 * scale)
    if result.kind != AllocationKind.CLAMPED_COP:
        np.testing.assert_allclose(result.f_S[:, 2].sum(), f_P[2], rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(cop, r_P, rtol=0, atol=1e-9 * length_scale(p))


# ---------------------------------------------------------------------------
# Examples
# ---------------------------------------------------------------------------


def test_two_feet_closed_form_pulls_above_one_foot() -> None:
    p = two_feet()
    f_P = np.array([0.0, 0.0, -MASS * G])
    r_P = np.array([0.05, 0.10])  # above the left foot, towards its toe
    closed = pseudo_inverse_allocation(p, f_P, r_P)
    assert closed[:, 2].max() > 50.0  # right-foot heel would pull hard
    result = feasible_allocation(p, f_P, r_P, mu=0.6)
    assert result.kind == AllocationKind.CONSTRAINED
    assert result.min_closed_form_fz == closed[:, 2].max()
    assert result.f_S[:, 2].max() <= 0.0
    np.testing.assert_allclose(result.f_S.sum(axis=0), f_P, atol=1e-9)
    np.testing.assert_allclose(p.T @ result.f_S[:, 2] / f_P[2], r_P, atol=1e-12)
    # Same objective: the feasible answer costs more than the closed form.
    assert np.sum(result.f_S**2) > np.sum(closed**2)


def test_two_feet_closed_form_feasible_region_is_small() -> None:
    p = two_feet()
    f_P = np.array([0.0, 0.0, -MASS * G])
    xs = np.linspace(-FOOT_LENGTH / 2, FOOT_LENGTH / 2, 45)
    ys = np.linspace(-0.15, 0.15, 61)
    pushing = np.mean([
        pseudo_inverse_allocation(p, f_P, np.array([x, y]))[:, 2].max() <= 0.0
        for x in xs for y in ys
    ])
    assert 0.22 < pushing < 0.33
    for x in xs[::4]:
        for y in ys[::4]:
            result = feasible_allocation(p, f_P, np.array([x, y]), mu=0.6)
            assert result.kind != AllocationKind.CLAMPED_COP
            assert result.f_S[:, 2].max() <= 0.0


def test_centred_standing_is_closed_form() -> None:
    p = two_feet()
    f_P = np.array([10.0, -5.0, -MASS * G])
    result = feasible_allocation(p, f_P, np.zeros(2), mu=0.6)
    assert result.kind == AllocationKind.CLOSED_FORM
    np.testing.assert_allclose(result.f_S, np.tile(f_P / 8, (8, 1)), atol=1e-12)


def test_weights_unload_a_leg() -> None:
    p = two_feet()
    f_P = np.array([0.0, 0.0, -MASS * G])
    r_P = np.array([0.0, -0.1])  # above the right foot
    heavy_left = np.array([1e3] * 4 + [1.0] * 4)
    plain = pseudo_inverse_allocation(p, f_P, r_P)
    weighted = pseudo_inverse_allocation(p, f_P, r_P, heavy_left)
    assert np.abs(plain[:4, 2]).max() > 50.0
    assert np.abs(weighted[:4, 2]).max() < 1e-2 * MASS * G
    result = feasible_allocation(p, f_P, r_P, 0.6, heavy_left)
    assert result.kind == AllocationKind.CLOSED_FORM
    assert np.abs(result.f_S[:4]).max() < 1e-2 * MASS * G
    # Between the feet the left foot must carry part of the load; weights
    # still shift it to the right foot as far as the CoP allows.
    r_mid = np.array([0.0, -0.05])
    left_plain = feasible_allocation(p, f_P, r_mid, 0.6).f_S[:4, 2].sum()
    left_weighted = feasible_allocation(p, f_P, r_mid, 0.6, heavy_left).f_S[:4, 2].sum()
    assert abs(left_weighted) < abs(left_plain)


def test_explicit_points_keep_their_forces() -> None:
    p = two_feet()
    f_P = np.array([20.0, 0.0, -MASS * G])
    given_force = np.array([5.0, 1.0, -100.0])
    fixed = {0: given_force, 5: np.zeros(3)}
    result = feasible_allocation(p, f_P, np.array([0.02, 0.03]), 0.6, fixed=fixed)
    assert np.array_equal(result.f_S[0], given_force)
    assert np.array_equal(result.f_S[5], np.zeros(3))
    np.testing.assert_allclose(result.f_S.sum(axis=0), f_P, atol=1e-9)
    np.testing.assert_allclose(p.T @ result.f_S[:, 2] / f_P[2], [0.02, 0.03], atol=1e-12)
    closed = pseudo_inverse_allocation(p, f_P, np.array([0.02, 0.03]), fixed=fixed)
    assert np.array_equal(closed[0], given_force)
    np.testing.assert_allclose(closed.sum(axis=0), f_P, atol=1e-9)


def test_cop_outside_is_clamped_to_the_hull() -> None:
    p = two_feet()
    f_P = np.array([0.0, 0.0, -MASS * G])
    result = feasible_allocation(p, f_P, np.array([0.3, 0.02]), 0.6)
    assert result.kind == AllocationKind.CLAMPED_COP
    np.testing.assert_allclose(result.r_P, [0.11, 0.02], atol=1e-12)
    assert np.all(result.f_S[p[:, 0] < 0, 2] == 0.0)


def test_friction_limited_horizontal_force_saturates() -> None:
    p = two_feet()
    f_P = np.array([800.0, 0.0, -MASS * G])
    mu = 0.5
    result = feasible_allocation(p, f_P, np.array([0.05, 0.0]), mu)
    np.testing.assert_allclose(result.f_S[:, 0], -mu * result.f_S[:, 2], atol=1e-9)
    np.testing.assert_allclose(result.f_P[0], mu * MASS * G, atol=1e-9)


def test_single_point_and_no_vertical_force() -> None:
    p = np.array([[0.3, -0.2]])
    f_P = np.array([1.0, 2.0, -50.0])
    result = feasible_allocation(p, f_P, np.array([0.3, -0.2]), 0.5)
    assert result.kind == AllocationKind.CLOSED_FORM
    np.testing.assert_array_equal(result.f_S, f_P[None])
    moved = feasible_allocation(p, f_P, np.array([0.0, 0.0]), 0.5)
    assert moved.kind == AllocationKind.CLAMPED_COP
    np.testing.assert_array_equal(moved.r_P, [0.3, -0.2])
    lifted = feasible_allocation(two_feet(), np.array([0.0, 0.0, 10.0]), np.zeros(2), 0.5)
    assert lifted.kind == AllocationKind.CLAMPED_COP
    assert np.all(lifted.f_S == 0.0)


def test_collinear_closed_form_projects_the_cop() -> None:
    p = np.array([[0.0, 0.0], [0.1, 0.0], [0.3, 0.0]])
    f_P = np.array([0.0, 3.0, -30.0])
    f = pseudo_inverse_allocation(p, f_P, np.array([0.1, 0.05]))
    np.testing.assert_allclose(f.sum(axis=0), f_P, atol=1e-12)
    np.testing.assert_allclose(p.T @ f[:, 2] / f_P[2], [0.1, 0.0], atol=1e-12)
    result = feasible_allocation(p, f_P, np.array([0.1, 0.05]), 0.5)
    assert result.kind == AllocationKind.CLAMPED_COP
    np.testing.assert_allclose(result.r_P, [0.1, 0.0], atol=1e-12)


def test_input_validation() -> None:
    p = two_feet()
    with pytest.raises(ValueError):
        pseudo_inverse_allocation(p[:, :1], np.zeros(3), np.zeros(2))
    with pytest.raises(ValueError):
        feasible_allocation(p, np.zeros(2), np.zeros(2), 0.5)
    with pytest.raises(ValueError):
        feasible_allocation(p, np.zeros(3), np.zeros(2), 0.5, weights=-np.ones(8))
    with pytest.raises(ValueError):
        feasible_allocation(p, np.zeros(3), np.zeros(2), 0.5,
                            fixed={j: np.zeros(3) for j in range(8)})
