"""The feasible contact-force allocation: the closed form's objective (P5,
eqs 22-24) with every point pushing and inside a friction pyramid.

:func:`feasible_allocation` solves it lexicographically (docs/allocation.md):
the vertical sub-problem (V) (``systems.allocation.vertical``), then the
horizontal sub-problem (H) per axis (``systems.allocation.horizontal``) or
with the yaw row (``systems.allocation.yaw``), for the loads (V) found. It
returns the closed form (``systems.allocation.closed_form``) itself whenever
that is already feasible. Both sub-problems are solved exactly by active-set
steps over the contact points, with the box QPs of
``systems.allocation.box_qp`` and ``systems.allocation.box_qp_three_rows`` as
the terminating fallback.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from enum import IntEnum
from operator import mul
from typing import NamedTuple

import numpy as np

from systems.allocation.closed_form import (
    FreeRequest,
    SupportGeometry,
    closed_form,
    closed_form_of_request,
    parse_inverse_weights,
    parse_points,
    parse_vector,
    parse_vector_and_copy,
    stack_forces,
    stack_with_fixed,
    take_out_fixed,
)
from systems.allocation.horizontal import horizontal_axis
from systems.allocation.vertical import FORCE_TOL, project_cop_onto_hull, solve_vertical
from systems.allocation.yaw import add_yaw_row, horizontal_with_yaw

# A point carrying less than _LOADED_TOL * N of the vertical load carries no
# horizontal force.
_LOADED_TOL = 1e-12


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
# Feasible allocation
# ---------------------------------------------------------------------------


# Given the allocated points' loads: the point (centroid-relative; None: the
# loads' CoP) about whose vertical the yaw row holds, and the yaw moment there.
YawTarget = Callable[[list[float]], tuple[float | None, float | None, float]]


def _constrained(geometry: SupportGeometry, inv_weights: list[float] | None, f_x: float,
                 f_y: float, f_z: float, cop_x: float, cop_y: float, closed_f_zs: list[float],
                 vertical_ok: bool, mu: float, yaw_target: YawTarget | None
                 ) -> tuple[list[float], list[float], list[float], bool]:
    """Forces of the allocated points when the closed form (vertical GAFs
    ``closed_f_zs``; ``vertical_ok``: those are feasible) is not. Returns
    f_x, f_y, f_z and whether the CoP was moved. ``yaw_target``: None, (H)
    per axis as eqs 23-24; else (H) with the yaw row."""
    k = len(geometry.rel_xs)
    N = -f_z
    if N <= 0.0:
        return [0.0] * k, [0.0] * k, [0.0] * k, True
    if vertical_ok:
        loads = [-f for f in closed_f_zs]
        clamped = False
    else:
        pulling = [j for j, f in enumerate(closed_f_zs) if f > 0.0]
        loads, clamped = solve_vertical(geometry, inv_weights, N, cop_x, cop_y, pulling)
    cut = _LOADED_TOL * N
    loaded = [j for j in range(k) if loads[j] > cut]
    loaded_loads = [loads[j] for j in loaded]
    loaded_v = None if inv_weights is None else [inv_weights[j] for j in loaded]
    loaded_xs = [geometry.rel_xs[j] for j in loaded]
    loaded_ys = [geometry.rel_ys[j] for j in loaded]
    if yaw_target is None:
        f_x_loaded = horizontal_axis(loaded_xs, loaded_loads, loaded_v, f_x, mu,
                                     geometry.spread_tol)
        f_y_loaded = horizontal_axis(loaded_ys, loaded_loads, loaded_v, f_y, mu,
                                     geometry.spread_tol)
    else:
        ax, ay, tau = yaw_target(loads)
        f_x_loaded, f_y_loaded = horizontal_with_yaw(loaded_xs, loaded_ys, loaded_loads,
                                                     loaded_v, f_x, f_y, mu,
                                                     geometry.spread_tol, ax, ay, tau)
    f_xs = [0.0] * k
    f_ys = [0.0] * k
    for j, a, b in zip(loaded, f_x_loaded, f_y_loaded, strict=False):
        f_xs[j] = a
        f_ys[j] = b
    return f_xs, f_ys, [-n for n in loads], clamped


def _vertical_feasible(geometry: SupportGeometry, max_f_z: float, f_z: float, cop_x: float,
                       cop_y: float) -> bool:
    """The closed form's vertical forces push everywhere and reproduce the CoP."""
    if not (f_z < 0.0 and max_f_z <= FORCE_TOL * -f_z):
        return False
    if geometry.rank < 2:
        ex = cop_x - geometry.centroid_x
        ey = cop_y - geometry.centroid_y
        off = (abs(geometry.axis_y * ex - geometry.axis_x * ey) if geometry.rank == 1
               else math.hypot(ex, ey))
        if off > geometry.length_tol:
            return False
    return True


