"""The vertical sub-problem (V) of the feasible allocation (docs/allocation.md):

    minimise   sum_j w_j f_zj^2
    subject to sum_j f_zj = f_zP,   sum_j p_j f_zj = r_P f_zP,   f_zj <= 0

written for the loads ``n_j = -f_zj >= 0`` summing to ``N = -f_zP > 0``, on
the centroid-relative coordinates of a ``SupportGeometry``. Inside the convex
hull of the points it is solved by active-set steps; a CoP outside the hull
is moved to the nearest hull point, where only the points on the supporting
edge (or at the vertex) can carry load.
"""

from __future__ import annotations

import math
from operator import mul

from systems.allocation.box_qp import ACTIVE_SET_SWEEPS, InfeasibleError
from systems.allocation.box_qp_three_rows import cholesky3, solve3, solve_box_qp
from systems.allocation.closed_form import SupportGeometry
from systems.support_polygon import Point, convex_hull

# Forces within FORCE_TOL * |f_zP| of a bound count as satisfying it.
FORCE_TOL = 1e-12
_INF = math.inf


def _share_at_one_location(points: list[int], inv_weights: list[float] | None, N: float,
                           loads: list[float]) -> None:
    """Load N on points at one location: minimum norm, ``n_j ~ 1 / w_j``."""
    if inv_weights is None:
        each = N / len(points)
        for j in points:
            loads[j] = each
    else:
        s = sum(inv_weights[j] for j in points)
        for j in points:
            loads[j] = N * inv_weights[j] / s


def _load_segment(points: list[int], along: list[float], inv_weights: list[float] | None,
                  N: float, cop_s: float, length_tol: float, loads: list[float]) -> None:
    """Load N on ``points`` of a line, coordinates ``along`` it, with the
    CoP at ``cop_s`` within their extent; writes the loads into ``loads``."""
    smin = min(along)
    smax = max(along)
    if cop_s <= smin + length_tol:
        _share_at_one_location([j for j, s in zip(points, along, strict=False)
                                if s <= smin + length_tol], inv_weights, N, loads)
        return
    if cop_s >= smax - length_tol:
        _share_at_one_location([j for j, s in zip(points, along, strict=False)
                                if s >= smax - length_tol], inv_weights, N, loads)
        return
    m = len(along)
    if m == 2:
        # Two points: the CoP alone fixes the split.
        lam = (cop_s - along[0]) / (along[1] - along[0])
        first, second = points
        loads[first] = (1.0 - lam) * N
        loads[second] = lam * N
        return
    v = None if inv_weights is None else [inv_weights[j] for j in points]
    sbar = sum(along) / m if v is None else sum(map(mul, v, along)) / sum(v)
    try:
        x = solve_box_qp([s - sbar for s in along], None, v, (N, (cop_s - sbar) * N, 0.0),
                         [0.0] * m, [_INF] * m, FORCE_TOL * N)
    except InfeasibleError:
        # Not reached in exact arithmetic (cop_s is strictly inside); keep a
        # feasible answer: split N between the two extreme points.
        lam = (cop_s - smin) / (smax - smin)
        loads[points[along.index(smin)]] += (1.0 - lam) * N
        loads[points[along.index(smax)]] += lam * N
        return
    for j, xj in zip(points, x, strict=False):
        loads[j] = xj


def _load_at_boundary(xs: list[float], ys: list[float], inv_weights: list[float] | None,
                      hull: list[Point], N: float, cop_x: float, cop_y: float,
                      length_tol: float, loads: list[float]) -> None:
    """Load N with the CoP at the point of the hull's boundary nearest
    (cop_x, cop_y)."""
    best = _INF
    a = b = hull[0]
    tau = 0.0
    h = len(hull)
    for i in range(h):
        ax, ay = hull[i]
        bx, by = hull[(i + 1) % h]
        ex = bx - ax
        ey = by - ay
        ti = ((cop_x - ax) * ex + (cop_y - ay) * ey) / (ex * ex + ey * ey)
        ti = 0.0 if ti < 0.0 else 1.0 if ti > 1.0 else ti
        d2 = (cop_x - ax - ti * ex) ** 2 + (cop_y - ay - ti * ey) ** 2
        if d2 < best:
            best, a, b, tau = d2, hull[i], hull[(i + 1) % h], ti
    ax, ay = a
    bx, by = b
    ex = bx - ax
    ey = by - ay
    length = math.hypot(ex, ey)
    if tau * length <= length_tol or (1.0 - tau) * length <= length_tol:
        vx, vy = (ax, ay) if tau * length <= length_tol else (bx, by)
        near = [j for j in range(len(xs))
                if math.hypot(xs[j] - vx, ys[j] - vy) <= length_tol]
        _share_at_one_location(near, inv_weights, N, loads)
        return
    tx = ex / length
    ty = ey / length
    on_edge = []
    along = []
    for j in range(len(xs)):
        px = xs[j] - ax
        py = ys[j] - ay
        if abs(tx * py - ty * px) <= length_tol:
            on_edge.append(j)
            along.append(tx * px + ty * py)
    _load_segment(on_edge, along, inv_weights, N, tau * length, length_tol, loads)


