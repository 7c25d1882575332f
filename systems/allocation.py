"""Contact-force allocation (P5, eqs 22-24): distribute a desired total ground
applied force (GAF) over the preset contact points.

Sign convention: a GAF is the force the robot applies *to the ground*,
expressed in the world frame with z up. Standing still, the total GAF is
``f_P = [0, 0, -m g]``; a contact point pushes when its vertical GAF
``f_zj <= 0`` and would have to pull the ground (impossible) when
``f_zj > 0``. The centre of pressure (CoP) of vertical GAFs ``f_zj`` at
horizontal positions ``p_j`` is ``sum_j p_j f_zj / sum_j f_zj``.

Two allocations are provided (the problem is stated in docs/allocation.md):

* :func:`pseudo_inverse_allocation` -- the paper's norm-minimal closed form,
  optionally weighted, with a minimum-norm least-squares fallback when the
  geometry is degenerate (a single point, coincident or collinear points).
* :func:`feasible_allocation` -- the same objective with every point pushing
  and inside a friction pyramid, solved exactly by a dual active-set method
  over the contact points. It returns the closed form itself whenever that is
  already feasible.

Both accept ``fixed``: points whose forces are given explicitly; those forces
are taken out of the total force and out of the CoP moment, and only the
remaining points are allocated.

Everything here is pure Python/numpy; the per-call arithmetic works on Python
floats because the arrays are tiny (at most a few dozen points).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from enum import IntEnum
from operator import mul
from typing import NamedTuple

import numpy as np

# A direction of the support set counts as degenerate (no extent) when its
# spread is below _REL_SPREAD times the largest spread plus _ABS_SPREAD times
# the coordinates' magnitude (rounding level).
_REL_SPREAD = 1e-10
_ABS_SPREAD = 1e-12
# Distances (CoP producibility, points on a hull edge) are compared with
# _LEN_TOL times the support's largest spread (plus rounding level).
_LEN_TOL = 1e-9
# Forces within _FORCE_TOL * |f_zP| of a bound count as satisfying it.
_FORCE_TOL = 1e-12
# A point carrying less than _LOADED_TOL * N of the vertical load carries no
# horizontal force.
_LOADED_TOL = 1e-12
_INF = math.inf


class AllocationKind(IntEnum):
    """How :func:`feasible_allocation` obtained its forces."""

    CLOSED_FORM = 0
    """The closed form (eqs 22-24) was feasible and is returned unchanged."""
    CONSTRAINED = 1
    """The constrained optimum for the requested CoP."""
    CLAMPED_COP = 2
    """The requested CoP is not producible (outside the support's convex hull,
    or ``f_zP >= 0``); the optimum for the nearest producible CoP."""


class AllocationResult(NamedTuple):
    """Result of :func:`feasible_allocation`."""

    f_S: np.ndarray  # noqa: N815 (paper notation)
    """(k, 3) GAF per contact point, rows ``[f_x, f_y, f_z]``."""
    kind: AllocationKind
    r_P: np.ndarray  # noqa: N815
    """(2,) CoP actually produced; the request unless ``kind`` is CLAMPED_COP.
    With no vertical force at all it is the requested CoP projected onto the
    support's convex hull."""
    min_closed_form_fz: float
    """``max_j f_zj`` of the closed form over the allocated points: the
    least-pushing point's vertical GAF; positive means the closed form would
    make that point pull."""
    f_P: np.ndarray  # noqa: N815
    """(3,) total GAF actually produced; equal to the request unless the
    friction pyramids cannot carry the horizontal force or ``f_zP >= 0``."""


# ---------------------------------------------------------------------------
# Input handling
# ---------------------------------------------------------------------------


def _points(p_xy: np.ndarray) -> tuple[list[float], list[float]]:
    P = np.asarray(p_xy, dtype=float)
    if P.ndim != 2 or P.shape[1] < 2 or P.shape[0] == 0:
        raise ValueError(f"p_xy must have shape (k, 2) with k >= 1, got {P.shape}")
    return P[:, 0].tolist(), P[:, 1].tolist()


def _vector(a: np.ndarray, n: int, name: str) -> list[float]:
    v = np.asarray(a, dtype=float).ravel().tolist()
    if len(v) != n:
        raise ValueError(f"{name} must have {n} entries, got {len(v)}")
    return v


def _inverse_weights(weights: np.ndarray | None, k: int) -> list[float] | None:
    if weights is None:
        return None
    w = _vector(weights, k, "weights")
    if not all(wj > 0.0 for wj in w):
        raise ValueError("weights must be positive")
    return [1.0 / wj for wj in w]


