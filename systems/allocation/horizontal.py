"""The horizontal sub-problem (H) of the feasible allocation, per axis and
without the yaw row (docs/allocation.md): for the loads the vertical
sub-problem (V) found, ``horizontal_axis`` gives the loaded points' forces
along one axis, least weighted norm with the sum row, the centre row and
every point inside its friction limit ``|f_j| <= mu n_j``, by active-set steps
on Python floats with ``solve_box_qp`` as the terminating fallback. It sits
beside (V) (``systems.allocation.vertical``) and (H) with the yaw row
(``systems.allocation.yaw``); ``systems.allocation.feasible`` chooses among
them and the closed form.
"""

from __future__ import annotations

import math
from operator import mul

from systems.allocation.box_qp import ACTIVE_SET_SWEEPS, InfeasibleError, update_bound_states
from systems.allocation.box_qp_three_rows import solve_box_qp
from systems.allocation.vertical import FORCE_TOL


def _horizontal_active_set(rel: list[float] | None, inv_weights: list[float] | None, F: float,
                           centre_rhs: float, limits: list[float], f: list[float],
                           tol: float) -> list[float] | None:
    """(H) on one axis by primal-dual active-set (semismooth Newton) steps:
    ``f_j = clip(v_j (m0 + m1 d_j), -limit_j, limit_j)`` with (m0, m1)
    solving the rows ``sum f = F``, ``sum d f = centre_rhs`` (``rel`` = d;
    None: sum row only) on the points not at a bound. ``f``: the
    unconstrained minimum. Returns None when the steps do not settle; the
    caller then uses ``solve_box_qp``."""
    v = inv_weights
    k = len(limits)
    num_rows = 1 if rel is None else 2
    state = [0] * k  # 0 free, -1 at -limit, +1 at +limit
    for j in range(k):
        if f[j] > limits[j]:
            state[j] = 1
        elif f[j] < -limits[j]:
            state[j] = -1
    for _ in range(ACTIVE_SET_SWEEPS):
        g00 = g01 = g11 = 0.0
        e0 = F
        e1 = centre_rhs
        nfree = 0
        for j in range(k):
            sj = state[j]
            dj = 0.0 if rel is None else rel[j]
            if sj == 0:
                vj = 1.0 if v is None else v[j]
                nfree += 1
                g00 += vj
                g01 += vj * dj
                g11 += vj * dj * dj
            else:
                beta = sj * limits[j]
                e0 -= beta
                e1 -= dj * beta
        if nfree < num_rows:
            return None
        if rel is None:
            m0 = e0 / g00
            m1 = 0.0
        else:
            det = g00 * g11 - g01 * g01
            if det <= 1e-12 * g00 * g11:
                return None
            m0 = (g11 * e0 - g01 * e1) / det
            m1 = (g00 * e1 - g01 * e0) / det
        if rel is None:
            x = [m0] * k if v is None else [vj * m0 for vj in v]
        elif v is None:
            x = [m0 + m1 * dj for dj in rel]
        else:
            x = [vj * (m0 + m1 * dj) for vj, dj in zip(v, rel, strict=False)]
        changed = update_bound_states(x, limits, state, tol)
        if not changed:
            out = [sj * h if sj else (h if xj > h else -h if xj < -h else xj)
                   for sj, h, xj in zip(state, limits, x, strict=False)]
            # Guard against a nearly singular reduced system: the rows must hold.
            tr = 1e-9 * sum(map(abs, out)) + 1e-300
            if abs(sum(out) - F) > tr or (
                    rel is not None
                    and abs(sum(map(mul, rel, out)) - centre_rhs) > tr * max(map(abs, rel))):
                return None
            return out
    return None


def horizontal_axis(coords: list[float], loads: list[float], inv_weights: list[float] | None,
                    F: float, mu: float, spread_tol: float) -> list[float]:
    """(H) along one axis for the loaded points (coordinates ``coords``,
    loads ``loads``): minimum ``sum w f^2`` with ``sum f = F``, the centre row
    ``sum e f = e_cop F`` (e_cop: the loads' CoP) and ``|f_j| <= mu n_j``.
    When the pyramids cannot carry F every point is saturated towards F."""
    v = inv_weights
    total_load = sum(loads)
    capacity = mu * total_load
    if abs(F) >= capacity * (1.0 - 1e-12):
        signed_mu = math.copysign(mu, F)
        return [signed_mu * nj for nj in loads]
    if v is None:
        s1 = float(len(coords))
        mean = sum(coords) / s1
        rel = [e - mean for e in coords]
        m_ee = sum(map(mul, rel, rel))
    else:
        s1 = sum(v)
        mean = sum(map(mul, v, coords)) / s1
        rel = [e - mean for e in coords]
        m_ee = sum(map(mul, v, map(mul, rel, rel)))
    limits = [mu * nj for nj in loads]
    if m_ee > s1 * spread_tol * spread_tol:
        centre_row: list[float] | None = rel
        centre_rhs = sum(map(mul, rel, loads)) / total_load * F
        slope = centre_rhs / m_ee
    else:
        centre_row = None  # the loaded points share one coordinate: the row is implied
        centre_rhs = 0.0
        slope = 0.0
    # Equality-constrained minimum first (eq 23 or 24 on the loaded points);
    # usually inside the pyramids.
    mean_force = F / s1
    if v is None:
        f = [mean_force + slope * dj for dj in rel]
    else:
        f = [vj * (mean_force + slope * dj) for vj, dj in zip(v, rel, strict=False)]
    tol = FORCE_TOL * (abs(F) + capacity)
    for fj, hj in zip(f, limits, strict=False):
        if fj > hj + tol or -fj > hj + tol:
            break
    else:
        return f
    out = _horizontal_active_set(centre_row, v, F, centre_rhs, limits, f, tol)
    if out is not None:
        return out
    lower = [-h for h in limits]
    try:
        return solve_box_qp(centre_row, None, v, (F, centre_rhs, 0.0), lower, limits, tol)
    except InfeasibleError:
        # Not reached in exact arithmetic: the proportional split is feasible.
        return [F * nj / total_load for nj in loads]
