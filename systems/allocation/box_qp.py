"""Least-norm QP with equality rows and box bounds, solved exactly.

    minimise    sum_j x_j^2 / (2 v_j)
    subject to  R x = c,   lower_j <= x_j <= upper_j

``solve_box_qp_rows`` solves it for any independent rows R on numpy arrays
(the horizontal sub-problem with the yaw row, docs/allocation.md). Here too
is what every active-set solve of the allocation shares: the sweep budget
``ACTIVE_SET_SWEEPS``, ``InfeasibleError`` and one pass over bound states.
The rows of the shape (1, a_j, b_j), at most three, have their own solver on
Python floats (``systems.allocation.box_qp_three_rows``).
"""

from __future__ import annotations

import math

import numpy as np

# Primal-dual active-set sweeps tried before the dual active-set iteration
# (also the budget of the allocation's own active-set steps).
ACTIVE_SET_SWEEPS = 6
_INF = math.inf


def update_bound_states(x: list[float], limits: list[float], state: list[int],
                        tol: float) -> bool:
    """One active-set pass over box bounds |x_j| <= limits_j: each ``state[j]``
    becomes +1 / -1 where x_j is beyond its upper / lower bound, 0 where it is
    clearly inside, and stays as it is within ``tol`` of a bound. Whether any
    state changed."""
    changed = False
    for j, xj in enumerate(x):
        h = limits[j]
        if xj > h + tol:
            new = 1
        elif xj < -h - tol:
            new = -1
        elif -h + tol < xj < h - tol:
            new = 0
        else:
            continue  # within tolerance of a bound: keep the current state
        if new != state[j]:
            state[j] = new
            changed = True
    return changed


class InfeasibleError(Exception):
    """The rows and bounds are inconsistent, or a reduced system is singular."""


def solve_box_qp_rows(
    rows: np.ndarray,
    inv_weights: np.ndarray,
    rhs: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    tol: float,
) -> np.ndarray:
    """The QP above for any number of independent equality rows ``rows @ x =
    rhs`` (rows: (m, n)), by the same two methods as :func:`solve_box_qp`
    on numpy arrays: primal-dual active-set sweeps, then the dual active-set
    method of Goldfarb and Idnani from the unconstrained minimum. Used where
    the rows do not have the ``(1, a_j, b_j)`` shape (the horizontal
    sub-problem with the yaw row couples the x and y forces). Raises
    InfeasibleError when the constraints are inconsistent."""
    R = np.asarray(rows, dtype=float)
    v = np.asarray(inv_weights, dtype=float)
    n = R.shape[1]

    def multipliers(G: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``G^-1 e`` and the Cholesky factor; singular G is an InfeasibleError."""
        try:
            factor = np.linalg.cholesky(G)
        except np.linalg.LinAlgError as error:
            raise InfeasibleError("singular reduced system") from error
        if np.any(np.diag(factor) ** 2 <= 1e-12 * np.diag(G)):
            raise InfeasibleError("singular reduced system")
        return np.linalg.solve(G, e), factor

    def reduced(state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        free = state == 0
        G = (R[:, free] * v[free]) @ R[:, free].T
        beta = np.where(state < 0, lower, upper)
        bound = ~free
        return G, rhs - R[:, bound] @ beta[bound]

    def solution(state: np.ndarray, lam: np.ndarray) -> np.ndarray:
        x = np.clip(v * (R.T @ lam), lower, upper)
        x[state < 0] = lower[state < 0]
        x[state > 0] = upper[state > 0]
        tr = 1e-9 * np.abs(x).sum() + 1e-300
        if np.any(np.abs(R @ x - rhs) > tr * (np.abs(R).max(axis=1) + 1e-300)):
            raise InfeasibleError("equality rows not met")
        return x

    def multipliers_of_bounds(state: np.ndarray, lam: np.ndarray) -> np.ndarray:
        # Zero for free points (whose bound may be infinite).
        beta = np.where(state < 0, lower, np.where(state > 0, upper, 0.0))
        return -state * (beta / v - R.T @ lam)

    # Primal-dual active-set sweeps from the unconstrained minimum's violations.
    state = np.zeros(n, dtype=int)
    for _ in range(ACTIVE_SET_SWEEPS):
        try:
            lam, _ = multipliers(*reduced(state))
        except InfeasibleError:
            break
        x = v * (R.T @ lam)
        new = state.copy()
        free = state == 0
        new[free & (lower - x > tol)] = -1
        new[free & (x - upper > tol)] = 1
        new[(state != 0) & (multipliers_of_bounds(state, lam) < 0.0)] = 0
        if np.array_equal(new, state):
            return solution(state, lam)
        state = new
    # Goldfarb-Idnani from the unconstrained minimum (no bound active).
    state = np.zeros(n, dtype=int)
    G = (R * v) @ R.T
    e = np.array(rhs, dtype=float)
    p = -1
    sigma = beta_p = t = 0.0
    for _ in range(6 * n + 12):
        lam, factor = multipliers(G, e)
        if p < 0:
            x = v * (R.T @ lam)
            free = state == 0
            below = np.where(free, lower - x, -_INF)
            above = np.where(free, x - upper, -_INF)
            j_below, j_above = int(np.argmax(below)), int(np.argmax(above))
            if max(below[j_below], above[j_above]) <= tol:
                break
            if below[j_below] >= above[j_above]:
                p, sigma, beta_p = j_below, 1.0, lower[j_below]
            else:
                p, sigma, beta_p = j_above, -1.0, upper[j_above]
            t = 0.0
        vp = v[p]
        rp = R[:, p]
        q = np.linalg.solve(G, rp)
        lam = lam - sigma * t * vp * q
        xp = vp * (rp @ lam + sigma * t)
        z = vp * (1.0 - vp * (rp @ q))
        t_add = sigma * (beta_p - xp) / z if z > 1e-12 * vp else _INF
        t_release = _INF
        jd = -1
        bound = np.flatnonzero(state)
        if bound.size:
            dnu = -state[bound] * sigma * vp * (R[:, bound].T @ q)
            nu = np.maximum(multipliers_of_bounds(state, lam)[bound], 0.0)
            falling = dnu < 0.0
            if np.any(falling):
                ratios = np.where(falling, nu / np.where(falling, -dnu, 1.0), _INF)
                i = int(np.argmin(ratios))
                t_release, jd = float(ratios[i]), int(bound[i])
        if t_add <= t_release:
            state[p] = -1 if sigma > 0.0 else 1
            G = G - vp * np.outer(rp, rp)
            e = e - beta_p * rp
            p = -1
        elif jd >= 0:
            t += t_release
            beta = lower[jd] if state[jd] < 0 else upper[jd]
            state[jd] = 0
            rj = R[:, jd]
            G = G + v[jd] * np.outer(rj, rj)
            e = e + beta * rj
        else:
            raise InfeasibleError("bounds and equality rows are inconsistent")
    else:
        raise InfeasibleError("active-set iteration limit")
    lam, _ = multipliers(*reduced(state))
    return solution(state, lam)