def _hull_and_inside_distance(geometry: SupportGeometry, ex: float,
                              ey: float) -> tuple[list[Point], float]:
    """Convex hull of the centroid-relative points and the least signed
    distance of the centroid-relative point (ex, ey) to its edges (negative:
    outside)."""
    hull = convex_hull(list(zip(geometry.rel_xs, geometry.rel_ys, strict=True)))
    h = len(hull)
    dmin = _INF
    for i in range(h):
        ax, ay = hull[i]
        bx, by = hull[(i + 1) % h]
        hx = bx - ax
        hy = by - ay
        dmin = min(dmin, (hx * (ey - ay) - hy * (ex - ax)) / math.hypot(hx, hy))
    return hull, dmin


def _vertical_active_set(dxs: list[float], dys: list[float], inv_weights: list[float] | None,
                         N: float, ex: float, ey: float, free: list[int]) -> list[float] | None:
    """(V) inside the hull by primal-dual active-set (semismooth Newton)
    steps on ``n_j = v_j max(0, m0 + m1 dx_j + m2 dy_j)``, starting from the
    loaded points ``free``. Returns None when the steps do not settle (or a
    reduced system is singular); the caller then uses ``solve_box_qp``."""
    v = inv_weights
    k = len(dxs)
    c1 = ex * N
    c2 = ey * N
    vtol = FORCE_TOL * N / (float(k) if v is None else sum(v))
    in_free = [False] * k
    for j in free:
        in_free[j] = True
    for _ in range(ACTIVE_SET_SWEEPS):
        if len(free) < 3:
            return None
        ax = [dxs[j] for j in free]
        ay = [dys[j] for j in free]
        # Gram matrix sum_j v_j (1, dx_j, dy_j)(1, dx_j, dy_j)^T over the loaded points.
        if v is None:
            g00 = float(len(free))
            g01 = sum(ax)
            g02 = sum(ay)
            g11 = sum(map(mul, ax, ax))
            g12 = sum(map(mul, ax, ay))
            g22 = sum(map(mul, ay, ay))
        else:
            av = [v[j] for j in free]
            vx = list(map(mul, av, ax))
            g00 = sum(av)
            g01 = sum(vx)
            g02 = sum(map(mul, av, ay))
            g11 = sum(map(mul, vx, ax))
            g12 = sum(map(mul, vx, ay))
            g22 = sum(map(mul, av, map(mul, ay, ay)))
        try:
            m0, m1, m2 = solve3(cholesky3(g00, g01, g02, g11, g12, g22), N, c1, c2)
        except InfeasibleError:
            return None
        vals = [m0 + m1 * dx + m2 * dy for dx, dy in zip(dxs, dys, strict=False)]
        changed = False
        for j in range(k):
            if in_free[j]:
                if vals[j] < -vtol:
                    in_free[j] = False
                    changed = True
            elif vals[j] > vtol:
                in_free[j] = True
                changed = True
        if not changed:
            if v is None:
                n = [x if f and x > 0.0 else 0.0 for x, f in zip(vals, in_free, strict=False)]
            else:
                n = [vj * x if f and x > 0.0 else 0.0
                     for vj, x, f in zip(v, vals, in_free, strict=False)]
            # Guard against a nearly singular reduced system: the rows must hold.
            tr = 1e-9 * N
            if (abs(sum(n) - N) > tr or abs(sum(map(mul, dxs, n)) - c1) > tr * max(map(abs, dxs))
                    or abs(sum(map(mul, dys, n)) - c2) > tr * max(map(abs, dys))):
                return None
            return n
        free = [j for j in range(k) if in_free[j]]
    return None