def _split_fixed(
    xs: list[float],
    ys: list[float],
    fixed: Mapping[int, np.ndarray],
) -> tuple[list[int], dict[int, list[float]], list[float]]:
    """Free indices, fixed forces as lists, and the fixed forces' totals
    ``[sum f_x, sum f_y, sum f_z, sum x f_z, sum y f_z]``."""
    k = len(xs)
    given: dict[int, list[float]] = {}
    for j, f in fixed.items():
        jj = int(j)
        if not 0 <= jj < k:
            raise ValueError(f"fixed point index {j} out of range for {k} points")
        given[jj] = _vector(f, 3, f"fixed[{j}]")
    free = [j for j in range(k) if j not in given]
    if not free:
        raise ValueError("at least one contact point must be left to allocate")
    sx = sy = sz = mx = my = 0.0
    for j, (gx, gy, gz) in given.items():
        sx += gx
        sy += gy
        sz += gz
        mx += xs[j] * gz
        my += ys[j] * gz
    return free, given, [sx, sy, sz, mx, my]


# ---------------------------------------------------------------------------
# Support geometry
# ---------------------------------------------------------------------------


class _Geometry(NamedTuple):
    """Weighted moments of a support set about its weighted centroid."""

    s1: float  # sum of inverse weights
    cx: float  # weighted centroid
    cy: float
    dxs: list[float]  # coordinates relative to the centroid
    dys: list[float]
    sxx: float  # weighted second moments
    sxy: float
    syy: float
    rank: int  # 0: one location, 1: collinear, 2: spans the plane
    ux: float  # principal direction (unit)
    uy: float
    lmax: float  # largest eigenvalue of [[sxx, sxy], [sxy, syy]]
    thr: float  # second-moment threshold below which a direction is degenerate
    tol_len: float  # length tolerance


def _geometry(xs: list[float], ys: list[float], vs: list[float] | None) -> _Geometry:
    if vs is None:
        s1 = float(len(xs))
        cx = sum(xs) / s1
        cy = sum(ys) / s1
        dxs = [x - cx for x in xs]
        dys = [y - cy for y in ys]
        sxx = sum(map(mul, dxs, dxs))
        sxy = sum(map(mul, dxs, dys))
        syy = sum(map(mul, dys, dys))
    else:
        s1 = sum(vs)
        cx = sum(map(mul, vs, xs)) / s1
        cy = sum(map(mul, vs, ys)) / s1
        dxs = [x - cx for x in xs]
        dys = [y - cy for y in ys]
        vdx = list(map(mul, vs, dxs))
        sxx = sum(map(mul, vdx, dxs))
        sxy = sum(map(mul, vdx, dys))
        syy = sum(map(mul, vs, map(mul, dys, dys)))
    half = 0.5 * (sxx - syy)
    lmax = 0.5 * (sxx + syy) + math.hypot(half, sxy)
    if half >= 0.0:
        ux, uy = lmax - syy, sxy
    else:
        ux, uy = sxy, lmax - sxx
    un = math.hypot(ux, uy)
    if un > 0.0:
        ux /= un
        uy /= un
    else:
        ux, uy = 1.0, 0.0
    lmaj = math.sqrt(lmax / s1)  # rms spread along the principal direction
    scale = abs(cx) + abs(cy) + lmaj
    spread_tol = _REL_SPREAD * lmaj + _ABS_SPREAD * scale
    thr = s1 * spread_tol * spread_tol
    if lmax <= thr:
        rank = 0
    else:
        lmin = (sxx * syy - sxy * sxy) / lmax
        if lmin < 1e-8 * lmax:
            # Cancellation-prone; recompute the minor moment directly.
            if vs is None:
                lmin = sum((uy * dx - ux * dy) ** 2 for dx, dy in zip(dxs, dys, strict=True))
            else:
                lmin = sum(
                    v * (uy * dx - ux * dy) ** 2 for v, dx, dy in zip(vs, dxs, dys, strict=True)
                )
        rank = 1 if lmin <= thr else 2
    tol_len = _LEN_TOL * lmaj + 10.0 * _ABS_SPREAD * scale
    if tol_len == 0.0:
        tol_len = 1e-300
    return _Geometry(s1, cx, cy, dxs, dys, sxx, sxy, syy, rank, ux, uy, lmax, thr, tol_len)


