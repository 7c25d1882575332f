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
  and inside a friction pyramid, solved exactly by active-set steps over the
  contact points (primal-dual steps, with the Goldfarb-Idnani dual active-set
  method as the terminating fallback). It returns the closed form itself
  whenever that is already feasible.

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
# Primal-dual active-set sweeps tried before the dual active-set iteration.
_SWEEPS = 6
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
    convex hull of the allocated points."""
    min_closed_form_fz: float
    """``max_j f_zj`` of the closed form over the allocated points, i.e. the
    vertical GAF of its least-pushing point; positive means the closed form
    would make that point pull."""
    f_P: np.ndarray  # noqa: N815
    """(3,) total GAF actually produced; the request unless the friction
    pyramids cannot carry the horizontal force or ``f_zP >= 0``."""


# ---------------------------------------------------------------------------
# Input handling
# ---------------------------------------------------------------------------


def _points(p_xy: np.ndarray) -> tuple[list[float], list[float]]:
    P = np.asarray(p_xy, dtype=float)
    if P.ndim != 2 or P.shape[1] != 2 or P.shape[0] == 0:
        raise ValueError(f"p_xy must have shape (k, 2) with k >= 1, got {P.shape}")
    xs, ys = P.T.tolist()
    return xs, ys


def _vector(a: np.ndarray, n: int, name: str) -> list[float]:
    return _vector_copy(a, n, name)[1]


def _vector_copy(a: np.ndarray, n: int, name: str) -> tuple[np.ndarray, list[float]]:
    if type(a) is np.ndarray and a.shape == (n,) and a.dtype.char == "d":
        arr = a.copy()
        return arr, arr.tolist()
    arr = np.array(a, dtype=float).reshape(-1)
    if arr.shape[0] != n:
        raise ValueError(f"{name} must have {n} entries, got {arr.shape[0]}")
    return arr, arr.tolist()


def _inverse_weights(weights: np.ndarray | None, k: int) -> list[float] | None:
    if weights is None:
        return None
    w = _vector(weights, k, "weights")
    if not all(wj > 0.0 for wj in w):
        raise ValueError("weights must be positive")
    return [1.0 / wj for wj in w]


class _Request(NamedTuple):
    """What is left to allocate over the free points."""

    xs: list[float]
    ys: list[float]
    vs: list[float] | None  # inverse weights
    fx: float
    fy: float
    fz: float
    Mx: float  # vertical moment target sum_j x_j f_zj (about the origin)
    My: float
    rx: float  # CoP target (the request's CoP when fz == 0)
    ry: float
    centred: bool  # horizontal centre rows at (rx, ry); else at the centroid
    free: list[int]
    given: dict[int, list[float]]
    k: int  # number of points, free and fixed
    given_Mx: float  # sum_j x_j f_zj over the fixed points
    given_My: float


def _explicit(
    xs: list[float],
    ys: list[float],
    vs: list[float] | None,
    fP: list[float],
    rP: list[float],
    fixed: Mapping[int, np.ndarray],
) -> _Request:
    """Take the given forces out of the total force and the CoP moment."""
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
    fx, fy, fz = fP
    rx, ry = rP
    gMx = gMy = 0.0
    for j, (gx, gy, gz) in given.items():
        fx -= gx
        fy -= gy
        fz -= gz
        gMx += xs[j] * gz
        gMy += ys[j] * gz
    Mx = rx * fP[2] - gMx
    My = ry * fP[2] - gMy
    centred = fz != 0.0
    if centred:
        rx = Mx / fz
        ry = My / fz
    return _Request(
        [xs[j] for j in free],
        [ys[j] for j in free],
        None if vs is None else [vs[j] for j in free],
        fx, fy, fz, Mx, My, rx, ry, centred, free, given, k, gMx, gMy,
    )


def _stack(fxs: list[float], fys: list[float], fzs: list[float]) -> np.ndarray:
    return np.array((fxs, fys, fzs)).T


def _stack_explicit(rq: _Request, fxs: list[float], fys: list[float],
                    fzs: list[float]) -> np.ndarray:
    out = np.zeros((rq.k, 3))
    free = rq.free
    out[free, 0] = fxs
    out[free, 1] = fys
    out[free, 2] = fzs
    for j, f in rq.given.items():
        out[j] = f
    return out


# ---------------------------------------------------------------------------
# Support geometry and the closed form
# ---------------------------------------------------------------------------


class _Geometry(NamedTuple):
    """Weighted moments of the free points about their weighted centroid."""

    s1: float  # sum of inverse weights
    cx: float  # weighted centroid
    cy: float
    dxs: list[float]  # coordinates relative to the centroid
    dys: list[float]
    sxx: float  # weighted second moments
    sxy: float
    syy: float
    rank: int  # 0: one location, 1: collinear, 2: spans the plane
    ux: float  # principal direction (unit; set when rank < 2)
    uy: float
    lmax: float  # largest eigenvalue of [[sxx, sxy], [sxy, syy]]
    spread_tol: float  # spread (length) below which a direction is degenerate
    tol_len: float  # length tolerance for CoP producibility


def _closed(
    xs: list[float],
    ys: list[float],
    vs: list[float] | None,
    fx: float,
    fy: float,
    fz: float,
    Mx: float,
    My: float,
    hx: float | None,
    hy: float | None,
) -> tuple[list[float], list[float], list[float], _Geometry]:
    """Weighted minimum-norm forces with ``sum f = (fx, fy, fz)``, vertical
    moment ``sum_j (x_j, y_j) f_zj = (Mx, My)`` and horizontal centre rows
    ``sum_j x_j f_xj = hx fx``, ``sum_j y_j f_yj = hy fy`` (dropped when hx is
    None). Rows the geometry cannot satisfy are met in the least-squares sense
    (minimum-norm least squares on rows taken relative to the centroid, where
    ``A W^-1 A^T`` is block diagonal)."""
    if vs is None:
        s1 = float(len(xs))
        cx = sum(xs) / s1
        cy = sum(ys) / s1
        dxs = [x - cx for x in xs]
        dys = [y - cy for y in ys]
        sxx = sxy = syy = 0.0
        for dx, dy in zip(dxs, dys, strict=False):
            sxx += dx * dx
            sxy += dx * dy
            syy += dy * dy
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
    lmax = 0.5 * (sxx + syy) + math.hypot(0.5 * (sxx - syy), sxy)
    lmaj = math.sqrt(lmax / s1)  # rms spread along the principal direction
    scale = abs(cx) + abs(cy) + lmaj
    spread_tol = _REL_SPREAD * lmaj + _ABS_SPREAD * scale
    thr = s1 * spread_tol * spread_tol
    det = sxx * syy - sxy * sxy
    ux = uy = 0.0
    if lmax <= thr:
        rank = 0
    elif det >= 1e-8 * lmax * lmax:
        rank = 2
    else:
        # Possibly collinear: get the minor moment without cancellation.
        if sxx >= syy:
            ux, uy = lmax - syy, sxy
        else:
            ux, uy = sxy, lmax - sxx
        un = math.hypot(ux, uy)
        ux /= un
        uy /= un
        if vs is None:
            lmin = sum((uy * dx - ux * dy) ** 2 for dx, dy in zip(dxs, dys, strict=False))
        else:
            lmin = sum(
                v * (uy * dx - ux * dy) ** 2 for v, dx, dy in zip(vs, dxs, dys, strict=False)
            )
        rank = 1 if lmin <= thr else 2
        det = lmax * lmin
    mx = Mx - cx * fz
    my = My - cy * fz
    if rank == 2:
        a = (syy * mx - sxy * my) / det
        b = (sxx * my - sxy * mx) / det
    elif rank == 1:
        s = (ux * mx + uy * my) / lmax
        a = ux * s
        b = uy * s
    else:
        a = b = 0.0
    c0 = fz / s1
    bx = fx / s1
    by = fy / s1
    ax = (hx - cx) * fx / sxx if hx is not None and sxx > thr else 0.0
    ay = (hy - cy) * fy / syy if hy is not None and syy > thr else 0.0
    if vs is None:
        fzs = [c0 + a * dx + b * dy for dx, dy in zip(dxs, dys, strict=False)]
        fxs = [bx + ax * dx for dx in dxs]
        fys = [by + ay * dy for dy in dys]
    else:
        fzs = [v * (c0 + a * dx + b * dy) for v, dx, dy in zip(vs, dxs, dys, strict=False)]
        fxs = [v * (bx + ax * dx) for v, dx in zip(vs, dxs, strict=False)]
        fys = [v * (by + ay * dy) for v, dy in zip(vs, dys, strict=False)]
    tol_len = _LEN_TOL * lmaj + 10.0 * _ABS_SPREAD * scale or 1e-300
    g = _Geometry(s1, cx, cy, dxs, dys, sxx, sxy, syy, rank, ux, uy, lmax, spread_tol, tol_len)
    return fxs, fys, fzs, g


def _closed_request(rq: _Request) -> tuple[list[float], list[float], list[float], _Geometry]:
    h = rq.centred
    return _closed(rq.xs, rq.ys, rq.vs, rq.fx, rq.fy, rq.fz, rq.Mx, rq.My,
                   rq.rx if h else None, rq.ry if h else None)


def pseudo_inverse_allocation(
    p_xy: np.ndarray,
    f_P: np.ndarray,
    r_P: np.ndarray,
    weights: np.ndarray | None = None,
    *,
    fixed: Mapping[int, np.ndarray] | None = None,
) -> np.ndarray:
    """The paper's closed form (eqs 22-24), ``f = W^-1 A^T (A W^-1 A^T)^-1 b``
    for each of the rows ``A_z``, ``A_x``, ``A_y``: the minimum of
    ``sum_j w_j |f_j|^2`` meeting the force sums, the CoP and the horizontal
    centre rows.

    Args:
        p_xy: (k, 2) horizontal contact point positions.
        f_P: (3,) desired total GAF.
        r_P: (2,) desired CoP.
        weights: (k,) positive per-point weights ``w_j`` (None: all ones); a
            larger weight gives a point less force.
        fixed: point index -> given (3,) GAF. Those points keep their forces;
            the others are allocated for ``f_P' = f_P - sum f_fixed`` at the
            CoP ``r_P' = (r_P f_zP - sum p_j f_zj,fixed) / f_zP'`` (horizontal
            rows centred on r_P', or on the centroid when ``f_zP' = 0``).

    Returns:
        (k, 3) GAF per point, rows ``[f_x, f_y, f_z]``. When rows are
        dependent (one location, collinear points) the minimum-norm
        least-squares solution: the force sums are exact and the CoP is the
        request's orthogonal projection onto the points' line (or the point).
    """
    xs, ys = _points(p_xy)
    fP = _vector(f_P, 3, "f_P")
    rP = _vector(r_P, 2, "r_P")
    vs = _inverse_weights(weights, len(xs))
    if fixed:
        rq = _explicit(xs, ys, vs, fP, rP, fixed)
        fxs, fys, fzs, _ = _closed_request(rq)
        return _stack_explicit(rq, fxs, fys, fzs)
    fx, fy, fz = fP
    rx, ry = rP
    fxs, fys, fzs, _ = _closed(xs, ys, vs, fx, fy, fz, rx * fz, ry * fz, rx, ry)
    return _stack(fxs, fys, fzs)


# ---------------------------------------------------------------------------
# Dual active-set QP over the contact points
# ---------------------------------------------------------------------------


class _InfeasibleError(Exception):
    pass


def _chol3(g00: float, g01: float, g02: float, g11: float, g12: float,
           g22: float) -> tuple[float, float, float, float, float, float]:
    if g00 <= 0.0:
        raise _InfeasibleError("singular reduced system")
    l00 = math.sqrt(g00)
    l10 = g01 / l00
    l20 = g02 / l00
    d = g11 - l10 * l10
    if d <= 1e-12 * g11:
        raise _InfeasibleError("singular reduced system")
    l11 = math.sqrt(d)
    l21 = (g12 - l20 * l10) / l11
    d = g22 - l20 * l20 - l21 * l21
    if d <= 1e-12 * g22:
        raise _InfeasibleError("singular reduced system")
    return l00, l10, l20, l11, l21, math.sqrt(d)


def _sol3(L: tuple[float, float, float, float, float, float], b0: float, b1: float,
          b2: float) -> tuple[float, float, float]:
    l00, l10, l20, l11, l21, l22 = L
    y0 = b0 / l00
    y1 = (b1 - l10 * y0) / l11
    y2 = (b2 - l20 * y0 - l21 * y1) / l22
    x2 = y2 / l22
    x1 = (y1 - l21 * x2) / l11
    return (y0 - l10 * x1 - l20 * x2) / l00, x1, x2


def _box_qp(
    d1: list[float] | None,
    d2: list[float] | None,
    vs: list[float] | None,
    c: tuple[float, float, float],
    lo: list[float],
    hi: list[float],
    tol: float,
    guess: list[int] | None = None,
) -> list[float]:
    """Exact solution of ``min sum_j x_j^2 / (2 v_j)`` subject to the rows
    ``sum_j x_j = c0``, ``sum_j d1_j x_j = c1``, ``sum_j d2_j x_j = c2``
    (``d1``/``d2`` None: row absent, its ``c`` entry 0) and ``lo <= x <= hi``.

    A few primal-dual active-set sweeps from the lower bounds ``guess``
    usually find the optimal active set (checked: KKT conditions hold). If
    not, the dual active-set method (Goldfarb-Idnani) specialised to bounds
    finishes: from a dual-feasible active set, repeatedly take the most
    violated bound and follow the dual path until it holds, releasing active
    bounds whose multipliers reach zero on the way. A bound is only added
    while the rows stay independent on the free points, so each reduced
    system is a 3 x 3 positive-definite solve (absent rows padded with an
    identity). Raises _InfeasibleError when the constraints are
    inconsistent.
    """
    k = len(lo)
    if vs is None:
        vs = [1.0] * k
    pad1 = d1 is None
    pad2 = d2 is None
    if pad1 or pad2:
        zeros = [0.0] * k
        if pad1:
            d1 = zeros
        if pad2:
            d2 = zeros

    def system(free: list[int], bound: list[int]) -> list[float]:
        g00 = g01 = g02 = g11 = g12 = g22 = 0.0
        for j in free:
            v = vs[j]
            a1 = d1[j]
            a2 = d2[j]
            va1 = v * a1
            va2 = v * a2
            g00 += v
            g01 += va1
            g02 += va2
            g11 += va1 * a1
            g12 += va1 * a2
            g22 += va2 * a2
        e0, e1, e2 = c
        for j in bound:
            beta = lo[j] if state[j] < 0 else hi[j]
            e0 -= beta
            e1 -= d1[j] * beta
            e2 -= d2[j] * beta
        return [g00, g01, g02, 1.0 if pad1 else g11, g12, 1.0 if pad2 else g22, e0, e1, e2]

    rows = 1 + (not pad1) + (not pad2)
    D1 = 0.0 if pad1 else max(map(abs, d1))
    D2 = 0.0 if pad2 else max(map(abs, d2))

    def checked(out: list[float]) -> list[float]:
        # Guard against a nearly singular reduced system: the rows must hold.
        tr = 1e-9 * sum(map(abs, out)) + 1e-300
        if (abs(c[0] - sum(out)) > tr
                or (not pad1 and abs(c[1] - sum(map(mul, d1, out))) > tr * D1)
                or (not pad2 and abs(c[2] - sum(map(mul, d2, out))) > tr * D2)):
            raise _InfeasibleError("equality rows not met")
        return out

    state = [0] * k  # 0 free, -1 at lower bound, +1 at upper bound
    bound: list[int] = []
    if guess:
        for j in guess:
            state[j] = -1
        bound = list(guess)
    # Primal-dual active-set sweeps (bound every violated point, release every
    # bound with a negative multiplier): usually optimal within a few sweeps.
    # Whatever they end with is pruned to a dual-feasible set for the
    # Goldfarb-Idnani iteration, which guarantees termination.
    for _ in range(_SWEEPS):
        free = [j for j in range(k) if state[j] == 0]
        if len(free) < rows:
            break
        sysm = system(free, bound)
        try:
            L = _chol3(*sysm[:6])
        except _InfeasibleError:
            break
        m0, m1, m2 = _sol3(L, *sysm[6:])
        changed = False
        for j in free:
            x = vs[j] * (m0 + m1 * d1[j] + m2 * d2[j])
            if lo[j] - x > tol:
                state[j] = -1
                changed = True
            elif x - hi[j] > tol:
                state[j] = 1
                changed = True
        for j in bound:
            sj = state[j]
            beta = lo[j] if sj < 0 else hi[j]
            if sj * (beta / vs[j] - (m0 + m1 * d1[j] + m2 * d2[j])) > 0.0:
                state[j] = 0
                changed = True
        if not changed:
            out = [0.0] * k
            for j in bound:
                out[j] = lo[j] if state[j] < 0 else hi[j]
            for j in free:
                x = vs[j] * (m0 + m1 * d1[j] + m2 * d2[j])
                out[j] = lo[j] if x < lo[j] else hi[j] if x > hi[j] else x
            return checked(out)
        bound = [j for j in range(k) if state[j] != 0]
    while bound:
        free = [j for j in range(k) if state[j] == 0]
        try:
            if len(free) < rows:
                raise _InfeasibleError("too few free points")
            sysm = system(free, bound)
            L = _chol3(*sysm[:6])
        except _InfeasibleError:
            for j in bound:
                state[j] = 0
            bound = []
            break
        m0, m1, m2 = _sol3(L, *sysm[6:])
        worst = 0.0
        jw = -1
        for j in bound:
            sj = state[j]
            beta = lo[j] if sj < 0 else hi[j]
            nu = -sj * (beta / vs[j] - (m0 + m1 * d1[j] + m2 * d2[j]))
            if nu < worst:
                worst, jw = nu, j
        if jw < 0:
            break
        state[jw] = 0
        bound.remove(jw)
    g00, g01, g02, g11, g12, g22, e0, e1, e2 = system(
        [j for j in range(k) if state[j] == 0], bound)
    fresh = True  # the system was assembled from scratch (no updates yet)
    p = -1
    sigma = beta_p = t = 0.0
    for _ in range(6 * k + 12):
        L = _chol3(g00, g01, g02, g11, g12, g22)
        m0, m1, m2 = _sol3(L, e0, e1, e2)
        if p < 0:
            worst = tol
            for j in range(k):
                if state[j] == 0:
                    x = vs[j] * (m0 + m1 * d1[j] + m2 * d2[j])
                    if lo[j] - x > worst:
                        worst, p, sigma, beta_p = lo[j] - x, j, 1.0, lo[j]
                    elif x - hi[j] > worst:
                        worst, p, sigma, beta_p = x - hi[j], j, -1.0, hi[j]
            if p < 0:
                break
            t = 0.0
        vp = vs[p]
        b1 = d1[p]
        b2 = d2[p]
        q0, q1, q2 = _sol3(L, 1.0, b1, b2)
        st = sigma * t * vp
        m0 -= st * q0
        m1 -= st * q1
        m2 -= st * q2
        xp = vp * (m0 + m1 * b1 + m2 * b2 + sigma * t)
        z = vp * (1.0 - vp * (q0 + b1 * q1 + b2 * q2))
        t2 = sigma * (beta_p - xp) / z if z > 1e-12 * vp else _INF
        t1 = _INF
        jd = -1
        sv = sigma * vp
        for j in bound:
            # j's bound multiplier nu (sign -sj) and its rate along the path
            sj = state[j]
            a1 = d1[j]
            a2 = d2[j]
            dnu = -sj * sv * (q0 + a1 * q1 + a2 * q2)
            if dnu < 0.0:
                beta = lo[j] if sj < 0 else hi[j]
                nu = -sj * (beta / vs[j] - (m0 + m1 * a1 + m2 * a2))
                ratio = (nu if nu > 0.0 else 0.0) / -dnu
                if ratio < t1:
                    t1, jd = ratio, j
        if t2 <= t1:
            j = p
            state[j] = -1 if sigma > 0.0 else 1
            bound.append(j)
            sgn = -1.0
            beta = beta_p
            p = -1
        elif jd >= 0:
            t += t1
            j = jd
            beta = lo[j] if state[j] < 0 else hi[j]
            state[j] = 0
            bound.remove(j)
            sgn = 1.0
        else:
            raise _InfeasibleError("bounds and equality rows are inconsistent")
        fresh = False
        v = sgn * vs[j]
        a1 = d1[j]
        a2 = d2[j]
        va1 = v * a1
        va2 = v * a2
        g00 += v
        g01 += va1
        g02 += va2
        g11 = 1.0 if pad1 else g11 + va1 * a1
        g12 += va1 * a2
        g22 = 1.0 if pad2 else g22 + va2 * a2
        e0 += sgn * beta
        e1 += sgn * a1 * beta
        e2 += sgn * a2 * beta
    else:
        raise _InfeasibleError("active-set iteration limit")
    free = [j for j in range(k) if state[j] == 0]
    if len(free) < rows:
        raise _InfeasibleError("too few free points")
    if not fresh:
        # Final solve from scratch on the optimal active set.
        sysm = system(free, bound)
        m0, m1, m2 = _sol3(_chol3(*sysm[:6]), *sysm[6:])
    out = [0.0] * k
    for j in bound:
        out[j] = lo[j] if state[j] < 0 else hi[j]
    for j in free:
        x = vs[j] * (m0 + m1 * d1[j] + m2 * d2[j])
        out[j] = lo[j] if x < lo[j] else hi[j] if x > hi[j] else x
    return checked(out)


# ---------------------------------------------------------------------------
# Vertical problem (V)
# ---------------------------------------------------------------------------


def _hull(xs: list[float], ys: list[float]) -> list[int]:
    """Indices of the convex hull's vertices, counter-clockwise (monotone
    chain; points on edges are not vertices)."""
    order = [j for _, _, j in sorted(zip(xs, ys, range(len(xs)), strict=False))]

    def chain(seq: list[int]) -> list[int]:
        out: list[int] = []
        for j in seq:
            xj = xs[j]
            yj = ys[j]
            while len(out) >= 2:
                a = out[-2]
                b = out[-1]
                if (xs[b] - xs[a]) * (yj - ys[a]) - (ys[b] - ys[a]) * (xj - xs[a]) > 0.0:
                    break
                out.pop()
            out.append(j)
        return out

    return chain(order)[:-1] + chain(order[::-1])[:-1]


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


def _segment(idx: list[int], ss: list[float], vs: list[float] | None, N: float, sP: float,
             tol_len: float, n: list[float]) -> None:
    """Load N on points ``idx`` of a line, coordinates ``ss`` along it, with
    the CoP at ``sP`` within their extent; writes the loads into ``n``."""
    smin = min(ss)
    smax = max(ss)
    if sP <= smin + tol_len:
        _share([j for j, s in zip(idx, ss, strict=False) if s <= smin + tol_len], vs, N, n)
        return
    if sP >= smax - tol_len:
        _share([j for j, s in zip(idx, ss, strict=False) if s >= smax - tol_len], vs, N, n)
        return
    m = len(ss)
    if m == 2:
        # Two points: the CoP alone fixes the split.
        lam = (sP - ss[0]) / (ss[1] - ss[0])
        n[idx[0]] = (1.0 - lam) * N
        n[idx[1]] = lam * N
        return
    vsub = None if vs is None else [vs[j] for j in idx]
    sbar = sum(ss) / m if vsub is None else sum(map(mul, vsub, ss)) / sum(vsub)
    try:
        x = _box_qp([s - sbar for s in ss], None, vsub, (N, (sP - sbar) * N, 0.0),
                    [0.0] * m, [_INF] * m, _FORCE_TOL * N)
    except _InfeasibleError:
        # Not reached in exact arithmetic (sP is strictly inside); keep a
        # feasible answer: split N between the two extreme points.
        lam = (sP - smin) / (smax - smin)
        n[idx[ss.index(smin)]] += (1.0 - lam) * N
        n[idx[ss.index(smax)]] += lam * N
        return
    for j, xj in zip(idx, x, strict=False):
        n[j] = xj


def _boundary(xs: list[float], ys: list[float], vs: list[float] | None, hull: list[int],
              N: float, rx: float, ry: float, tol_len: float, n: list[float]) -> None:
    """Load N with the CoP at the hull-boundary point nearest (rx, ry)."""
    best = _INF
    a = b = hull[0]
    tau = 0.0
    h = len(hull)
    for i in range(h):
        ia = hull[i]
        ib = hull[(i + 1) % h]
        ex = xs[ib] - xs[ia]
        ey = ys[ib] - ys[ia]
        ti = ((rx - xs[ia]) * ex + (ry - ys[ia]) * ey) / (ex * ex + ey * ey)
        ti = 0.0 if ti < 0.0 else 1.0 if ti > 1.0 else ti
        d2 = (rx - xs[ia] - ti * ex) ** 2 + (ry - ys[ia] - ti * ey) ** 2
        if d2 < best:
            best, a, b, tau = d2, ia, ib, ti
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


def _inside(g: _Geometry, ex: float, ey: float) -> tuple[list[int], float]:
    """Hull of the free points and the least signed distance of the
    centroid-relative point (ex, ey) to its edges (negative: outside)."""
    dxs, dys = g.dxs, g.dys
    hull = _hull(dxs, dys)
    h = len(hull)
    dmin = _INF
    for i in range(h):
        a = hull[i]
        b = hull[(i + 1) % h]
        hx = dxs[b] - dxs[a]
        hy = dys[b] - dys[a]
        dmin = min(dmin, (hx * (ey - dys[a]) - hy * (ex - dxs[a])) / math.hypot(hx, hy))
    return hull, dmin


def _vertical(g: _Geometry, vs: list[float] | None, N: float, rx: float, ry: float,
              guess: list[int] | None = None) -> tuple[list[float], bool]:
    """Solve (V) for the free points: loads ``n_j = -f_zj >= 0`` summing to
    N > 0 with CoP (rx, ry), or at the nearest producible CoP. Returns the
    loads and whether the CoP had to be moved. ``guess``: points expected
    to be unloaded (warm start)."""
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
        ss = [ux * dx + uy * dy for dx, dy in zip(dxs, dys, strict=False)]
        sP = ux * ex + uy * ey
        smin = min(ss)
        smax = max(ss)
        clamped = abs(uy * ex - ux * ey) > tol or sP < smin - tol or sP > smax + tol
        _segment(list(range(k)), ss, vs, N, min(max(sP, smin), smax), tol, n)
        return n, clamped
    # Every point satisfies v_j (1/s1 + d_j^T M^-1 d_j) <= 1 (its leverage), so
    # the hull lies in the ellipse e^T M^-1 e <= max_j 1/v_j - 1/s1: beyond it
    # the CoP is certainly outside and the active-set solve is skipped.
    sxx, sxy, syy = g.sxx, g.sxy, g.syy
    q = (syy * ex * ex - 2.0 * sxy * ex * ey + sxx * ey * ey) / (sxx * syy - sxy * sxy)
    if q <= (1.0 if vs is None else 1.0 / min(vs)) - 1.0 / g.s1 + 1e-9:
        unloaded = guess or []
        loaded = [j for j in range(k) if j not in unloaded]
        n = _vertical_newton(dxs, dys, vs, N, ex, ey, loaded)
        if n is not None:
            return n, False
        try:
            return _box_qp(dxs, dys, vs, (N, ex * N, ey * N), [0.0] * k, [_INF] * k,
                           _FORCE_TOL * N, guess), False
        except _InfeasibleError:
            n = [0.0] * k  # outside the hull, or rounding at its boundary
    hull, dmin = _inside(g, ex, ey)
    _boundary(dxs, dys, vs, hull, N, ex, ey, tol, n)
    return n, dmin < -tol


def _vertical_newton(dxs: list[float], dys: list[float], vs: list[float] | None, N: float,
                     ex: float, ey: float, free: list[int]) -> list[float] | None:
    """(V) inside the hull by primal-dual active-set (semismooth Newton)
    steps on ``n_j = v_j max(0, m0 + m1 dx_j + m2 dy_j)``, starting from the
    loaded points ``free``. Returns None when the steps do not settle (or a
    reduced system is singular); the caller then uses :func:`_box_qp`."""
    k = len(dxs)
    c1 = ex * N
    c2 = ey * N
    vtol = _FORCE_TOL * N / (float(k) if vs is None else sum(vs))
    in_free = [False] * k
    for j in free:
        in_free[j] = True
    for _ in range(_SWEEPS):
        if len(free) < 3:
            return None
        ax = [dxs[j] for j in free]
        ay = [dys[j] for j in free]
        if vs is None:
            g00 = float(len(free))
            g01 = sum(ax)
            g02 = sum(ay)
            g11 = sum(map(mul, ax, ax))
            g12 = sum(map(mul, ax, ay))
            g22 = sum(map(mul, ay, ay))
        else:
            av = [vs[j] for j in free]
            vx = list(map(mul, av, ax))
            g00 = sum(av)
            g01 = sum(vx)
            g02 = sum(map(mul, av, ay))
            g11 = sum(map(mul, vx, ax))
            g12 = sum(map(mul, vx, ay))
            g22 = sum(map(mul, av, map(mul, ay, ay)))
        try:
            m0, m1, m2 = _sol3(_chol3(g00, g01, g02, g11, g12, g22), N, c1, c2)
        except _InfeasibleError:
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
            if vs is None:
                n = [x if f and x > 0.0 else 0.0 for x, f in zip(vals, in_free, strict=False)]
            else:
                n = [v * x if f and x > 0.0 else 0.0
                     for v, x, f in zip(vs, vals, in_free, strict=False)]
            # Guard against a nearly singular reduced system: the rows must hold.
            tr = 1e-9 * N
            if (abs(sum(n) - N) > tr or abs(sum(map(mul, dxs, n)) - c1) > tr * max(map(abs, dxs))
                    or abs(sum(map(mul, dys, n)) - c2) > tr * max(map(abs, dys))):
                return None
            return n
        free = [j for j in range(k) if in_free[j]]
    return None


def _project_cop(g: _Geometry, rx: float, ry: float) -> tuple[float, float]:
    """Euclidean projection of a CoP onto the free points' convex hull."""
    ex = rx - g.cx
    ey = ry - g.cy
    if g.rank == 0:
        return g.cx, g.cy
    dxs, dys = g.dxs, g.dys
    if g.rank == 1:
        ss = [g.ux * dx + g.uy * dy for dx, dy in zip(dxs, dys, strict=False)]
        s = min(max(g.ux * ex + g.uy * ey, min(ss)), max(ss))
        return g.cx + g.ux * s, g.cy + g.uy * s
    hull, dmin = _inside(g, ex, ey)
    if dmin >= 0.0:
        return rx, ry
    n = [0.0] * len(dxs)
    _boundary(dxs, dys, None, hull, 1.0, ex, ey, g.tol_len, n)
    return g.cx + sum(map(mul, dxs, n)), g.cy + sum(map(mul, dys, n))