def solve_vertical(geometry: SupportGeometry, inv_weights: list[float] | None, N: float,
                   cop_x: float, cop_y: float,
                   expected_unloaded: list[int] | None = None) -> tuple[list[float], bool]:
    """Solve (V): loads ``n_j = -f_zj >= 0`` summing to N > 0 with the CoP at
    (cop_x, cop_y), or at the nearest producible CoP. Returns the loads and
    whether the CoP had to be moved. ``expected_unloaded``: points expected
    to carry no load (warm start)."""
    dxs, dys = geometry.rel_xs, geometry.rel_ys
    k = len(dxs)
    ex = cop_x - geometry.centroid_x
    ey = cop_y - geometry.centroid_y
    tol = geometry.length_tol
    loads = [0.0] * k
    if geometry.rank == 0:
        _share_at_one_location(list(range(k)), inv_weights, N, loads)
        return loads, math.hypot(ex, ey) > tol
    if geometry.rank == 1:
        ux, uy = geometry.axis_x, geometry.axis_y
        along = [ux * dx + uy * dy for dx, dy in zip(dxs, dys, strict=False)]
        cop_s = ux * ex + uy * ey
        smin = min(along)
        smax = max(along)
        clamped = abs(uy * ex - ux * ey) > tol or cop_s < smin - tol or cop_s > smax + tol
        _load_segment(list(range(k)), along, inv_weights, N, min(max(cop_s, smin), smax), tol,
                      loads)
        return loads, clamped
    # Every point satisfies v_j (1/s1 + d_j^T M^-1 d_j) <= 1 (its leverage), so
    # the hull lies in the ellipse e^T M^-1 e <= max_j 1/v_j - 1/s1: beyond it
    # the CoP is certainly outside and the active-set solve is skipped.
    m_xx, m_xy, m_yy = geometry.m_xx, geometry.m_xy, geometry.m_yy
    q = (m_yy * ex * ex - 2.0 * m_xy * ex * ey + m_xx * ey * ey) / (m_xx * m_yy - m_xy * m_xy)
    max_leverage = 1.0 if inv_weights is None else 1.0 / min(inv_weights)
    if q <= max_leverage - 1.0 / geometry.inv_weight_sum + 1e-9:
        unloaded = expected_unloaded or []
        loaded = [j for j in range(k) if j not in unloaded]
        n = _vertical_active_set(dxs, dys, inv_weights, N, ex, ey, loaded)
        if n is not None:
            return n, False
        try:
            return solve_box_qp(dxs, dys, inv_weights, (N, ex * N, ey * N), [0.0] * k,
                                [_INF] * k, FORCE_TOL * N, expected_unloaded), False
        except InfeasibleError:
            pass  # outside the hull, or rounding at its boundary
    hull, dmin = _hull_and_inside_distance(geometry, ex, ey)
    _load_at_boundary(dxs, dys, inv_weights, hull, N, ex, ey, tol, loads)
    return loads, dmin < -tol


def project_cop_onto_hull(geometry: SupportGeometry, cop_x: float,
                          cop_y: float) -> tuple[float, float]:
    """Euclidean projection of a CoP onto the allocated points' convex hull."""
    ex = cop_x - geometry.centroid_x
    ey = cop_y - geometry.centroid_y
    if geometry.rank == 0:
        return geometry.centroid_x, geometry.centroid_y
    dxs, dys = geometry.rel_xs, geometry.rel_ys
    if geometry.rank == 1:
        ux, uy = geometry.axis_x, geometry.axis_y
        along = [ux * dx + uy * dy for dx, dy in zip(dxs, dys, strict=False)]
        s = min(max(ux * ex + uy * ey, min(along)), max(along))
        return geometry.centroid_x + ux * s, geometry.centroid_y + uy * s
    hull, dmin = _hull_and_inside_distance(geometry, ex, ey)
    if dmin >= 0.0:
        return cop_x, cop_y
    weights = [0.0] * len(dxs)
    _load_at_boundary(dxs, dys, None, hull, 1.0, ex, ey, geometry.length_tol, weights)
    return (geometry.centroid_x + sum(map(mul, dxs, weights)),
            geometry.centroid_y + sum(map(mul, dys, weights)))