def _closed_form(
    g: _Geometry,
    vs: list[float] | None,
    fx: float,
    fy: float,
    fz: float,
    mx: float,
    my: float,
    hx: float,
    hy: float,
) -> tuple[list[float], list[float], list[float]]:
    """Weighted minimum-norm forces for: sum f = (fx, fy, fz); vertical moment
    about the centroid ``sum d_j f_zj = (mx, my)``; horizontal centre rows
    ``sum dx_j f_xj = hx fx`` and ``sum dy_j f_yj = hy fy`` (offsets from the
    centroid). Rows the geometry cannot satisfy are met in the least-squares
    sense (minimum-norm least squares on centroid-relative rows)."""
    s1 = g.s1
    if g.rank == 2:
        det = g.sxx * g.syy - g.sxy * g.sxy
        a = (g.syy * mx - g.sxy * my) / det
        b = (g.sxx * my - g.sxy * mx) / det
    elif g.rank == 1:
        s = (g.ux * mx + g.uy * my) / g.lmax
        a = g.ux * s
        b = g.uy * s
    else:
        a = b = 0.0
    c0 = fz / s1
    ax = hx * fx / g.sxx if g.sxx > g.thr else 0.0
    ay = hy * fy / g.syy if g.syy > g.thr else 0.0
    bx = fx / s1
    by = fy / s1
    dxs = g.dxs
    dys = g.dys
    if vs is None:
        fzs = [c0 + a * dx + b * dy for dx, dy in zip(dxs, dys, strict=True)]
        fxs = [bx + ax * dx for dx in dxs]
        fys = [by + ay * dy for dy in dys]
    else:
        fzs = [v * (c0 + a * dx + b * dy) for v, dx, dy in zip(vs, dxs, dys, strict=True)]
        fxs = [v * (bx + ax * dx) for v, dx in zip(vs, dxs, strict=True)]
        fys = [v * (by + ay * dy) for v, dy in zip(vs, dys, strict=True)]
    return fxs, fys, fzs


def _assemble(k: int, free: list[int] | None, given: dict[int, list[float]] | None,
              fxs: list[float], fys: list[float], fzs: list[float]) -> np.ndarray:
    if free is None:
        out = np.empty((k, 3))
        out[:, 0] = fxs
        out[:, 1] = fys
        out[:, 2] = fzs
        return out
    out = np.zeros((k, 3))
    out[free, 0] = fxs
    out[free, 1] = fys
    out[free, 2] = fzs
    for j, f in given.items():
        out[j] = f
    return out


class _Problem(NamedTuple):
    """The allocation left for the free points."""

    xs: list[float]
    ys: list[float]
    vs: list[float] | None
    fx: float
    fy: float
    fz: float
    rx: float  # CoP target of the free points (meaningful when fz != 0)
    ry: float
    free: list[int] | None
    given: dict[int, list[float]] | None
    totals: list[float] | None  # fixed forces' totals, see _split_fixed


def _problem(p_xy, f_P, r_P, weights, fixed) -> _Problem:
    xs, ys = _points(p_xy)
    k = len(xs)
    fx, fy, fz = _vector(f_P, 3, "f_P")
    rx, ry = _vector(r_P, 2, "r_P")
    vs = _inverse_weights(weights, k)
    if not fixed:
        return _Problem(xs, ys, vs, fx, fy, fz, rx, ry, None, None, None)
    free, given, t = _split_fixed(xs, ys, fixed)
    fz_r = fz - t[2]
    if fz_r != 0.0:
        rx_r = (rx * fz - t[3]) / fz_r
        ry_r = (ry * fz - t[4]) / fz_r
    else:
        rx_r, ry_r = rx, ry
    return _Problem(
        [xs[j] for j in free],
        [ys[j] for j in free],
        None if vs is None else [vs[j] for j in free],
        fx - t[0],
        fy - t[1],
        fz_r,
        rx_r,
        ry_r,
        free,
        given,
        t,
    )


def _closed_form_of(pr: _Problem, g: _Geometry) -> tuple[list[float], list[float], list[float]]:
    ex = pr.rx - g.cx
    ey = pr.ry - g.cy
    if pr.free is not None and pr.fz == 0.0:
        # Explicit points take all vertical force: the moment left is given
        # directly and the horizontal rows are centred on the centroid.
        mx = (pr.rx * (pr.fz + pr.totals[2]) - pr.totals[3]) - g.cx * pr.fz
        my = (pr.ry * (pr.fz + pr.totals[2]) - pr.totals[4]) - g.cy * pr.fz
        return _closed_form(g, pr.vs, pr.fx, pr.fy, pr.fz, mx, my, 0.0, 0.0)
    return _closed_form(g, pr.vs, pr.fx, pr.fy, pr.fz, ex * pr.fz, ey * pr.fz, ex, ey)