# ---------------------------------------------------------------------------
# Horizontal problem (H)
# ---------------------------------------------------------------------------


def _horizontal_newton(des: list[float] | None, vs: list[float] | None, F: float, c1: float,
                       hi: list[float], f: list[float], tol: float) -> list[float] | None:
    """(H) on one axis by primal-dual active-set (semismooth Newton) steps:
    ``f_j = clip(v_j (m0 + m1 de_j), -hi_j, hi_j)`` with (m0, m1) solving the
    rows ``sum f = F``, ``sum de f = c1`` (``des`` None: sum row only) on the
    points not at a bound. ``f``: the unconstrained minimum. Returns None
    when the steps do not settle; the caller then uses :func:`_box_qp`."""
    k = len(hi)
    rows = 1 if des is None else 2
    state = [0] * k  # 0 free, -1 at -hi, +1 at +hi
    for j in range(k):
        if f[j] > hi[j]:
            state[j] = 1
        elif f[j] < -hi[j]:
            state[j] = -1
    for _ in range(_SWEEPS):
        g00 = g01 = g11 = 0.0
        e0 = F
        e1 = c1
        nfree = 0
        for j in range(k):
            sj = state[j]
            de = 0.0 if des is None else des[j]
            if sj == 0:
                v = 1.0 if vs is None else vs[j]
                nfree += 1
                g00 += v
                g01 += v * de
                g11 += v * de * de
            else:
                beta = sj * hi[j]
                e0 -= beta
                e1 -= de * beta
        if nfree < rows:
            return None
        if des is None:
            m0 = e0 / g00
            m1 = 0.0
        else:
            det = g00 * g11 - g01 * g01
            if det <= 1e-12 * g00 * g11:
                return None
            m0 = (g11 * e0 - g01 * e1) / det
            m1 = (g00 * e1 - g01 * e0) / det
        if des is None:
            x = [m0] * k if vs is None else [v * m0 for v in vs]
        elif vs is None:
            x = [m0 + m1 * de for de in des]
        else:
            x = [v * (m0 + m1 * de) for v, de in zip(vs, des, strict=False)]
        changed = False
        for j in range(k):
            xj = x[j]
            h = hi[j]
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
        if not changed:
            out = [sj * h if sj else (h if xj > h else -h if xj < -h else xj)
                   for sj, h, xj in zip(state, hi, x, strict=False)]
            # Guard against a nearly singular reduced system: the rows must hold.
            tr = 1e-9 * sum(map(abs, out)) + 1e-300
            if abs(sum(out) - F) > tr or (
                    des is not None
                    and abs(sum(map(mul, des, out)) - c1) > tr * max(map(abs, des))):
                return None
            return out
    return None


