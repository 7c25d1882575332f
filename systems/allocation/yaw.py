"""The yaw row of the feasible allocation (docs/allocation.md, "The yaw row").

Eqs (23)-(24) distribute x-forces by the points' x and y-forces by their y,
so the horizontal forces leave a moment about the vertical through the CoP
that nobody asked for. The feasible allocation adds one row to its
horizontal sub-problem (H),

    sum_j (x_j - x_P) f_yj - (y_j - y_P) f_xj = tau        (the yaw row)

with ``tau`` the desired (ground-applied) yaw moment, default zero. The row
couples the two axes; the vertical forces are untouched. Here: the yaw
moment itself, the minimum-norm correction that adds the row to a solution
of the other rows (the closed form when no bound is active), and (H) with
the row and the friction pyramids.
"""

from __future__ import annotations

import math
from operator import mul

import numpy as np

from systems.allocation.box_qp import (
    ACTIVE_SET_SWEEPS,
    InfeasibleError,
    solve_box_qp_rows,
    update_bound_states,
)
from systems.allocation.closed_form import centroid_moments
from systems.allocation.vertical import FORCE_TOL

# The yaw row counts as dependent on the force and centre rows (collinear
# points, one location) when its gain is below this fraction of the
# points' second moment: the yaw moment is then what the other rows give.
YAW_GAIN_TOL = 1e-9
# Bisection steps on the share of a yaw request that cannot be met in full.
_YAW_BISECTION_STEPS = 40


def yaw_moment(p_xy: np.ndarray, f_S: np.ndarray, r_P: np.ndarray) -> float:
    """``sum_j ((p_j - r_P) x f_j)_z``: the yaw moment of the forces ``f_S``
    (k, 3) at the points ``p_xy`` (k, 2) about the vertical through ``r_P``."""
    d = np.asarray(p_xy, dtype=float) - np.asarray(r_P, dtype=float)[:2]
    f = np.asarray(f_S, dtype=float)
    return float(d[:, 0].dot(f[:, 1]) - d[:, 1].dot(f[:, 0]))


def yaw_about(xs: list[float], ys: list[float], f_xs: list[float], f_ys: list[float],
              ax: float, ay: float) -> float:
    """The yaw moment of the horizontal forces about the vertical through (ax, ay)."""
    return (sum(map(mul, xs, f_ys)) - sum(map(mul, ys, f_xs))
            - ax * sum(f_ys) + ay * sum(f_xs))


def yaw_direction(rel_xs: list[float], rel_ys: list[float], v: list[float] | None,
                  m_xx: float, m_xy: float, m_yy: float, x_row: bool, y_row: bool,
                  degenerate: float, x_free: bool = True, y_free: bool = True
                  ) -> tuple[list[float], list[float], float] | None:
    """The minimum-norm change of the horizontal forces that keeps the force
    sums and the centre rows (``x_row``, ``y_row``: present) and changes the
    yaw moment by its gain: ``g = W^-1`` times the yaw row's part orthogonal
    to the other rows, ``g_xj = -v_j (d_yj - b_x d_xj)``,
    ``g_yj = v_j (d_xj - b_y d_yj)`` with ``b_x = M_xy / M_xx`` (0 without the
    x centre row). ``rel_*``: coordinates relative to the weighted centroid;
    ``degenerate``: the second moment below which a direction has no spread.
    Returns (g_x, g_y, gain), or None when the yaw row depends on the others
    (collinear points, one location) or no axis is free."""
    bx = m_xy / m_xx if x_row else 0.0
    by = m_xy / m_yy if y_row else 0.0
    gain = 0.0
    g_x = [0.0] * len(rel_xs)
    g_y = [0.0] * len(rel_xs)
    if x_free:
        g_x = [bx * dx - dy for dx, dy in zip(rel_xs, rel_ys, strict=False)]
        gain += m_yy - bx * m_xy
    if y_free:
        g_y = [dx - by * dy for dx, dy in zip(rel_xs, rel_ys, strict=False)]
        gain += m_xx - by * m_xy
    if not gain > max(YAW_GAIN_TOL * (m_xx + m_yy), degenerate):
        return None
    if v is not None:
        g_x = list(map(mul, v, g_x))
        g_y = list(map(mul, v, g_y))
    return g_x, g_y, gain


