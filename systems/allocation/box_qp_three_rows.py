"""Least-norm QP with up to three equality rows and box bounds, solved exactly
on Python floats.

    minimise    sum_j x_j^2 / (2 v_j)
    subject to  sum_j x_j = c0,   sum_j a_j x_j = c1,   sum_j b_j x_j = c2,
                lower_j <= x_j <= upper_j

The shape of both sub-problems of the feasible allocation (docs/allocation.md):
the vertical loads (rows: total load and the two CoP moments) and each
horizontal axis (rows: total force and the centre row). With at most three
rows every reduced system is a 3 x 3 positive-definite solve, done here by an
unrolled Cholesky factorisation on Python floats (numpy's per-call overhead
dominates on these few-point problems). The same QP for any number of rows,
on numpy arrays, and the sweep budget both solvers read when called
(``box_qp.ACTIVE_SET_SWEEPS``) are in ``systems.allocation.box_qp``.
"""

from __future__ import annotations

import math
from operator import mul

from systems.allocation import box_qp
from systems.allocation.box_qp import InfeasibleError

_INF = math.inf

# The lower-triangular factor (l00, l10, l20, l11, l21, l22) of a 3 x 3 matrix.
Cholesky3 = tuple[float, float, float, float, float, float]
# A symmetric 3 x 3 matrix by its upper triangle (g00, g01, g02, g11, g12, g22).
Symmetric3 = tuple[float, float, float, float, float, float]
Vector3 = tuple[float, float, float]


def cholesky3(g00: float, g01: float, g02: float, g11: float, g12: float,
              g22: float) -> Cholesky3:
    """Cholesky factor of the symmetric matrix with upper triangle ``g``;
    raises InfeasibleError when it is (numerically) not positive definite."""
    if g00 <= 0.0:
        raise InfeasibleError("singular reduced system")
    l00 = math.sqrt(g00)
    l10 = g01 / l00
    l20 = g02 / l00
    d = g11 - l10 * l10
    if d <= 1e-12 * g11:
        raise InfeasibleError("singular reduced system")
    l11 = math.sqrt(d)
    l21 = (g12 - l20 * l10) / l11
    d = g22 - l20 * l20 - l21 * l21
    if d <= 1e-12 * g22:
        raise InfeasibleError("singular reduced system")
    return l00, l10, l20, l11, l21, math.sqrt(d)


def solve3(factor: Cholesky3, b0: float, b1: float, b2: float) -> Vector3:
    """``G^-1 b`` from the Cholesky factor of G."""
    l00, l10, l20, l11, l21, l22 = factor
    y0 = b0 / l00
    y1 = (b1 - l10 * y0) / l11
    y2 = (b2 - l20 * y0 - l21 * y1) / l22
    x2 = y2 / l22
    x1 = (y1 - l21 * x2) / l11
    return (y0 - l10 * x1 - l20 * x2) / l00, x1, x2