def _horizontal_axis(es: list[float], ns: list[float], vs: list[float] | None, F: float,
                     mu: float, spread_tol: float) -> list[float]:
    """(H) along one axis for the loaded points (coordinates ``es``, loads
    ``ns``): minimum ``sum w f^2`` with ``sum f = F``, the centre row
    ``sum e f = e_cop F`` (e_cop: the loads' CoP) and ``|f_j| <= mu n_j``.
    When the pyramids cannot carry F every point is saturated towards F."""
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
    if see > s1 * spread_tol * spread_tol:
        row: list[float] | None = des
        c = (F, sum(map(mul, des, ns)) / NL * F, 0.0)
        A = c[1] / see
    else:
        row = None  # the loaded points share one coordinate: the row is implied
        c = (F, 0.0, 0.0)
        A = 0.0
    # Equality-constrained minimum first; usually inside the pyramids.
    b = F / s1
    if vs is None:
        f = [b + A * de for de in des]
    else:
        f = [v * (b + A * de) for v, de in zip(vs, des, strict=False)]
    tol = _FORCE_TOL * (abs(F) + cap)
    for fj, hj in zip(f, hi, strict=False):
        if fj > hj + tol or -fj > hj + tol:
            break
    else:
        return f
    out = _horizontal_newton(row, vs, F, c[1], hi, f, tol)
    if out is not None:
        return out
    lo = [-h for h in hi]
    try:
        return _box_qp(row, None, vs, c, lo, hi, tol)
    except _InfeasibleError:
        # Not reached in exact arithmetic: the proportional split is feasible.
        return [F * nj / NL for nj in ns]