def add_yaw_row(rel_xs: list[float], rel_ys: list[float], v: list[float] | None,
                moments: tuple[float, float, float], rows: tuple[bool, bool], degenerate: float,
                f_xs: list[float], f_ys: list[float], ax: float, ay: float,
                tau: float) -> tuple[list[float], list[float]]:
    """The forces ``f_xs``, ``f_ys`` (a minimum-norm solution of the force
    sums and centre rows, e.g. eqs 23-24) changed by the least weighted norm
    that makes their yaw moment about the vertical through (ax, ay) equal
    ``tau``; unchanged when the yaw row depends on the others."""
    direction = yaw_direction(rel_xs, rel_ys, v, *moments, *rows, degenerate)
    if direction is None:
        return f_xs, f_ys
    g_x, g_y, gain = direction
    s = (tau - yaw_about(rel_xs, rel_ys, f_xs, f_ys, ax, ay)) / gain
    return ([f + s * g for f, g in zip(f_xs, g_x, strict=False)],
            [f + s * g for f, g in zip(f_ys, g_y, strict=False)])


def horizontal_with_yaw(xs: list[float], ys: list[float], loads: list[float],
                        v: list[float] | None, f_x: float, f_y: float, mu: float,
                        spread_tol: float, ax: float | None, ay: float | None,
                        tau: float) -> tuple[list[float], list[float]]:
    """(H) with the yaw row for the loaded points (``loads`` n_j > 0):
    minimum ``sum w (f_x^2 + f_y^2)`` with the force sums, the centre rows
    ``sum (x_j - x_c) f_xj = 0``, ``sum (y_j - y_c) f_yj = 0`` ((x_c, y_c): the
    loads' CoP), the yaw moment ``tau`` about the vertical through (ax, ay)
    and ``|f_xj|, |f_yj| <= mu n_j`` (``ax``, ``ay`` None: about the loads' CoP).

    Priority where that is not feasible: the force first (an axis the
    pyramids cannot carry is saturated, ``f_j = +-mu n_j``, as without the
    row), then the yaw moment: the largest share of the requested yaw (about
    the CoP) that the pyramids allow, by bisection. A zero yaw about the CoP
    is always feasible with the force (the proportional split has it)."""
    k = len(xs)
    total_load = sum(loads)
    capacity = mu * total_load
    x_c = sum(map(mul, loads, xs)) / total_load
    y_c = sum(map(mul, loads, ys)) / total_load
    limits = [mu * nj for nj in loads]
    x_free = abs(f_x) < capacity * (1.0 - 1e-12)
    y_free = abs(f_y) < capacity * (1.0 - 1e-12)
    F_x = f_x if x_free else math.copysign(capacity, f_x)
    F_y = f_y if y_free else math.copysign(capacity, f_y)
    # The requested yaw moment about the vertical through the loads' CoP.
    tau_c = tau if ax is None or ay is None else tau + (ax - x_c) * F_y - (ay - y_c) * F_x
    s1, cx, cy, dxs, dys, m_xx, m_xy, m_yy = centroid_moments(xs, ys, v)
    degenerate = s1 * spread_tol * spread_tol
    x_row = m_xx > degenerate
    y_row = m_yy > degenerate
    vs = [1.0] * k if v is None else v
    # Eqs (23)-(24) on the loaded points, centred on their CoP (an axis the
    # pyramids cannot carry: every point saturated).
    if x_free:
        slope = (x_c - cx) * F_x / m_xx if x_row else 0.0
        f_xs = [vj * (F_x / s1 + slope * dx) for vj, dx in zip(vs, dxs, strict=False)]
    else:
        f_xs = [math.copysign(h, F_x) for h in limits]
    if y_free:
        slope = (y_c - cy) * F_y / m_yy if y_row else 0.0
        f_ys = [vj * (F_y / s1 + slope * dy) for vj, dy in zip(vs, dys, strict=False)]
    else:
        f_ys = [math.copysign(h, F_y) for h in limits]
    direction = yaw_direction(dxs, dys, v, m_xx, m_xy, m_yy, x_row, y_row, degenerate, x_free,
                              y_free)
    if direction is not None:
        g_x, g_y, gain = direction
        s = (tau_c - yaw_about(dxs, dys, f_xs, f_ys, x_c - cx, y_c - cy)) / gain
        f_xs = [f + s * g for f, g in zip(f_xs, g_x, strict=False)]
        f_ys = [f + s * g for f, g in zip(f_ys, g_y, strict=False)]
    tol = FORCE_TOL * (abs(F_x) + abs(F_y) + capacity)
    if all(-h - tol <= a <= h + tol and -h - tol <= b <= h + tol
           for a, b, h in zip(f_xs, f_ys, limits, strict=False)):
        return f_xs, f_ys
    ex = [x - x_c for x in xs]
    ey = [y - y_c for y in ys]
    out = _active_set_with_yaw(ex, ey, vs, (F_x, F_y), (x_free, y_free), (x_row, y_row),
                               direction is not None, tau_c, limits, (f_xs, f_ys), tol)
    if out is not None:
        return out
    return _horizontal_qp(xs, ys, loads, vs, (F_x, F_y), (x_free, y_free), (x_row, y_row),
                          direction is not None, (x_c, y_c), limits, tau_c, tol)