# ---------------------------------------------------------------------------
# Closed form
# ---------------------------------------------------------------------------


def pseudo_inverse_allocation(
    p_xy: np.ndarray,
    f_P: np.ndarray,
    r_P: np.ndarray,
    weights: np.ndarray | None = None,
    *,
    fixed: Mapping[int, np.ndarray] | None = None,
) -> np.ndarray:
    """The paper's closed form (eqs 22-24): ``f = W^-1 A^T (A W^-1 A^T)^-1 b``
    per axis, i.e. the minimum of ``sum_j w_j f_j^2`` subject to the rows of
    ``A_z``, ``A_x``, ``A_y``.

    Args:
        p_xy: (k, 2) horizontal contact point positions.
        f_P: (3,) desired total GAF.
        r_P: (2,) desired CoP.
        weights: (k,) positive per-point weights ``w_j`` (None: all ones); a
            larger weight gives a point less force.
        fixed: point index -> given (3,) GAF; those points keep their forces
            and the rest is allocated for ``f_P - sum f_fixed`` and the CoP
            moment ``r_P f_zP - sum p_j f_zj,fixed``.

    Returns:
        (k, 3) GAF per point, rows ``[f_x, f_y, f_z]``. When the rows are
        dependent (one location, collinear points) the minimum-norm
        least-squares solution is returned: the force sums are exact and the
        CoP is the request's orthogonal projection onto the points' line.
    """
    pr = _problem(p_xy, f_P, r_P, weights, fixed)
    g = _geometry(pr.xs, pr.ys, pr.vs)
    fxs, fys, fzs = _closed_form_of(pr, g)
    k = len(pr.xs) if pr.free is None else len(pr.free) + len(pr.given)
    return _assemble(k, pr.free, pr.given, fxs, fys, fzs)


# ---------------------------------------------------------------------------
# Dual active-set QP over the contact points
# ---------------------------------------------------------------------------


class _InfeasibleError(Exception):
    pass


def _cholesky(G: list[list[float]], m: int) -> list[list[float]]:
    L = [[0.0] * m for _ in range(m)]
    for i in range(m):
        for j in range(i + 1):
            s = G[i][j]
            for q in range(j):
                s -= L[i][q] * L[j][q]
            if i == j:
                if s <= 0.0:
                    raise _InfeasibleError("singular reduced system")
                L[i][i] = math.sqrt(s)
            else:
                L[i][j] = s / L[j][j]
    return L


def _chol_solve(L: list[list[float]], b: list[float] | tuple[float, ...], m: int) -> list[float]:
    y = [0.0] * m
    for i in range(m):
        s = b[i]
        for q in range(i):
            s -= L[i][q] * y[q]
        y[i] = s / L[i][i]
    for i in range(m - 1, -1, -1):
        s = y[i]
        for q in range(i + 1, m):
            s -= L[q][i] * y[q]
        y[i] = s / L[i][i]
    return y