def _constrained(g: _Geometry, vs: list[float] | None, fx: float, fy: float, fz: float,
                 rx: float, ry: float, fzs: list[float], vertical_ok: bool,
                 mu: float) -> tuple[list[float], list[float], list[float], bool]:
    """Forces of the free points when the closed form (vertical GAFs ``fzs``;
    ``vertical_ok``: those are feasible) is not. Returns f_x, f_y, f_z and
    whether the CoP was moved."""
    k = len(g.dxs)
    N = -fz
    if N <= 0.0:
        return [0.0] * k, [0.0] * k, [0.0] * k, True
    if vertical_ok:
        ns = [-f for f in fzs]
        clamped = False
    else:
        ns, clamped = _vertical(g, vs, N, rx, ry, [j for j, f in enumerate(fzs) if f > 0.0])
    cut = _LOADED_TOL * N
    loaded = [j for j in range(k) if ns[j] > cut]
    nl = [ns[j] for j in loaded]
    vl = None if vs is None else [vs[j] for j in loaded]
    fxl = _horizontal_axis([g.dxs[j] for j in loaded], nl, vl, fx, mu, g.spread_tol)
    fyl = _horizontal_axis([g.dys[j] for j in loaded], nl, vl, fy, mu, g.spread_tol)
    fxs = [0.0] * k
    fys = [0.0] * k
    for j, a, b in zip(loaded, fxl, fyl, strict=False):
        fxs[j] = a
        fys[j] = b
    return fxs, fys, [-x for x in ns], clamped