def _active_set_with_yaw(ex: list[float], ey: list[float], vs: list[float],
                         F: tuple[float, float], free: tuple[bool, bool],
                         centre: tuple[bool, bool], yaw_row: bool, tau_c: float,
                         limits: list[float], start: tuple[list[float], list[float]],
                         tol: float) -> tuple[list[float], list[float]] | None:
    """(H') by primal-dual active-set steps on Python floats: on the points
    not at a bound, ``f_aj = v_j (alpha_a + beta_a e_aj + t c_aj)`` for each
    free axis a (``e``: coordinates relative to the CoP, ``c_x = -e_y``,
    ``c_y = e_x``: the yaw row). The five rows' system is an arrow: for a
    given yaw multiplier t each axis is a 2 x 2 solve, and t follows from the
    yaw row. ``start``: the unconstrained minimum (a saturated axis: its
    fixed forces). Returns None when the steps do not settle or the reduced
    system is singular; the caller then uses the general box QP."""
    axes = [a for a in (0, 1) if free[a]]
    coords = (ex, ey)
    yaw_coefficients = ([-e for e in ey], ex)
    target = tau_c
    if not free[0]:
        target += sum(map(mul, ey, start[0]))
    if not free[1]:
        target -= sum(map(mul, ex, start[1]))
    state = {a: [1 if f > h else -1 if f < -h else 0 for f, h in zip(start[a], limits,
                                                                         strict=False)]
             for a in axes}
    for _ in range(ACTIVE_SET_SWEEPS):
        r_yaw = target
        s_cc = 0.0
        num = den = 0.0
        solved = {}
        for a in axes:
            e = coords[a]
            c = yaw_coefficients[a]
            s1 = se = see = sc = sec = 0.0
            r0 = F[a]
            r1 = 0.0
            for j, sj in enumerate(state[a]):
                if sj == 0:
                    vj = vs[j]
                    ve = vj * e[j]
                    vc = vj * c[j]
                    s1 += vj
                    se += ve
                    see += ve * e[j]
                    sc += vc
                    sec += ve * c[j]
                    s_cc += vc * c[j]
                else:
                    b = sj * limits[j]
                    r0 -= b
                    r1 -= e[j] * b
                    r_yaw -= c[j] * b
            if s1 <= 0.0:
                return None
            if centre[a]:
                det = s1 * see - se * se
                if not det > 1e-12 * s1 * see:
                    return None
                p = ((see * r0 - se * r1) / det, (s1 * r1 - se * r0) / det)
                q = ((see * sc - se * sec) / det, (s1 * sec - se * sc) / det)
            else:
                p = (r0 / s1, 0.0)
                q = (sc / s1, 0.0)
            num += sc * p[0] + sec * p[1]
            den += sc * q[0] + sec * q[1]
            solved[a] = (p, q)
        t = 0.0
        if yaw_row:
            gain = s_cc - den
            if not gain > 1e-12 * s_cc:
                return None
            t = (r_yaw - num) / gain
        changed = False
        values = {}
        for a in axes:
            (p0, p1), (q0, q1) = solved[a]
            alpha = p0 - t * q0
            beta = p1 - t * q1
            x = [vj * (alpha + beta * ej + t * cj)
                 for vj, ej, cj in zip(vs, coords[a], yaw_coefficients[a], strict=False)]
            values[a] = x
            changed = update_bound_states(x, limits, state[a], tol) or changed
        if changed:
            continue
        out = [start[0], start[1]]
        for a in axes:
            out[a] = [sj * h if sj else (h if xj > h else -h if xj < -h else xj)
                      for sj, h, xj in zip(state[a], limits, values[a], strict=False)]
        # Guard against a nearly singular reduced system: the rows must hold.
        tr = 1e-9 * (sum(map(abs, out[0])) + sum(map(abs, out[1]))) + 1e-300
        scale = max(map(abs, ex)) + max(map(abs, ey)) + 1e-300
        yaw = sum(map(mul, ex, out[1])) - sum(map(mul, ey, out[0]))
        if any(abs(sum(out[a]) - F[a]) > tr for a in axes) or any(
                centre[a] and abs(sum(map(mul, coords[a], out[a]))) > tr * scale for a in axes
        ) or (yaw_row and abs(yaw - tau_c) > tr * scale):
            return None
        return out[0], out[1]
    return None


