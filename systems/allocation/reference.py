"""The feasible allocation's problem (``systems.allocation.feasible``) through a
general solver.

The same lexicographic problem, (V) then (H) per axis (docs/allocation.md),
built with pydrake's MathematicalProgram and solved by Clarabel at tight
tolerances: the reference the dedicated method is tested against, and the
general-solver cost the benchmark compares it with. Not used by the
controller.
"""

from __future__ import annotations

import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram, SolutionResult, SolverOptions

_SOLVER = ClarabelSolver()
_OPTIONS = SolverOptions()
for _name in ("tol_gap_abs", "tol_gap_rel", "tol_feas", "tol_ktratio"):
    _OPTIONS.SetOption(ClarabelSolver.id(), _name, 1e-12)
_OPTIONS.SetOption(ClarabelSolver.id(), "max_iter", 500)


class ReferenceInfeasibleError(RuntimeError):
    """The general solver found the reference problem infeasible."""


def _min_weighted_norm(w: np.ndarray, A: np.ndarray, b: np.ndarray, lo: np.ndarray,
                       hi: np.ndarray) -> np.ndarray:
    """argmin sum w x^2 s.t. A x = b, lo <= x <= hi, by the general solver.

    Solved for x / s with s = max |b| (the problem is homogeneous in b, lo and
    hi), so the solver's absolute tolerances mean the same for a 10 N and a
    1000 N load."""
    scale = float(np.abs(b).max()) or 1.0
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(len(w))
    prog.AddQuadraticCost(np.diag(2.0 * w), np.zeros(len(w)), x, is_convex=True)
    prog.AddLinearEqualityConstraint(A, b / scale, x)
    prog.AddBoundingBoxConstraint(lo / scale, hi / scale, x)
    result = _SOLVER.Solve(prog, None, _OPTIONS)
    if result.get_solution_result() in (SolutionResult.kInfeasibleConstraints,
                                        SolutionResult.kInfeasibleOrUnbounded):
        raise ReferenceInfeasibleError(f"infeasible: {result.get_solution_result()}")
    if not result.is_success():
        raise RuntimeError(f"the reference QP failed: {result.get_solution_result()}")
    return scale * result.GetSolution(x)


def reference_allocation(p_xy: np.ndarray, f_P: np.ndarray, r_P: np.ndarray, mu: float,
                         weights: np.ndarray | None = None,
                         yaw: float | None = None) -> np.ndarray:
    """(V): min sum w f_z^2, sum f_z = f_zP, CoP = r_P, f_z <= 0; then (H) per
    axis: min sum w f_x^2, sum f_x = clip(f_xP, +-mu N), sum (x_j - x_cop) f_xj
    = 0 with x_cop the CoP of (V), |f_xj| <= mu (-f_zj). Rows are written
    relative to the centroid for conditioning.

    With ``yaw`` (N m), (H) is one problem over both axes with the yaw row
    ``sum_j (x_j - x_cop) f_yj - (y_j - y_cop) f_xj = yaw`` added; an axis
    whose force the pyramids cannot carry is saturated (every point at
    ``+-mu n_j``), as in the feasible allocation. Raises ReferenceInfeasibleError
    when the yaw moment cannot be produced."""
    k = len(p_xy)
    w = np.ones(k) if weights is None else np.asarray(weights, dtype=float)
    c = p_xy.mean(axis=0)
    d = p_xy - c
    A = np.vstack([np.ones(k), d.T])
    b = f_P[2] * np.array([1.0, *(r_P - c)])
    f_z = np.minimum(_min_weighted_norm(w, A, b, np.full(k, -np.inf), np.zeros(k)), 0.0)
    load = -f_z
    N = load.sum()
    cop = d.T @ load / N
    out = np.zeros((k, 3))
    out[:, 2] = f_z
    if yaw is not None:
        out[:, :2] = _horizontal_with_yaw(w, d - cop, load, f_P, mu, yaw)
        return out
    for axis in range(2):
        F = float(np.clip(f_P[axis], -mu * N, mu * N))
        A = np.vstack([np.ones(k), d[:, axis] - cop[axis]])
        out[:, axis] = _min_weighted_norm(w, A, np.array([F, 0.0]), -mu * load, mu * load)
    return out


def _horizontal_with_yaw(w: np.ndarray, e: np.ndarray, load: np.ndarray, f_P: np.ndarray,
                         mu: float, yaw: float) -> np.ndarray:
    """(H) with the yaw row over both axes; ``e``: positions relative to the CoP."""
    k = len(w)
    N = load.sum()
    out = np.zeros((k, 2))
    free = []
    for axis in range(2):
        if abs(f_P[axis]) >= mu * N * (1.0 - 1e-12):
            out[:, axis] = np.copysign(mu, f_P[axis]) * load
        else:
            free.append(axis)
    fixed_yaw = float(e[:, 0] @ out[:, 1] - e[:, 1] @ out[:, 0])
    if not free:
        if abs(yaw - fixed_yaw) > 1e-9 * N:
            raise ReferenceInfeasibleError("both axes saturated: the yaw moment is fixed")
        return out
    n = k * len(free)
    rows, rhs = [], []
    yaw_row = np.zeros(n)
    for i, axis in enumerate(free):
        block = slice(i * k, (i + 1) * k)
        for coefficients, target in ((np.ones(k), f_P[axis]), (e[:, axis], 0.0)):
            row = np.zeros(n)
            row[block] = coefficients
            rows.append(row)
            rhs.append(target)
        yaw_row[block] = -e[:, 1] if axis == 0 else e[:, 0]
    rows.append(yaw_row)
    rhs.append(yaw - fixed_yaw)
    x = _min_weighted_norm(np.tile(w, len(free)), np.array(rows), np.array(rhs),
                           np.tile(-mu * load, len(free)), np.tile(mu * load, len(free)))
    for i, axis in enumerate(free):
        out[:, axis] = x[i * k:(i + 1) * k]
    return out