def _box_qp(
    rows: list[tuple[float, ...]],
    vs: list[float] | None,
    c: list[float],
    lo: list[float],
    hi: list[float],
    tol: float,
) -> list[float]:
    """Exact solution of ``min sum_j x_j^2 / (2 v_j)`` subject to
    ``sum_j rows[j] x_j = c`` (m <= 3 rows) and ``lo <= x <= hi``.

    Dual active-set method (Goldfarb-Idnani) specialised to bounds: start at
    the equality-constrained minimum, then repeatedly take the most violated
    bound and move along the dual path until it is active, releasing active
    bounds whose multipliers reach zero on the way. Every bound added keeps
    the equality rows independent on the free set, so each reduced system is
    an m x m positive-definite solve.
    """
    k = len(rows)
    m = len(c)
    if vs is None:
        vs = [1.0] * k
    state = [0] * k  # 0 free, -1 at lower bound, +1 at upper bound
    p = -1
    sigma = 0.0
    beta_p = 0.0
    t = 0.0
    for _ in range(8 * k + 16):
        G = [[0.0] * m for _ in range(m)]
        cf = list(c)
        for j in range(k):
            B = rows[j]
            sj = state[j]
            if sj == 0:
                v = vs[j]
                for a in range(m):
                    vb = v * B[a]
                    Ga = G[a]
                    for b in range(a + 1):
                        Ga[b] += vb * B[b]
            else:
                beta = lo[j] if sj < 0 else hi[j]
                for a in range(m):
                    cf[a] -= B[a] * beta
        for a in range(m):
            for b in range(a):
                G[b][a] = G[a][b]
        L = _cholesky(G, m)
        mu0 = _chol_solve(L, cf, m)
        if p < 0:
            worst = tol
            for j in range(k):
                if state[j] == 0:
                    B = rows[j]
                    x = vs[j] * sum(map(mul, mu0, B))
                    if lo[j] - x > worst:
                        worst, p, sigma, beta_p = lo[j] - x, j, 1.0, lo[j]
                    elif x - hi[j] > worst:
                        worst, p, sigma, beta_p = x - hi[j], j, -1.0, hi[j]
            if p < 0:
                out = []
                for j in range(k):
                    sj = state[j]
                    if sj == 0:
                        x = vs[j] * sum(map(mul, mu0, rows[j]))
                        out.append(min(max(x, lo[j]), hi[j]))
                    else:
                        out.append(lo[j] if sj < 0 else hi[j])
                return out
            t = 0.0
        Bp = rows[p]
        vp = vs[p]
        q = _chol_solve(L, Bp, m)
        st = sigma * t * vp
        mu = [a - st * b for a, b in zip(mu0, q, strict=True)]
        xp = vp * (sum(map(mul, mu, Bp)) + sigma * t)
        z = vp * (1.0 - vp * sum(map(mul, Bp, q)))
        t2 = sigma * (beta_p - xp) / z if z > 1e-12 * vp else _INF
        t1 = _INF
        jd = -1
        for j in range(k):
            sj = state[j]
            if sj != 0:
                sg = -float(sj)
                B = rows[j]
                dnu = sg * sigma * vp * sum(map(mul, B, q))
                if dnu < 0.0:
                    beta = lo[j] if sj < 0 else hi[j]
                    nu = sg * (beta / vs[j] - sum(map(mul, mu, B)))
                    ratio = max(nu, 0.0) / -dnu
                    if ratio < t1:
                        t1, jd = ratio, j
        if t2 <= t1:
            state[p] = -int(sigma)
            p = -1
        elif jd >= 0:
            t += t1
            state[jd] = 0
        else:
            raise _InfeasibleError("bounds and equality rows are inconsistent")
    raise _InfeasibleError("active-set iteration limit")


# ---------------------------------------------------------------------------
# Vertical problem (V)
# ---------------------------------------------------------------------------


def _cross(ax: float, ay: float, bx: float, by: float, cx: float, cy: float) -> float:
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


def _hull(xs: list[float], ys: list[float]) -> list[int]:
    """Indices of the convex hull's vertices, counter-clockwise (monotone chain)."""
    order = sorted(range(len(xs)), key=lambda j: (xs[j], ys[j]))
    lower: list[int] = []
    for j in order:
        while len(lower) >= 2 and _cross(
            xs[lower[-2]], ys[lower[-2]], xs[lower[-1]], ys[lower[-1]], xs[j], ys[j]
        ) <= 0.0:
            lower.pop()
        lower.append(j)
    upper: list[int] = []
    for j in reversed(order):
        while len(upper) >= 2 and _cross(
            xs[upper[-2]], ys[upper[-2]], xs[upper[-1]], ys[upper[-1]], xs[j], ys[j]
        ) <= 0.0:
            upper.pop()
        upper.append(j)
    return lower[:-1] + upper[:-1]


def _share(idx: list[int], vs: list[float] | None, N: float, n: list[float]) -> None:
    """Load N on points at one location: minimum norm, ``n_j ~ 1 / w_j``."""
    if vs is None:
        each = N / len(idx)
        for j in idx:
            n[j] = each
    else:
        s = sum(vs[j] for j in idx)
        for j in idx:
            n[j] = N * vs[j] / s


def _segment(
    idx: list[int],
    ss: list[float],
    vs: list[float] | None,
    N: float,
    sP: float,
    tol_len: float,
    n: list[float],
) -> None:
    """Vertical load N on points ``idx`` of a line (coordinates ``ss`` along
    it) with CoP ``sP`` inside their extent; writes the loads into ``n``."""
    smin = min(ss)
    smax = max(ss)
    if sP <= smin + tol_len:
        _share([j for j, s in zip(idx, ss, strict=True) if s <= smin + tol_len], vs, N, n)
        return
    if sP >= smax - tol_len:
        _share([j for j, s in zip(idx, ss, strict=True) if s >= smax - tol_len], vs, N, n)
        return
    vsub = None if vs is None else [vs[j] for j in idx]
    if vsub is None:
        sbar = sum(ss) / len(ss)
    else:
        sbar = sum(map(mul, vsub, ss)) / sum(vsub)
    rows = [(1.0, s - sbar) for s in ss]
    try:
        x = _box_qp(rows, vsub, [N, (sP - sbar) * N], [0.0] * len(ss), [_INF] * len(ss),
                    _FORCE_TOL * N)
    except _InfeasibleError:
        # Not reached in exact arithmetic (sP is strictly inside); keep a
        # feasible answer: split N between the two extreme points.
        jmin = idx[ss.index(smin)]
        jmax = idx[ss.index(smax)]
        lam = (sP - smin) / (smax - smin)
        n[jmin] += (1.0 - lam) * N
        n[jmax] += lam * N
        return
    for j, xj in zip(idx, x, strict=True):
        n[j] = xj