def _horizontal_qp(xs: list[float], ys: list[float], loads: list[float], vs: list[float],
                   F: tuple[float, float], free: tuple[bool, bool], centre: tuple[bool, bool],
                   yaw_row: bool, cop: tuple[float, float], limits: list[float],
                   tau_c: float, tol: float) -> tuple[list[float], list[float]]:
    """(H) with the yaw row where a pyramid binds: the box QP over the free
    axes' forces, with the yaw request reduced by bisection if the pyramids
    cannot carry it."""
    k = len(xs)
    ex = np.array(xs) - cop[0]
    ey = np.array(ys) - cop[1]
    h = np.array(limits)
    fixed = {axis: np.copysign(h, F[axis]) for axis in range(2) if not free[axis]}
    axes = [axis for axis in range(2) if free[axis]]
    n = k * len(axes)
    rows: list[np.ndarray] = []
    rhs: list[float] = []
    for i, axis in enumerate(axes):
        block = slice(i * k, (i + 1) * k)
        row = np.zeros(n)
        row[block] = 1.0
        rows.append(row)
        rhs.append(F[axis])
        if centre[axis]:
            row = np.zeros(n)
            row[block] = ex if axis == 0 else ey
            rows.append(row)
            rhs.append(0.0)
    # Yaw of the saturated axis about the CoP (zero up to rounding).
    fixed_yaw = (-(ey @ fixed[0]) if 0 in fixed else 0.0) + (ex @ fixed[1] if 1 in fixed else 0.0)
    if yaw_row:
        row = np.zeros(n)
        for i, axis in enumerate(axes):
            row[i * k:(i + 1) * k] = -ey if axis == 0 else ex
        rows.append(row)
        rhs.append(tau_c - fixed_yaw)
    R = np.array(rows)
    b = np.array(rhs)
    v = np.tile(np.array(vs), len(axes))
    lower = np.tile(-h, len(axes))
    upper = np.tile(h, len(axes))

    def solve(share: float) -> np.ndarray:
        if yaw_row:
            b[-1] = share * (tau_c - fixed_yaw)
        return solve_box_qp_rows(R, v, b, lower, upper, tol)

    try:
        x = solve(1.0)
    except InfeasibleError:
        # Force first: the yaw request scaled down to the largest share the
        # pyramids carry (zero is always feasible).
        lo, hi = 0.0, 1.0
        try:
            x = solve(0.0)
        except InfeasibleError:
            # Rounding at the edge of the pyramids: the proportional split.
            total = sum(loads)
            x = np.concatenate([np.array(loads) * (F[axis] / total) for axis in axes])
        for _ in range(_YAW_BISECTION_STEPS if yaw_row else 0):
            mid = 0.5 * (lo + hi)
            try:
                x = solve(mid)
                lo = mid
            except InfeasibleError:
                hi = mid
    out = {axis: x[i * k:(i + 1) * k] for i, axis in enumerate(axes)}
    out.update(fixed)
    return out[0].tolist(), out[1].tolist()