def solve_box_qp(
    row_a: list[float] | None,
    row_b: list[float] | None,
    inv_weights: list[float] | None,
    rhs: Vector3,
    lower: list[float],
    upper: list[float],
    tol: float,
    start_at_lower: list[int] | None = None,
) -> list[float]:
    """Exact solution of the QP above with ``v = inv_weights`` (None: all
    ones), rows ``a = row_a`` and ``b = row_b`` (None: row absent, its
    ``rhs`` entry 0) and ``c = rhs``. A bound is violated when exceeded by
    more than ``tol``.

    A few primal-dual active-set sweeps from the lower bounds
    ``start_at_lower`` usually find the optimal active set (checked: the KKT
    conditions hold). If not, the dual active-set method (Goldfarb-Idnani)
    specialised to bounds finishes: from a dual-feasible active set,
    repeatedly take the most violated bound and follow the dual path until it
    holds, releasing active bounds whose multipliers reach zero on the way. A
    bound is only added while the rows stay independent on the free points,
    so each reduced system is a 3 x 3 positive-definite solve (absent rows
    padded with an identity). Raises InfeasibleError when the constraints are
    inconsistent.
    """
    k = len(lower)
    v = [1.0] * k if inv_weights is None else inv_weights
    no_a = row_a is None
    no_b = row_b is None
    if no_a or no_b:
        zeros = [0.0] * k
        if no_a:
            row_a = zeros
        if no_b:
            row_b = zeros
    a = row_a
    b = row_b
    rhs0, rhs1, rhs2 = rhs

    def reduced_system(free: list[int], bound: list[int]) -> tuple[Symmetric3, Vector3]:
        """Gram matrix ``sum_j v_j (1, a_j, b_j)(1, a_j, b_j)^T`` over the
        free points, and the rows' right-hand side less the bound points."""
        g00 = g01 = g02 = g11 = g12 = g22 = 0.0
        for j in free:
            vj = v[j]
            aj = a[j]
            bj = b[j]
            va = vj * aj
            vb = vj * bj
            g00 += vj
            g01 += va
            g02 += vb
            g11 += va * aj
            g12 += va * bj
            g22 += vb * bj
        e0, e1, e2 = rhs
        for j in bound:
            beta = lower[j] if state[j] < 0 else upper[j]
            e0 -= beta
            e1 -= a[j] * beta
            e2 -= b[j] * beta
        return (g00, g01, g02, 1.0 if no_a else g11, g12, 1.0 if no_b else g22), (e0, e1, e2)

    num_rows = 1 + (not no_a) + (not no_b)
    max_a = 0.0 if no_a else max(map(abs, a))
    max_b = 0.0 if no_b else max(map(abs, b))

    def rows_checked(out: list[float]) -> list[float]:
        # Guard against a nearly singular reduced system: the rows must hold.
        tr = 1e-9 * sum(map(abs, out)) + 1e-300
        if (abs(rhs0 - sum(out)) > tr
                or (not no_a and abs(rhs1 - sum(map(mul, a, out))) > tr * max_a)
                or (not no_b and abs(rhs2 - sum(map(mul, b, out))) > tr * max_b)):
            raise InfeasibleError("equality rows not met")
        return out

    def solution(free: list[int], bound: list[int], m0: float, m1: float,
                 m2: float) -> list[float]:
        out = [0.0] * k
        for j in bound:
            out[j] = lower[j] if state[j] < 0 else upper[j]
        for j in free:
            x = v[j] * (m0 + m1 * a[j] + m2 * b[j])
            out[j] = lower[j] if x < lower[j] else upper[j] if x > upper[j] else x
        return rows_checked(out)

    state = [0] * k  # 0 free, -1 at lower bound, +1 at upper bound
    bound: list[int] = []
    if start_at_lower:
        for j in start_at_lower:
            state[j] = -1
        bound = list(start_at_lower)
    # Primal-dual active-set sweeps (bound every violated point, release every
    # bound with a negative multiplier): usually optimal within a few sweeps.
    # Whatever they end with is pruned to a dual-feasible set for the
    # Goldfarb-Idnani iteration, which guarantees termination.
    for _ in range(box_qp.ACTIVE_SET_SWEEPS):
        free = [j for j in range(k) if state[j] == 0]
        if len(free) < num_rows:
            break
        gram, e = reduced_system(free, bound)
        try:
            factor = cholesky3(*gram)
        except InfeasibleError:
            break
        m0, m1, m2 = solve3(factor, *e)
        changed = False
        for j in free:
            x = v[j] * (m0 + m1 * a[j] + m2 * b[j])
            if lower[j] - x > tol:
                state[j] = -1
                changed = True
            elif x - upper[j] > tol:
                state[j] = 1
                changed = True
        for j in bound:
            sj = state[j]
            beta = lower[j] if sj < 0 else upper[j]
            if sj * (beta / v[j] - (m0 + m1 * a[j] + m2 * b[j])) > 0.0:
                state[j] = 0
                changed = True
        if not changed:
            return solution(free, bound, m0, m1, m2)
        bound = [j for j in range(k) if state[j] != 0]
    # Prune to a dual-feasible active set: release the bound with the most
    # negative multiplier until none is negative.
    while bound:
        free = [j for j in range(k) if state[j] == 0]
        try:
            if len(free) < num_rows:
                raise InfeasibleError("too few free points")
            gram, e = reduced_system(free, bound)
            factor = cholesky3(*gram)
        except InfeasibleError:
            for j in bound:
                state[j] = 0
            bound = []
            break
        m0, m1, m2 = solve3(factor, *e)
        worst = 0.0
        jw = -1
        for j in bound:
            sj = state[j]
            beta = lower[j] if sj < 0 else upper[j]
            nu = -sj * (beta / v[j] - (m0 + m1 * a[j] + m2 * b[j]))
            if nu < worst:
                worst, jw = nu, j
        if jw < 0:
            break
        state[jw] = 0
        bound.remove(jw)
    # Goldfarb-Idnani: the Gram matrix and right-hand side are updated in
    # place as bounds are added and released.
    (g00, g01, g02, g11, g12, g22), (e0, e1, e2) = reduced_system(
        [j for j in range(k) if state[j] == 0], bound)
    fresh = True  # the system was assembled from scratch (no updates yet)
    p = -1  # the violated bound being made active
    sigma = beta_p = t = 0.0
    for _ in range(6 * k + 12):
        factor = cholesky3(g00, g01, g02, g11, g12, g22)
        m0, m1, m2 = solve3(factor, e0, e1, e2)
        if p < 0:
            worst = tol
            for j in range(k):
                if state[j] == 0:
                    x = v[j] * (m0 + m1 * a[j] + m2 * b[j])
                    if lower[j] - x > worst:
                        worst, p, sigma, beta_p = lower[j] - x, j, 1.0, lower[j]
                    elif x - upper[j] > worst:
                        worst, p, sigma, beta_p = x - upper[j], j, -1.0, upper[j]
            if p < 0:
                break
            t = 0.0
        vp = v[p]
        ap = a[p]
        bp = b[p]
        q0, q1, q2 = solve3(factor, 1.0, ap, bp)
        st = sigma * t * vp
        m0 -= st * q0
        m1 -= st * q1
        m2 -= st * q2
        xp = vp * (m0 + m1 * ap + m2 * bp + sigma * t)
        z = vp * (1.0 - vp * (q0 + ap * q1 + bp * q2))
        t_add = sigma * (beta_p - xp) / z if z > 1e-12 * vp else _INF
        t_release = _INF
        jd = -1
        sv = sigma * vp
        for j in bound:
            # j's bound multiplier nu (sign -sj) and its rate along the path
            sj = state[j]
            aj = a[j]
            bj = b[j]
            dnu = -sj * sv * (q0 + aj * q1 + bj * q2)
            if dnu < 0.0:
                beta = lower[j] if sj < 0 else upper[j]
                nu = -sj * (beta / v[j] - (m0 + m1 * aj + m2 * bj))
                ratio = (nu if nu > 0.0 else 0.0) / -dnu
                if ratio < t_release:
                    t_release, jd = ratio, j
        if t_add <= t_release:
            j = p
            state[j] = -1 if sigma > 0.0 else 1
            bound.append(j)
            sgn = -1.0
            beta = beta_p
            p = -1
        elif jd >= 0:
            t += t_release
            j = jd
            beta = lower[j] if state[j] < 0 else upper[j]
            state[j] = 0
            bound.remove(j)
            sgn = 1.0
        else:
            raise InfeasibleError("bounds and equality rows are inconsistent")
        fresh = False
        vj = sgn * v[j]
        aj = a[j]
        bj = b[j]
        va = vj * aj
        vb = vj * bj
        g00 += vj
        g01 += va
        g02 += vb
        g11 = 1.0 if no_a else g11 + va * aj
        g12 += va * bj
        g22 = 1.0 if no_b else g22 + vb * bj
        e0 += sgn * beta
        e1 += sgn * aj * beta
        e2 += sgn * bj * beta
    else:
        raise InfeasibleError("active-set iteration limit")
    free = [j for j in range(k) if state[j] == 0]
    if len(free) < num_rows:
        raise InfeasibleError("too few free points")
    if not fresh:
        # Final solve from scratch on the optimal active set.
        gram, e = reduced_system(free, bound)
        m0, m1, m2 = solve3(cholesky3(*gram), *e)
    return solution(free, bound, m0, m1, m2)