def _boundary(
    xs: list[float], ys: list[float], vs: list[float] | None, hull: list[int],
    N: float, rx: float, ry: float, tol_len: float, n: list[float],
) -> None:
    """Vertical load N with the CoP at the hull-boundary point nearest (rx, ry)."""
    best = _INF
    best_edge = (0, 0, 0.0)
    h = len(hull)
    for i in range(h):
        a = hull[i]
        b = hull[(i + 1) % h]
        ex = xs[b] - xs[a]
        ey = ys[b] - ys[a]
        l2 = ex * ex + ey * ey
        tau = ((rx - xs[a]) * ex + (ry - ys[a]) * ey) / l2
        tau = min(max(tau, 0.0), 1.0)
        d2 = (rx - xs[a] - tau * ex) ** 2 + (ry - ys[a] - tau * ey) ** 2
        if d2 < best:
            best = d2
            best_edge = (a, b, tau)
    a, b, tau = best_edge
    ex = xs[b] - xs[a]
    ey = ys[b] - ys[a]
    length = math.hypot(ex, ey)
    if tau * length <= tol_len or (1.0 - tau) * length <= tol_len:
        vx, vy = (xs[a], ys[a]) if tau * length <= tol_len else (xs[b], ys[b])
        near = [j for j in range(len(xs)) if math.hypot(xs[j] - vx, ys[j] - vy) <= tol_len]
        _share(near, vs, N, n)
        return
    tx = ex / length
    ty = ey / length
    idx = []
    ss = []
    for j in range(len(xs)):
        px = xs[j] - xs[a]
        py = ys[j] - ys[a]
        if abs(tx * py - ty * px) <= tol_len:
            idx.append(j)
            ss.append(tx * px + ty * py)
    _segment(idx, ss, vs, N, tau * length, tol_len, n)


def _vertical(
    g: _Geometry, vs: list[float] | None, N: float, rx: float, ry: float
) -> tuple[list[float], bool]:
    """Solve (V) for the free points: loads ``n_j = -f_zj >= 0`` summing to
    N > 0 with CoP (rx, ry), or at the nearest producible CoP. Returns the
    loads and whether the CoP had to be moved."""
    dxs, dys = g.dxs, g.dys
    k = len(dxs)
    ex = rx - g.cx
    ey = ry - g.cy
    tol = g.tol_len
    n = [0.0] * k
    if g.rank == 0:
        _share(list(range(k)), vs, N, n)
        return n, math.hypot(ex, ey) > tol
    if g.rank == 1:
        ux, uy = g.ux, g.uy
        ss = [ux * dx + uy * dy for dx, dy in zip(dxs, dys, strict=True)]
        sP = ux * ex + uy * ey
        perp = abs(uy * ex - ux * ey)
        smin = min(ss)
        smax = max(ss)
        clamped = perp > tol or sP < smin - tol or sP > smax + tol
        _segment(list(range(k)), ss, vs, N, min(max(sP, smin), smax), tol, n)
        return n, clamped
    hull = _hull(dxs, dys)
    h = len(hull)
    dmin = _INF
    for i in range(h):
        a = hull[i]
        b = hull[(i + 1) % h]
        hx = dxs[b] - dxs[a]
        hy = dys[b] - dys[a]
        d = (hx * (ey - dys[a]) - hy * (ex - dxs[a])) / math.hypot(hx, hy)
        dmin = min(dmin, d)
    if dmin > tol:
        rows = [(1.0, dx, dy) for dx, dy in zip(dxs, dys, strict=True)]
        try:
            return _box_qp(rows, vs, [N, ex * N, ey * N], [0.0] * k, [_INF] * k,
                           _FORCE_TOL * N), False
        except _InfeasibleError:
            pass  # rounding at the boundary: fall through to the boundary solve
    _boundary(dxs, dys, vs, hull, N, ex, ey, tol, n)
    return n, dmin < -tol