def _inside_pyramids(f_xs: list[float], f_ys: list[float], f_zs: list[float], f_z: float,
                     mu: float) -> bool:
    tolf = FORCE_TOL * -f_z
    minus_mu = -mu
    for a, b, c in zip(f_xs, f_ys, f_zs, strict=False):
        limit = minus_mu * c + tolf
        if a > limit or -a > limit or b > limit or -b > limit:
            return False
    return True


def _closed_form_with_yaw(geometry: SupportGeometry, inv_weights: list[float] | None,
                          f_xs: list[float], f_ys: list[float], centre_rows: bool, ax: float,
                          ay: float, tau: float) -> tuple[list[float], list[float]]:
    """Eqs (23)-(24) plus the least change that gives the yaw moment ``tau``
    about the vertical through (ax, ay) (centroid-relative): the closed form
    of (H) with the yaw row."""
    degenerate = geometry.inv_weight_sum * geometry.spread_tol * geometry.spread_tol
    rows = (centre_rows and geometry.m_xx > degenerate, centre_rows and geometry.m_yy > degenerate)
    return add_yaw_row(geometry.rel_xs, geometry.rel_ys, inv_weights,
                       (geometry.m_xx, geometry.m_xy, geometry.m_yy), rows, degenerate, f_xs,
                       f_ys, ax, ay, tau)


def _yaw_request(moment: np.ndarray | None) -> float:
    """The z component of a desired moment (3 entries; None: zero)."""
    if moment is None:
        return 0.0
    return parse_vector(moment, 3, "moment")[2]


