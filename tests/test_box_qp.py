"""Tests of the box-constrained least-norm QP (systems.allocation.box_qp) against the same
problem solved by a general QP solver (MathematicalProgram with Clarabel at
tight tolerances), with and without the primal-dual sweeps that normally
precede the Goldfarb-Idnani iteration."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.solvers import ClarabelSolver, MathematicalProgram, SolverOptions

from systems.allocation import box_qp
from systems.allocation.box_qp import InfeasibleError
from systems.allocation.box_qp_three_rows import cholesky3, solve3, solve_box_qp


def general_qp(v: np.ndarray, A: np.ndarray, c: np.ndarray, lower: np.ndarray,
               upper: np.ndarray) -> np.ndarray:
    """argmin sum x^2 / (2 v) s.t. A x = c, lower <= x <= upper, by Clarabel."""
    scale = float(np.abs(c).max()) or 1.0
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(len(v))
    prog.AddQuadraticCost(np.diag(1.0 / v), np.zeros(len(v)), x, is_convex=True)
    prog.AddLinearEqualityConstraint(A, c / scale, x)
    prog.AddBoundingBoxConstraint(lower / scale, upper / scale, x)
    options = SolverOptions()
    for name in ("tol_gap_abs", "tol_gap_rel", "tol_feas", "tol_ktratio"):
        options.SetOption(ClarabelSolver.id(), name, 1e-12)
    result = ClarabelSolver().Solve(prog, None, options)
    assert result.is_success()
    return scale * result.GetSolution(x)


def random_problem(rng: np.random.Generator, num_rows: int, k: int):
    """Rows through a point strictly inside random bounds, so the problem is
    feasible; many bounds are active at the least-norm solution."""
    a = rng.uniform(-0.3, 0.3, k)
    b = rng.uniform(-0.3, 0.3, k)
    v = rng.uniform(0.2, 5.0, k)
    lower = np.where(rng.random(k) < 0.5, 0.0, -rng.uniform(0.0, 50.0, k))
    upper = np.where(rng.random(k) < 0.3, np.inf, lower + rng.uniform(1.0, 100.0, k))
    inside = lower + rng.uniform(0.05, 0.95, k) * np.minimum(upper - lower, 100.0)
    rows = [np.ones(k), a, b][:num_rows]
    A = np.array(rows)
    c = A @ inside
    rhs = (*c, *[0.0] * (3 - num_rows))
    row_a = a.tolist() if num_rows >= 2 else None
    row_b = b.tolist() if num_rows == 3 else None
    return v, A, c, rhs, row_a, row_b, lower, upper


@pytest.mark.parametrize("sweeps", [box_qp.ACTIVE_SET_SWEEPS, 0])
@pytest.mark.parametrize("num_rows", [1, 2, 3])
def test_matches_a_general_qp_solver(num_rows: int, sweeps: int,
                                     monkeypatch: pytest.MonkeyPatch) -> None:
    # With no sweeps the Goldfarb-Idnani iteration alone must find the optimum.
    monkeypatch.setattr(box_qp, "ACTIVE_SET_SWEEPS", sweeps)
    rng = np.random.default_rng(num_rows)
    for _ in range(40):
        k = int(rng.integers(num_rows, 13))
        v, A, c, rhs, row_a, row_b, lower, upper = random_problem(rng, num_rows, k)
        weights = None if rng.random() < 0.3 else v.tolist()
        v_used = np.ones(k) if weights is None else v
        x = np.array(solve_box_qp(row_a, row_b, weights, rhs, lower.tolist(), upper.tolist(),
                                  1e-12 * np.abs(c).max()))
        scale = np.abs(c).max() + np.abs(x).max()
        assert np.all(x >= lower) and np.all(x <= upper)
        np.testing.assert_allclose(A @ x, c, rtol=0, atol=1e-9 * scale)
        reference = general_qp(v_used, A, c, lower, upper)
        np.testing.assert_allclose(x, reference, rtol=0, atol=1e-6 * scale)


def test_one_row_without_active_bounds_is_the_weighted_split() -> None:
    v = [0.5, 1.0, 2.0]
    x = solve_box_qp(None, None, v, (7.0, 0.0, 0.0), [-100.0] * 3, [100.0] * 3, 1e-12)
    np.testing.assert_allclose(x, [1.0, 2.0, 4.0], rtol=1e-15)


def test_inconsistent_bounds_and_rows_raise() -> None:
    with pytest.raises(InfeasibleError):
        solve_box_qp(None, None, None, (10.0, 0.0, 0.0), [0.0] * 3, [1.0] * 3, 1e-12)
    with pytest.raises(InfeasibleError):
        # sum x = 1 and sum a x = 1 with a = (-1, 0, 1) and x >= 0 puts all
        # load on the last point, which its upper bound forbids.
        solve_box_qp([-1.0, 0.0, 1.0], None, None, (1.0, 1.0, 0.0), [0.0] * 3,
                     [1.0, 1.0, 0.5], 1e-12)


def test_cholesky3_solves_and_rejects_singular_systems() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        B = rng.normal(size=(3, 3))
        G = B @ B.T + 0.1 * np.eye(3)
        rhs = rng.normal(size=3)
        factor = cholesky3(G[0, 0], G[0, 1], G[0, 2], G[1, 1], G[1, 2], G[2, 2])
        np.testing.assert_allclose(solve3(factor, *rhs), np.linalg.solve(G, rhs), rtol=1e-10,
                                   atol=1e-12)
    with pytest.raises(InfeasibleError):
        cholesky3(1.0, 1.0, 0.0, 1.0, 0.0, 1.0)


@pytest.mark.parametrize("sweeps", [box_qp.ACTIVE_SET_SWEEPS, 0])
@pytest.mark.parametrize("num_rows", [1, 3, 5])
def test_general_rows_match_a_general_qp_solver(num_rows: int, sweeps: int,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    """``solve_box_qp_rows`` with rows of any shape (here random, as many as
    the yaw row's horizontal problem has), two-sided and one-sided bounds."""
    monkeypatch.setattr(box_qp, "ACTIVE_SET_SWEEPS", sweeps)
    rng = np.random.default_rng(10 + num_rows)
    for _ in range(40):
        k = int(rng.integers(num_rows + 1, 17))
        v = rng.uniform(0.2, 5.0, k)
        lower = np.where(rng.random(k) < 0.5, 0.0, -rng.uniform(0.0, 50.0, k))
        upper = np.where(rng.random(k) < 0.3, np.inf, lower + rng.uniform(1.0, 100.0, k))
        inside = lower + rng.uniform(0.05, 0.95, k) * np.minimum(upper - lower, 100.0)
        A = rng.uniform(-1.0, 1.0, (num_rows, k))
        c = A @ inside
        x = box_qp.solve_box_qp_rows(A, v, c, lower, upper, 1e-12 * np.abs(c).max())
        scale = np.abs(c).max() + np.abs(x).max()
        assert np.all(x >= lower) and np.all(x <= upper)
        np.testing.assert_allclose(A @ x, c, rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(x, general_qp(v, A, c, lower, upper), rtol=0,
                                   atol=1e-6 * scale)


def test_general_rows_inconsistent_with_bounds_raise() -> None:
    A = np.array([[1.0, 1.0, 1.0], [-1.0, 0.0, 1.0]])
    with pytest.raises(InfeasibleError):
        box_qp.solve_box_qp_rows(A, np.ones(3), np.array([1.0, 1.0]), np.zeros(3),
                                 np.array([1.0, 1.0, 0.5]), 1e-12)