# ---------------------------------------------------------------------------
# Horizontal problem (H)
# ---------------------------------------------------------------------------


def _horizontal_axis(
    es: list[float],
    ns: list[float],
    vs: list[float] | None,
    F: float,
    mu: float,
    thr: float,
) -> list[float]:
    """Solve (H) along one axis for loaded points with coordinates ``es``
    and loads ``ns``: minimum ``sum w f^2`` with ``sum f = F``, the centre row
    ``sum e f = e_cop F`` (e_cop: the loads' CoP) and ``|f_j| <= mu n_j``.
    When the pyramids cannot carry F, every point is saturated towards F."""
    NL = sum(ns)
    cap = mu * NL
    if abs(F) >= cap * (1.0 - 1e-12):
        m = math.copysign(mu, F)
        return [m * nj for nj in ns]
    if vs is None:
        s1 = float(len(es))
        ebar = sum(es) / s1
        des = [e - ebar for e in es]
        see = sum(map(mul, des, des))
    else:
        s1 = sum(vs)
        ebar = sum(map(mul, vs, es)) / s1
        des = [e - ebar for e in es]
        see = sum(map(mul, vs, map(mul, des, des)))
    hi = [mu * nj for nj in ns]
    lo = [-h for h in hi]
    if see > thr * s1:
        ecop = sum(map(mul, des, ns)) / NL
        rows = [(1.0, de) for de in des]
        c = [F, ecop * F]
    else:
        rows = [(1.0,)] * len(es)
        c = [F]
    try:
        return _box_qp(rows, vs, c, lo, hi, _FORCE_TOL * (abs(F) + cap))
    except _InfeasibleError:
        # Not reached in exact arithmetic: the proportional split is feasible.
        return [F * nj / NL for nj in ns]


def _constrained(
    pr: _Problem, g: _Geometry, fzs_cf: list[float], vertical_ok: bool, mu: float
) -> tuple[list[float], list[float], list[float], bool]:
    """Forces of the free points when the closed form is not feasible.
    Returns f_x, f_y, f_z lists and whether the CoP was clamped."""
    k = len(pr.xs)
    vs = pr.vs
    N = -pr.fz
    if N <= 0.0:
        zeros = [0.0] * k
        return zeros, list(zeros), list(zeros), True
    if vertical_ok:
        ns = [-f for f in fzs_cf]
        clamped = False
    else:
        ns, clamped = _vertical(g, vs, N, pr.rx, pr.ry)
    cut = _LOADED_TOL * N
    loaded = [j for j in range(k) if ns[j] > cut]
    nl = [ns[j] for j in loaded]
    vl = None if vs is None else [vs[j] for j in loaded]
    thr = g.thr / g.s1
    fxl = _horizontal_axis([g.dxs[j] for j in loaded], nl, vl, pr.fx, mu, thr)
    fyl = _horizontal_axis([g.dys[j] for j in loaded], nl, vl, pr.fy, mu, thr)
    fxs = [0.0] * k
    fys = [0.0] * k
    for j, a, b in zip(loaded, fxl, fyl, strict=True):
        fxs[j] = a
        fys[j] = b
    return fxs, fys, [-x for x in ns], clamped


def _project_cop(g: _Geometry, rx: float, ry: float) -> tuple[float, float]:
    """Euclidean projection of a CoP onto the free points' convex hull."""
    ex = rx - g.cx
    ey = ry - g.cy
    if g.rank == 0:
        return g.cx, g.cy
    dxs, dys = g.dxs, g.dys
    if g.rank == 1:
        ss = [g.ux * dx + g.uy * dy for dx, dy in zip(dxs, dys, strict=True)]
        s = min(max(g.ux * ex + g.uy * ey, min(ss)), max(ss))
        return g.cx + g.ux * s, g.cy + g.uy * s
    hull = _hull(dxs, dys)
    h = len(hull)
    inside = True
    best = _INF
    px = py = 0.0
    for i in range(h):
        a = hull[i]
        b = hull[(i + 1) % h]
        hx = dxs[b] - dxs[a]
        hy = dys[b] - dys[a]
        if hx * (ey - dys[a]) - hy * (ex - dxs[a]) < 0.0:
            inside = False
        tau = min(max(((ex - dxs[a]) * hx + (ey - dys[a]) * hy) / (hx * hx + hy * hy), 0.0), 1.0)
        qx = dxs[a] + tau * hx
        qy = dys[a] + tau * hy
        d2 = (ex - qx) ** 2 + (ey - qy) ** 2
        if d2 < best:
            best, px, py = d2, qx, qy
    if inside:
        return rx, ry
    return g.cx + px, g.cy + py


