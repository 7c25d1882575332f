"""The paper's closed-form contact-force allocation (P5, eqs 22-24): distribute
a desired total ground applied force (GAF) over the preset contact points.

Sign convention: a GAF is the force the robot applies *to the ground*,
expressed in the world frame with z up. Standing still, the total GAF is
``f_P = [0, 0, -m g]``; a contact point pushes when its vertical GAF
``f_zj <= 0`` and would have to pull the ground (impossible) when
``f_zj > 0``. The centre of pressure (CoP) of vertical GAFs ``f_zj`` at
horizontal positions ``p_j`` is ``sum_j p_j f_zj / sum_j f_zj``.

:func:`pseudo_inverse_allocation` is the paper's norm-minimal closed form,
optionally weighted, with a minimum-norm least-squares fallback when the
geometry is degenerate (a single point, coincident or collinear points). The
pieces ``systems.allocation.feasible`` builds on are public too: the input
checks, :func:`take_out_fixed` (points whose forces are given) and
:func:`closed_form` with the :class:`SupportGeometry` it computes.

The per-call arithmetic works on Python floats because the arrays are tiny
(at most a few dozen points). The problem is stated in docs/allocation.md.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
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

# ---------------------------------------------------------------------------
# Input checks
# ---------------------------------------------------------------------------


def parse_points(p_xy: np.ndarray) -> tuple[list[float], list[float]]:
    """The x and y coordinates of a (k, 2) array of points, k >= 1."""
    points = np.asarray(p_xy, dtype=float)
    if points.ndim != 2 or points.shape[1] != 2 or points.shape[0] == 0:
        raise ValueError(f"p_xy must have shape (k, 2) with k >= 1, got {points.shape}")
    xs, ys = points.T.tolist()
    return xs, ys


def parse_vector(a: np.ndarray, n: int, name: str) -> list[float]:
    """The n entries of ``a`` as floats."""
    return parse_vector_and_copy(a, n, name)[1]


def parse_vector_and_copy(a: np.ndarray, n: int, name: str) -> tuple[np.ndarray, list[float]]:
    """A float array copy of ``a`` (n entries) and its entries as floats."""
    if type(a) is np.ndarray and a.shape == (n,) and a.dtype.char == "d":
        copy = a.copy()
        return copy, copy.tolist()
    copy = np.array(a, dtype=float).reshape(-1)
    if copy.shape[0] != n:
        raise ValueError(f"{name} must have {n} entries, got {copy.shape[0]}")
    return copy, copy.tolist()


def parse_inverse_weights(weights: np.ndarray | None, k: int) -> list[float] | None:
    """``1 / w_j`` of positive per-point weights (None: all ones)."""
    if weights is None:
        return None
    w = parse_vector(weights, k, "weights")
    if not all(wj > 0.0 for wj in w):
        raise ValueError("weights must be positive")
    return [1.0 / wj for wj in w]


# ---------------------------------------------------------------------------
# Points with given forces
# ---------------------------------------------------------------------------


class FreeRequest(NamedTuple):
    """What is left to allocate over the free points once the fixed points'
    forces are taken out of the total force and of the CoP moment."""

    xs: list[float]  # the free points' coordinates
    ys: list[float]
    inv_weights: list[float] | None  # the free points' 1 / w_j (None: all ones)
    f_x: float  # total GAF left for the free points
    f_y: float
    f_z: float
    moment_x: float  # vertical moment target sum_j x_j f_zj (about the origin)
    moment_y: float
    cop_x: float  # the free points' CoP target (the request's CoP when f_z == 0)
    cop_y: float
    centre_rows_at_cop: bool  # horizontal centre rows at the CoP; else at the centroid
    free_points: list[int]
    fixed_forces: dict[int, list[float]]
    num_points: int  # free and fixed
    fixed_moment_x: float  # sum_j x_j f_zj over the fixed points
    fixed_moment_y: float
    fixed_yaw: float  # sum_j x_j f_yj - y_j f_xj over the fixed points (about the origin)
    fixed_f_x: float  # sum_j f_xj over the fixed points
    fixed_f_y: float


def take_out_fixed(
    xs: list[float],
    ys: list[float],
    inv_weights: list[float] | None,
    f_P: list[float],
    r_P: list[float],
    fixed: Mapping[int, np.ndarray],
) -> FreeRequest:
    """Take the given forces out of the total force and the CoP moment."""
    k = len(xs)
    given: dict[int, list[float]] = {}
    for j, f in fixed.items():
        jj = int(j)
        if not 0 <= jj < k:
            raise ValueError(f"fixed point index {j} out of range for {k} points")
        given[jj] = parse_vector(f, 3, f"fixed[{j}]")
    free = [j for j in range(k) if j not in given]
    if not free:
        raise ValueError("at least one contact point must be left to allocate")
    f_x, f_y, f_z = f_P
    cop_x, cop_y = r_P
    fixed_mx = fixed_my = fixed_yaw = fixed_fx = fixed_fy = 0.0
    for j, (gx, gy, gz) in given.items():
        f_x -= gx
        f_y -= gy
        f_z -= gz
        fixed_mx += xs[j] * gz
        fixed_my += ys[j] * gz
        fixed_yaw += xs[j] * gy - ys[j] * gx
        fixed_fx += gx
        fixed_fy += gy
    moment_x = cop_x * f_P[2] - fixed_mx
    moment_y = cop_y * f_P[2] - fixed_my
    centred = f_z != 0.0
    if centred:
        cop_x = moment_x / f_z
        cop_y = moment_y / f_z
    return FreeRequest(
        [xs[j] for j in free],
        [ys[j] for j in free],
        None if inv_weights is None else [inv_weights[j] for j in free],
        f_x, f_y, f_z, moment_x, moment_y, cop_x, cop_y, centred, free, given, k,
        fixed_mx, fixed_my, fixed_yaw, fixed_fx, fixed_fy,
    )


def stack_forces(f_x: list[float], f_y: list[float], f_z: list[float]) -> np.ndarray:
    """(k, 3) rows ``[f_x, f_y, f_z]``."""
    return np.array((f_x, f_y, f_z)).T


def stack_with_fixed(request: FreeRequest, f_x: list[float], f_y: list[float],
                     f_z: list[float]) -> np.ndarray:
    """(k, 3) rows of the free points' forces and the fixed points' given ones."""
    out = np.zeros((request.num_points, 3))
    free = request.free_points
    out[free, 0] = f_x
    out[free, 1] = f_y
    out[free, 2] = f_z
    for j, f in request.fixed_forces.items():
        out[j] = f
    return out


# ---------------------------------------------------------------------------
# Support geometry and the closed form
# ---------------------------------------------------------------------------


class SupportGeometry(NamedTuple):
    """Weighted moments of the allocated points about their weighted centroid
    (``v_j = 1 / w_j``)."""

    inv_weight_sum: float  # s1 = sum_j v_j
    centroid_x: float  # c = sum_j v_j p_j / s1
    centroid_y: float
    rel_xs: list[float]  # d_j = p_j - c
    rel_ys: list[float]
    m_xx: float  # M = sum_j v_j d_j d_j^T
    m_xy: float
    m_yy: float
    rank: int  # of M: 0 one location, 1 collinear, 2 spans the plane
    axis_x: float  # principal direction (unit; set when rank < 2)
    axis_y: float
    m_max: float  # largest eigenvalue of M
    spread_tol: float  # spread (length) below which a direction is degenerate
    length_tol: float  # length tolerance for CoP producibility


def centroid_moments(xs: list[float], ys: list[float], v: list[float] | None
                     ) -> tuple[float, float, float, list[float], list[float], float, float,
                                float]:
    """s1 = sum_j v_j, the weighted centroid c = sum_j v_j p_j / s1, the points
    relative to it d_j = p_j - c, and M = sum_j v_j d_j d_j^T's entries
    (``v`` None: every v_j = 1)."""
    if v is None:
        s1 = float(len(xs))
        cx = sum(xs) / s1
        cy = sum(ys) / s1
        dxs = [x - cx for x in xs]
        dys = [y - cy for y in ys]
        m_xx = m_xy = m_yy = 0.0
        for dx, dy in zip(dxs, dys, strict=False):
            m_xx += dx * dx
            m_xy += dx * dy
            m_yy += dy * dy
    else:
        s1 = sum(v)
        cx = sum(map(mul, v, xs)) / s1
        cy = sum(map(mul, v, ys)) / s1
        dxs = [x - cx for x in xs]
        dys = [y - cy for y in ys]
        vdx = list(map(mul, v, dxs))
        m_xx = sum(map(mul, vdx, dxs))
        m_xy = sum(map(mul, vdx, dys))
        m_yy = sum(map(mul, v, map(mul, dys, dys)))
    return s1, cx, cy, dxs, dys, m_xx, m_xy, m_yy


# The closed form's per-point f_x, f_y, f_z and the geometry it was computed on.
ClosedForm = tuple[list[float], list[float], list[float], SupportGeometry]


def closed_form(
    xs: list[float],
    ys: list[float],
    inv_weights: list[float] | None,
    f_x: float,
    f_y: float,
    f_z: float,
    moment_x: float,
    moment_y: float,
    centre_x: float | None,
    centre_y: float | None,
) -> ClosedForm:
    """Eqs 22-24: weighted minimum-norm forces with ``sum f = (f_x, f_y,
    f_z)``, vertical moment ``sum_j (x_j, y_j) f_zj = (moment_x, moment_y)``
    and horizontal centre rows ``sum_j x_j f_xj = centre_x f_x``,
    ``sum_j y_j f_yj = centre_y f_y`` (dropped when centre_x is None).

    The rows are taken relative to the weighted centroid, where
    ``A W^-1 A^T`` is block diagonal. Rows the geometry cannot satisfy are
    met in the least-squares sense (minimum-norm least squares). Returns the
    per-point f_x, f_y, f_z and the support geometry."""
    v = inv_weights
    # About the weighted centroid c, A W^-1 A^T is diag(M, s1) for (22),
    # diag(M_xx, s1) for (23), diag(M_yy, s1) for (24).
    s1, cx, cy, dxs, dys, m_xx, m_xy, m_yy = centroid_moments(xs, ys, v)
    m_max = 0.5 * (m_xx + m_yy) + math.hypot(0.5 * (m_xx - m_yy), m_xy)
    rms_major = math.sqrt(m_max / s1)  # rms spread along the principal direction
    scale = abs(cx) + abs(cy) + rms_major
    spread_tol = _REL_SPREAD * rms_major + _ABS_SPREAD * scale
    degenerate_moment = s1 * spread_tol * spread_tol
    det = m_xx * m_yy - m_xy * m_xy
    ux = uy = 0.0
    if m_max <= degenerate_moment:
        rank = 0
    elif det >= 1e-8 * m_max * m_max:
        rank = 2
    else:
        # Possibly collinear: get the minor moment without cancellation.
        if m_xx >= m_yy:
            ux, uy = m_max - m_yy, m_xy
        else:
            ux, uy = m_xy, m_max - m_xx
        un = math.hypot(ux, uy)
        ux /= un
        uy /= un
        if v is None:
            m_min = sum((uy * dx - ux * dy) ** 2 for dx, dy in zip(dxs, dys, strict=False))
        else:
            m_min = sum(
                vj * (uy * dx - ux * dy) ** 2 for vj, dx, dy in zip(v, dxs, dys, strict=False)
            )
        rank = 1 if m_min <= degenerate_moment else 2
        det = m_max * m_min
    # (22): [a, b] = M^-1 (r_P - c) f_zP (M^+ when rank < 2), moments about c.
    mx = moment_x - cx * f_z
    my = moment_y - cy * f_z
    if rank == 2:
        a = (m_yy * mx - m_xy * my) / det
        b = (m_xx * my - m_xy * mx) / det
    elif rank == 1:
        s = (ux * mx + uy * my) / m_max
        a = ux * s
        b = uy * s
    else:
        a = b = 0.0
    c0 = f_z / s1
    bx = f_x / s1
    by = f_y / s1
    # (23), (24): the centre rows' multipliers, (x_P - c_x) f_xP / M_xx.
    ax = (centre_x - cx) * f_x / m_xx if centre_x is not None and m_xx > degenerate_moment else 0.0
    ay = (centre_y - cy) * f_y / m_yy if centre_y is not None and m_yy > degenerate_moment else 0.0
    if v is None:
        f_zs = [c0 + a * dx + b * dy for dx, dy in zip(dxs, dys, strict=False)]  # (22)
        f_xs = [bx + ax * dx for dx in dxs]  # (23)
        f_ys = [by + ay * dy for dy in dys]  # (24)
    else:
        f_zs = [vj * (c0 + a * dx + b * dy)
                for vj, dx, dy in zip(v, dxs, dys, strict=False)]  # (22)
        f_xs = [vj * (bx + ax * dx) for vj, dx in zip(v, dxs, strict=False)]  # (23)
        f_ys = [vj * (by + ay * dy) for vj, dy in zip(v, dys, strict=False)]  # (24)
    length_tol = _LEN_TOL * rms_major + 10.0 * _ABS_SPREAD * scale or 1e-300
    geometry = SupportGeometry(s1, cx, cy, dxs, dys, m_xx, m_xy, m_yy, rank, ux, uy, m_max,
                               spread_tol, length_tol)
    return f_xs, f_ys, f_zs, geometry


def closed_form_of_request(request: FreeRequest) -> ClosedForm:
    """:func:`closed_form` over the free points of a request."""
    centred = request.centre_rows_at_cop
    return closed_form(request.xs, request.ys, request.inv_weights, request.f_x, request.f_y,
                       request.f_z, request.moment_x, request.moment_y,
                       request.cop_x if centred else None, request.cop_y if centred else None)


def pseudo_inverse_allocation(
    p_xy: np.ndarray,
    f_P: np.ndarray,
    r_P: np.ndarray,
    weights: np.ndarray | None = None,
    *,
    fixed: Mapping[int, np.ndarray] | None = None,
) -> np.ndarray:
    """P5, the paper's closed form (eqs 22-24), ``f = W^-1 A^T (A W^-1 A^T)^-1 b``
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
    xs, ys = parse_points(p_xy)
    f_P_list = parse_vector(f_P, 3, "f_P")
    r_P_list = parse_vector(r_P, 2, "r_P")
    inv_weights = parse_inverse_weights(weights, len(xs))
    if fixed:
        request = take_out_fixed(xs, ys, inv_weights, f_P_list, r_P_list, fixed)
        f_xs, f_ys, f_zs, _ = closed_form_of_request(request)
        return stack_with_fixed(request, f_xs, f_ys, f_zs)
    f_x, f_y, f_z = f_P_list
    cop_x, cop_y = r_P_list
    f_xs, f_ys, f_zs, _ = closed_form(xs, ys, inv_weights, f_x, f_y, f_z, cop_x * f_z,
                                      cop_y * f_z, cop_x, cop_y)
    return stack_forces(f_xs, f_ys, f_zs)