# ---------------------------------------------------------------------------
# Feasible allocation
# ---------------------------------------------------------------------------


def _closed_form_feasible(g: _Geometry, fxs: list[float], fys: list[float], fzs: list[float],
                          max_fz: float, fz: float, rx: float, ry: float,
                          mu: float) -> tuple[bool, bool]:
    """(vertical feasible, all feasible) for the closed form: pushing
    everywhere with the CoP reproduced, and inside the friction pyramids."""
    tolf = _FORCE_TOL * -fz
    if not (fz < 0.0 and max_fz <= tolf):
        return False, False
    if g.rank < 2:
        ex = rx - g.cx
        ey = ry - g.cy
        off = abs(g.uy * ex - g.ux * ey) if g.rank == 1 else math.hypot(ex, ey)
        if off > g.tol_len:
            return False, False
    mmu = -mu
    for a, b, c in zip(fxs, fys, fzs, strict=False):
        lim = mmu * c + tolf
        if a > lim or -a > lim or b > lim or -b > lim:
            return True, False
    return True, True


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
    friction pyramid (docs/allocation.md), solved lexicographically:

    (V) ``min sum w_j f_zj^2`` s.t. ``sum f_z = f_zP``, CoP ``= r_P``,
    ``f_zj <= 0``; then, for those f_z, (H) per axis
    ``min sum w_j f_xj^2`` s.t. ``sum f_x = f_xP``, ``sum x_j f_xj = x_P f_xP``
    (x_P: the CoP produced by (V)), ``|f_xj| <= mu (-f_zj)`` (likewise y).

    Returns the closed form unchanged (kind CLOSED_FORM) when it is feasible,
    else the exact optimum (CONSTRAINED). When r_P is outside the convex hull
    of the points, or ``f_zP >= 0``, the optimum for the hull point nearest
    r_P (CLAMPED_COP; no force at all when ``f_zP >= 0``). When the pyramids
    cannot carry ``f_xP`` (``f_yP``) it is reduced to ``mu |f_zP|`` with every
    point saturated.

    Args:
        p_xy: (k, 2) horizontal contact point positions.
        f_P: (3,) desired total GAF.
        r_P: (2,) desired CoP.
        mu: friction coefficient, pyramid ``|f_x|, |f_y| <= mu (-f_z)``.
        weights: (k,) positive per-point weights (None: all ones).
        fixed: point index -> given (3,) GAF, kept as given (not checked);
            the others are allocated as in :func:`pseudo_inverse_allocation`.
    """
    xs, ys = _points(p_xy)
    fP_arr, fP = _vector_copy(f_P, 3, "f_P")
    rP_arr, rP = _vector_copy(r_P, 2, "r_P")
    vs = _inverse_weights(weights, len(xs))
    mu = float(mu)
    if fixed:
        return _feasible_explicit(_explicit(xs, ys, vs, fP, rP, fixed), rP_arr, mu)
    fx, fy, fz = fP
    rx, ry = rP
    fxs, fys, fzs, g = _closed(xs, ys, vs, fx, fy, fz, rx * fz, ry * fz, rx, ry)
    max_fz = max(fzs)
    vertical_ok, ok = _closed_form_feasible(g, fxs, fys, fzs, max_fz, fz, rx, ry, mu)
    if ok:
        return AllocationResult(_stack(fxs, fys, fzs), AllocationKind.CLOSED_FORM,
                                rP_arr, max_fz, fP_arr)
    fxs, fys, fzs, clamped = _constrained(g, vs, fx, fy, fz, rx, ry, fzs, vertical_ok, mu)
    f_S = _stack(fxs, fys, fzs)
    fzt = sum(fzs)
    if fzt < 0.0:
        r_out = (g.cx + sum(map(mul, g.dxs, fzs)) / fzt, g.cy + sum(map(mul, g.dys, fzs)) / fzt)
    else:
        r_out = _project_cop(g, rx, ry)
    kind = AllocationKind.CLAMPED_COP if clamped else AllocationKind.CONSTRAINED
    return AllocationResult(f_S, kind, np.array(r_out), max_fz,
                            np.array((sum(fxs), sum(fys), fzt)))


def _feasible_explicit(rq: _Request, rP: np.ndarray, mu: float) -> AllocationResult:
    fxs, fys, fzs, g = _closed_request(rq)
    max_fz = max(fzs)
    vertical_ok, ok = _closed_form_feasible(g, fxs, fys, fzs, max_fz, rq.fz, rq.rx, rq.ry, mu)
    if ok:
        f_S = _stack_explicit(rq, fxs, fys, fzs)
        return AllocationResult(f_S, AllocationKind.CLOSED_FORM, rP, max_fz,
                                f_S.sum(axis=0))
    fxs, fys, fzs, clamped = _constrained(g, rq.vs, rq.fx, rq.fy, rq.fz, rq.rx, rq.ry, fzs,
                                          vertical_ok, mu)
    f_S = _stack_explicit(rq, fxs, fys, fzs)
    fzt = float(f_S[:, 2].sum())
    if fzt < 0.0:
        r_out = np.array(((rq.given_Mx + sum(map(mul, rq.xs, fzs))) / fzt,
                          (rq.given_My + sum(map(mul, rq.ys, fzs))) / fzt))
    else:
        r_out = np.array(_project_cop(g, rq.rx, rq.ry))
    kind = AllocationKind.CLAMPED_COP if clamped else AllocationKind.CONSTRAINED
    return AllocationResult(f_S, kind, r_out, max_fz, f_S.sum(axis=0))