# ---------------------------------------------------------------------------
# Feasible allocation
# ---------------------------------------------------------------------------


def feasible_allocation(
    p_xy: np.ndarray,
    f_P: np.ndarray,
    r_P: np.ndarray,
    mu: float,
    weights: np.ndarray | None = None,
    *,
    fixed: Mapping[int, np.ndarray] | None = None,
) -> AllocationResult:
    """The closed form's objective with every point pushing and inside its
    friction pyramid (docs/allocation.md):

    (V) ``min sum w_j f_zj^2`` s.t. ``sum f_z = f_zP``, CoP ``= r_P``,
    ``f_zj <= 0``; then, for those f_z, (H) per axis
    ``min sum w_j f_xj^2`` s.t. ``sum f_x = f_xP``, ``sum x_j f_xj = x_P f_xP``,
    ``|f_xj| <= mu (-f_zj)`` (likewise y).

    Returns the closed form unchanged (kind CLOSED_FORM) when it is feasible,
    else the exact optimum (CONSTRAINED); when r_P is outside the convex hull
    of the points (or ``f_zP >= 0``) the optimum for the hull point nearest to
    r_P (CLAMPED_COP). When the pyramids cannot carry ``f_xP`` (``f_yP``) the
    horizontal force is reduced to ``mu |f_zP|`` with every point saturated.

    Args:
        p_xy: (k, 2) horizontal contact point positions.
        f_P: (3,) desired total GAF.
        r_P: (2,) desired CoP.
        mu: friction coefficient of the pyramid ``|f_x|, |f_y| <= mu (-f_z)``.
        weights: (k,) positive per-point weights (None: all ones).
        fixed: point index -> given (3,) GAF, kept as given (not checked);
            the other points are allocated for ``f_P - sum f_fixed`` at the CoP
            that, with the given forces, produces r_P.
    """
    pr = _problem(p_xy, f_P, r_P, weights, fixed)
    g = _geometry(pr.xs, pr.ys, pr.vs)
    fxs, fys, fzs = _closed_form_of(pr, g)
    fz = pr.fz
    max_fz = max(fzs)
    tolf = _FORCE_TOL * abs(fz)
    vertical_ok = fz < 0.0 and max_fz <= tolf
    if vertical_ok and g.rank < 2:
        ex = pr.rx - g.cx
        ey = pr.ry - g.cy
        off = abs(g.uy * ex - g.ux * ey) if g.rank == 1 else math.hypot(ex, ey)
        vertical_ok = off <= g.tol_len
    if vertical_ok:
        mtol = -mu
        ok = True
        for a, b, c in zip(fxs, fys, fzs, strict=True):
            lim = mtol * c + tolf
            if a > lim or -a > lim or b > lim or -b > lim:
                ok = False
                break
        if ok:
            if pr.free is None:
                out = np.empty((len(fzs), 3))
                out[:, 0] = fxs
                out[:, 1] = fys
                out[:, 2] = fzs
                return AllocationResult(
                    out, AllocationKind.CLOSED_FORM, np.array((pr.rx, pr.ry)), max_fz,
                    np.array((pr.fx, pr.fy, pr.fz)),
                )
            f_S = _assemble(len(pr.free) + len(pr.given), pr.free, pr.given, fxs, fys, fzs)
            return AllocationResult(
                f_S, AllocationKind.CLOSED_FORM, np.array(_vector(r_P, 2, "r_P")), max_fz,
                f_S.sum(axis=0),
            )
    fxs, fys, fzs, clamped = _constrained(pr, g, fzs, vertical_ok, float(mu))
    k = len(pr.xs) if pr.free is None else len(pr.free) + len(pr.given)
    f_S = _assemble(k, pr.free, pr.given, fxs, fys, fzs)
    total = f_S.sum(axis=0)
    if pr.free is None:
        xs_all, ys_all = pr.xs, pr.ys
        fz_all = fzs
    else:
        xs_all, ys_all = _points(p_xy)
        fz_all = f_S[:, 2].tolist()
    fzt = sum(fz_all)
    if fzt < 0.0:
        r_out = np.array((sum(map(mul, xs_all, fz_all)) / fzt, sum(map(mul, ys_all, fz_all)) / fzt))
    else:
        r_out = np.array(_project_cop(g, pr.rx, pr.ry))
    kind = AllocationKind.CLAMPED_COP if clamped else AllocationKind.CONSTRAINED
    return AllocationResult(f_S, kind, r_out, max_fz, total)