def feasible_allocation(
    p_xy: np.ndarray,
    f_P: np.ndarray,
    r_P: np.ndarray,
    mu: float,
    weights: np.ndarray | None = None,
    *,
    fixed: Mapping[int, np.ndarray] | None = None,
    moment: np.ndarray | None = None,
    yaw_row: bool = True,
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
            the others are allocated as in ``pseudo_inverse_allocation``.
        moment: (3,) desired ground-applied moment N beyond that of f_P at
            the CoP (a couple, so the same about the CoM; None: zero). On the
            coplanar points this law takes, N_x and N_y are carried by the
            CoP (the caller's r_P); N_z is the yaw row's target.
        yaw_row: add the yaw row ``sum_j ((p_j - r_P) x f_j)_z = N_z`` to
            (H) (it changes horizontal forces only); False: (H) as eqs 23-24.
    """
    xs, ys = parse_points(p_xy)
    f_P_array, f_P_list = parse_vector_and_copy(f_P, 3, "f_P")
    r_P_array, r_P_list = parse_vector_and_copy(r_P, 2, "r_P")
    inv_weights = parse_inverse_weights(weights, len(xs))
    mu = float(mu)
    tau = _yaw_request(moment)
    if fixed:
        request = take_out_fixed(xs, ys, inv_weights, f_P_list, r_P_list, fixed)
        return _feasible_with_fixed(request, r_P_array, mu, tau if yaw_row else None)
    f_x, f_y, f_z = f_P_list
    cop_x, cop_y = r_P_list
    f_xs, f_ys, f_zs, geometry = closed_form(xs, ys, inv_weights, f_x, f_y, f_z, cop_x * f_z,
                                             cop_y * f_z, cop_x, cop_y)
    max_f_z = max(f_zs)
    vertical_ok = _vertical_feasible(geometry, max_f_z, f_z, cop_x, cop_y)
    if vertical_ok:
        if yaw_row:
            f_xs, f_ys = _closed_form_with_yaw(geometry, inv_weights, f_xs, f_ys, True,
                                               cop_x - geometry.centroid_x,
                                               cop_y - geometry.centroid_y, tau)
        if _inside_pyramids(f_xs, f_ys, f_zs, f_z, mu):
            return AllocationResult(stack_forces(f_xs, f_ys, f_zs), AllocationKind.CLOSED_FORM,
                                    r_P_array, max_f_z, f_P_array)
    yaw_target = None if not yaw_row else lambda loads: (None, None, tau)
    f_xs, f_ys, f_zs, clamped = _constrained(geometry, inv_weights, f_x, f_y, f_z, cop_x,
                                             cop_y, f_zs, vertical_ok, mu, yaw_target)
    f_S = stack_forces(f_xs, f_ys, f_zs)
    total_f_z = sum(f_zs)
    if total_f_z < 0.0:
        r_out = (geometry.centroid_x + sum(map(mul, geometry.rel_xs, f_zs)) / total_f_z,
                 geometry.centroid_y + sum(map(mul, geometry.rel_ys, f_zs)) / total_f_z)
    else:
        r_out = project_cop_onto_hull(geometry, cop_x, cop_y)
    kind = AllocationKind.CLAMPED_COP if clamped else AllocationKind.CONSTRAINED
    return AllocationResult(f_S, kind, np.array(r_out), max_f_z,
                            np.array((sum(f_xs), sum(f_ys), total_f_z)))


def _free_yaw_target(request: FreeRequest, geometry: SupportGeometry, tau: float, ax: float,
                     ay: float) -> tuple[float, float, float]:
    """The free points' share of the yaw moment ``tau`` about the vertical
    through the total CoP (ax, ay): (centroid-relative ax, ay, the free
    points' yaw there), the fixed points' own yaw taken out."""
    fixed_yaw = request.fixed_yaw - ax * request.fixed_f_y + ay * request.fixed_f_x
    return ax - geometry.centroid_x, ay - geometry.centroid_y, tau - fixed_yaw


def _feasible_with_fixed(request: FreeRequest, r_P: np.ndarray, mu: float,
                         tau: float | None) -> AllocationResult:
    """``feasible_allocation`` with fixed points; ``tau``: the yaw row's
    target about the total CoP (None: no yaw row)."""
    f_xs, f_ys, f_zs, geometry = closed_form_of_request(request)
    max_f_z = max(f_zs)
    vertical_ok = _vertical_feasible(geometry, max_f_z, request.f_z, request.cop_x,
                                     request.cop_y)
    if vertical_ok:
        if tau is not None:
            ax, ay, tau_free = _free_yaw_target(request, geometry, tau, float(r_P[0]),
                                                float(r_P[1]))
            f_xs, f_ys = _closed_form_with_yaw(geometry, request.inv_weights, f_xs, f_ys,
                                               request.centre_rows_at_cop, ax, ay, tau_free)
        if _inside_pyramids(f_xs, f_ys, f_zs, request.f_z, mu):
            f_S = stack_with_fixed(request, f_xs, f_ys, f_zs)
            return AllocationResult(f_S, AllocationKind.CLOSED_FORM, r_P, max_f_z,
                                    f_S.sum(axis=0))

    def yaw_target(loads: list[float]) -> tuple[float, float, float]:
        # The total CoP these loads give, with the fixed points' vertical forces.
        total = sum(loads) - sum(f[2] for f in request.fixed_forces.values())
        if not total > 0.0:
            return _free_yaw_target(request, geometry, tau, float(r_P[0]), float(r_P[1]))
        free_x = sum(map(mul, geometry.rel_xs, loads)) + geometry.centroid_x * sum(loads)
        free_y = sum(map(mul, geometry.rel_ys, loads)) + geometry.centroid_y * sum(loads)
        ax = (free_x - request.fixed_moment_x) / total
        ay = (free_y - request.fixed_moment_y) / total
        return _free_yaw_target(request, geometry, tau, ax, ay)

    f_xs, f_ys, f_zs, clamped = _constrained(geometry, request.inv_weights, request.f_x,
                                             request.f_y, request.f_z, request.cop_x,
                                             request.cop_y, f_zs, vertical_ok, mu,
                                             None if tau is None else yaw_target)
    f_S = stack_with_fixed(request, f_xs, f_ys, f_zs)
    total_f_z = float(f_S[:, 2].sum())
    if total_f_z < 0.0:
        r_out = np.array(((request.fixed_moment_x + sum(map(mul, request.xs, f_zs))) / total_f_z,
                          (request.fixed_moment_y + sum(map(mul, request.ys, f_zs))) / total_f_z))
    else:
        r_out = np.array(project_cop_onto_hull(geometry, request.cop_x, request.cop_y))
    kind = AllocationKind.CLAMPED_COP if clamped else AllocationKind.CONSTRAINED
    return AllocationResult(f_S, kind, r_out, max_f_z, f_S.sum(axis=0))
