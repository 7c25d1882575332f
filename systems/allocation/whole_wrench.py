"""The whole wrench over any contact points: P5 for points with any normal.

    minimise    sum_i w_i |f_i|^2
    subject to  sum_i f_i = f_P,   sum_i (p_i - p_C) x f_i = N_C,
                sum_{i in S} n_i . f_i = s_S f_zP        (each load share S)
                |t1_i . f_i| <= mu_i (-n_i . f_i),  |t2_i . f_i| <= mu_i (-n_i . f_i)

GAFs, world frame. Where the wrench is not producible the horizontal part of
``f_P`` is scaled down (D.9 generalised); where no fraction in [0, 1] is
producible, the producible wrench nearest ``(0, 0, f_zP, N_C)`` in the norm
``|df|^2 + |dN|^2 / L^2`` (``L``: the points' rms distance from the CoM),
with the fault flag. :func:`allocate_whole_wrench` keeps today's law for
ground feet. docs/allocation.md, "The whole wrench over any contact points".
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from enum import IntEnum
from typing import NamedTuple

import numpy as np

from systems.allocation.feasible import feasible_allocation

# Constraint violations and wrench residuals allowed, relative to the request's
# scale (the problem is solved on the request divided by it).
_TOL = 1e-11
# Newton steps of the D.9 generalisation (a few suffice: each passes a face).
_NEWTON_STEPS = 40
# Weight of the load-share rows in the nearest-wrench NNLS before they are made
# exact on its active set.
_SHARE_WEIGHT = 1e4


class Pyramids(NamedTuple):
    """Per-point contact normal and friction pyramid, world frame. ``n_W``
    points from the surface toward the robot; ``t1_W``, ``t2_W`` are the
    pyramid's axes (unit, orthogonal to ``n_W`` and to each other)."""

    n_W: np.ndarray  # noqa: N815 (monogram notation)
    t1_W: np.ndarray  # noqa: N815
    t2_W: np.ndarray  # noqa: N815
    mu: np.ndarray


class LoadShare(NamedTuple):
    """The points ``points`` together push along their normals with ``share``
    times the vertical request: ``sum_i n_i . f_i = share * f_zP``."""

    points: tuple[int, ...]
    share: float


class WrenchStatus(IntEnum):
    """How the forces were obtained."""

    GROUND = 0
    """Every point a ground foot: today's ``feasible_allocation``."""
    EXACT = 1
    """The requested wrench, exactly."""
    REDUCED_HORIZONTAL = 2
    """The horizontal force scaled by ``s`` < 1 (D.9 generalised)."""
    NEAREST_WRENCH = 3
    """No horizontal fraction is producible: the nearest wrench (fault)."""


class WholeWrenchResult(NamedTuple):
    """``f_S`` (k, 3) GAF per point; ``fault`` for NEAREST_WRENCH (the forces
    do not produce the request); ``f_P``, ``N_C`` the total GAF and moment
    about the CoM produced; ``s`` the fraction of the horizontal request kept
    (1 unless REDUCED, 0 for NEAREST_WRENCH); ``kind`` today's
    ``AllocationKind`` on the GROUND path, else -1."""

    f_S: np.ndarray  # noqa: N815
    status: WrenchStatus
    fault: bool
    f_P: np.ndarray  # noqa: N815
    N_C: np.ndarray  # noqa: N815
    s: float
    kind: int


def pyramids_from_normals(n_W: np.ndarray, mu: float | np.ndarray) -> Pyramids:
    """Pyramids with axes ``t1`` along world x projected onto each point's
    plane (y where x is nearly normal) and ``t2 = n x t1``: world x and y for
    ground normals."""
    n = np.asarray(n_W, dtype=float).reshape(-1, 3)
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    axis = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    t1 = axis - np.sum(axis * n, axis=1, keepdims=True) * n
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    return Pyramids(n, t1, np.cross(n, t1), np.broadcast_to(np.asarray(mu, float), len(n)).copy())


def wrench_rows(p_WS: np.ndarray, p_WC: np.ndarray, length: float) -> np.ndarray:
    """(6, 3k): the total force and the moment about the CoM over ``length``
    of the stacked forces ``[f_1; ...; f_k]``."""
    d = (np.asarray(p_WS, float) - p_WC) / length
    k = len(d)
    A = np.zeros((6, 3 * k))
    A[:3] = np.tile(np.eye(3), k)
    x, y, z = d.T
    # (p_i - p_C) x f_i as [d]_x f_i.
    A[3, 1::3], A[3, 2::3] = -z, y
    A[4, 0::3], A[4, 2::3] = z, -x
    A[5, 0::3], A[5, 1::3] = -y, x
    return A


def _per_point(blocks: np.ndarray) -> np.ndarray:
    """(k, a, b) blocks -> the (k a, k b) block-diagonal matrix."""
    k, a, b = blocks.shape
    out = np.zeros((k, a, k, b))
    out[np.arange(k), :, np.arange(k), :] = blocks
    return out.reshape(k * a, k * b)


def face_rows(pyramids: Pyramids) -> np.ndarray:
    """(4k, 3k) D with ``D f >= 0`` exactly the pyramids: mu (-n.f) -+ t.f >= 0
    (which implies pushing, -n.f >= 0, when mu > 0; a push row is added where
    mu = 0)."""
    n, t1, t2, mu = pyramids
    faces = [-mu[:, None] * n + sign * t for t in (t1, t2) for sign in (-1.0, 1.0)]
    if np.any(mu <= 0.0):
        faces.append(-n)
    return _per_point(np.stack(faces, axis=1))


def edge_generators(pyramids: Pyramids) -> np.ndarray:
    """(3k, 4k) G with ``f = G lam``, lam >= 0, exactly the pyramids: the
    edges -(n + mu (+-t1 +-t2)) (GAFs point into the surface)."""
    n, t1, t2, mu = pyramids
    edges = [-(n + mu[:, None] * (a * t1 + b * t2)) for a in (1, -1) for b in (1, -1)]
    return _per_point(np.stack(edges, axis=2))


def nnls(E: np.ndarray, e: np.ndarray, stop: float = 0.0) -> np.ndarray:
    """``argmin |E x - e|`` over ``x >= 0``: the active-set method of Lawson and
    Hanson (Solving Least Squares Problems, 1974, ch. 23), which keeps the
    passive columns independent and terminates. It stops early once the
    residual is at most ``stop`` (a residual of zero is all a caller asks)."""
    m, n = E.shape
    x = np.zeros(n)
    passive = np.zeros(n, dtype=bool)
    tol = 10.0 * np.finfo(float).eps * max(m, n) * (np.abs(E).sum(axis=0).max() + 1.0)
    w = E.T @ e
    residual = np.linalg.norm(e)
    for _ in range(3 * n + 10):
        if residual <= stop:
            break
        candidates = np.where(passive, -np.inf, w)
        j = int(np.argmax(candidates))
        if candidates[j] <= tol:
            break
        passive[j] = True
        while True:
            z = np.zeros(n)
            z[passive] = np.linalg.lstsq(E[:, passive], e, rcond=None)[0]
            if np.all(z[passive] > tol):
                break
            # Step back to the first passive x that reaches zero and free it.
            bad = passive & (z <= tol)
            alpha = np.min(x[bad] / (x[bad] - z[bad]))
            x = x + alpha * (z - x)
            passive &= x > tol
            x[~passive] = 0.0
            if not passive.any():
                z = x
                break
        r = e - E @ z
        previous, residual = residual, float(np.linalg.norm(r))
        if residual >= previous:  # rounding cycles an index in and out: done
            break
        x, w = z, E.T @ r
    return x


def least_norm_in_pyramids(A: np.ndarray, b: np.ndarray, D: np.ndarray,
                           sqrt_v: np.ndarray) -> np.ndarray | None:
    """``argmin |f / sqrt_v|^2`` s.t. ``A f = b``, ``D f >= 0``, or None when
    infeasible (within _TOL of ``b``'s scale, ``b`` of order one).

    With ``y = f / sqrt_v`` this is a least-distance problem. The rows are
    eliminated (``y = y0 + Z z``, ``y0`` the rows' least-norm solution, ``Z``
    their null space, so ``|y|^2 = |y0|^2 + |z|^2``), leaving
    ``min |z|`` s.t. ``G z >= h``, solved through its dual NNLS (Lawson and
    Hanson, ch. 23). The NNLS's positive multipliers name the active faces;
    the forces are then the least-norm solution of the rows with those faces
    held at equality, exact to rounding."""
    Ay = A * sqrt_v
    Dy = D * sqrt_v
    U, sigma, Vt = np.linalg.svd(Ay)
    rank = int(np.sum(sigma > 1e-12 * sigma[0]))
    y0 = Vt[:rank].T @ ((U[:, :rank].T @ b) / sigma[:rank])
    if np.abs(Ay @ y0 - b).max() > _TOL:
        return None  # the rows alone cannot produce b (e.g. collinear points)
    g = Dy @ y0
    if g.min() >= -_TOL:
        return sqrt_v * y0  # no face active
    Z = Vt[rank:].T
    G = Dy @ Z
    E = np.vstack([G.T, -g])
    e = np.zeros(len(E))
    e[-1] = 1.0
    # A zero residual proves the faces and rows inconsistent: stop there.
    u = nnls(E, e, stop=1e-8)
    active = u > 0.0
    candidates = []
    if active.any():
        rows = np.vstack([Ay, Dy[active]])
        rhs = np.concatenate([b, np.zeros(int(active.sum()))])
        candidates.append(np.linalg.lstsq(rows, rhs, rcond=None)[0])
    r = E @ u - e
    if -r[-1] > 1e-12:
        candidates.append(y0 - Z @ (r[:-1] / r[-1]))
    for y in candidates:
        if (Dy @ y).min() >= -_TOL and np.abs(Ay @ y - b).max() <= _TOL:
            return sqrt_v * y
    return None


def _nearest_wrench(A: np.ndarray, b: np.ndarray, B: np.ndarray, c: np.ndarray,
                    G: np.ndarray) -> np.ndarray:
    """Forces in the pyramids (``f = G lam``, lam >= 0) whose wrench ``A f`` is
    nearest ``b`` in the Euclidean norm of the (scaled) rows, with the share
    rows ``B f = c`` held: an NNLS with the share rows weighted, then made
    exact on its active set where that keeps lam >= 0."""
    M, S = A @ G, B @ G
    lam = nnls(np.vstack([M, _SHARE_WEIGHT * S]), np.concatenate([b, _SHARE_WEIGHT * c]))
    if len(c):
        P = lam > 0.0
        _, sigma, Vt = np.linalg.svd(S[:, P])
        rank = int(np.sum(sigma > 1e-12 * (sigma[0] if len(sigma) else 1.0)))
        x_p = np.linalg.lstsq(S[:, P], c, rcond=None)[0]
        N = Vt[rank:].T
        xi = np.linalg.lstsq(M[:, P] @ N, b - M[:, P] @ x_p, rcond=None)[0]
        exact = x_p + N @ xi
        if exact.min() >= -_TOL:
            lam[P] = np.maximum(exact, 0.0)
    return G @ lam


def _largest_fraction(M: np.ndarray, b0: np.ndarray, bh: np.ndarray
                      ) -> tuple[float, np.ndarray] | None:
    """The largest ``s`` in [0, 1] with ``b0 + s bh = M lam`` for some lam >= 0,
    and that lam; None when there is none (within _TOL).

    ``d(s)``, the distance of ``b0 + s bh`` from the cone of M's columns, is
    convex, so the feasible fractions are an interval [s_lo, s_hi] (not always
    containing 0: a wall alone needs a horizontal push). Newton's step from the
    right, ``s - d / d'`` with ``d' = r . bh / d`` (r: the NNLS residual), is
    the root of a tangent below d, so it never passes s_hi, and it lands on
    s_hi once on the last face (d is linear there); a root below 0 or a slope
    that is not positive proves the interval empty."""
    def distance(s: float) -> tuple[float, np.ndarray, np.ndarray]:
        target = b0 + s * bh
        lam = nnls(M, target)
        r = target - M @ lam
        return float(np.linalg.norm(r)), r, lam

    s = 1.0
    for _ in range(_NEWTON_STEPS):
        d, r, lam = distance(s)
        if d <= _TOL:
            return s, lam
        slope = float(r @ bh) / d
        if not slope > 0.0 or s - d / slope < 0.0:
            return None
        s -= d / slope
    return None  # not settled: reported as not producible (the fault)


def whole_wrench_allocation(
    p_WS: np.ndarray,
    pyramids: Pyramids,
    p_WC: np.ndarray,
    f_P: np.ndarray,
    N_C: np.ndarray,
    weights: np.ndarray | None = None,
    *,
    fixed: Mapping[int, np.ndarray] | None = None,
    shares: Sequence[LoadShare] = (),
) -> WholeWrenchResult:
    """The module's problem for points ``p_WS`` (k, 3), the CoM ``p_WC``, the
    desired GAF ``f_P`` and ground-applied moment about the CoM ``N_C``
    (``sum_i (p_i - p_C) x f_i``), positive ``weights`` (None: ones).
    ``fixed``: point -> its given force (P5, not checked), the rest produce
    what is left; a fixed member of a load share counts with its force."""
    p = np.asarray(p_WS, dtype=float).reshape(-1, 3)
    p_C = np.asarray(p_WC, dtype=float).reshape(3)
    f_P = np.asarray(f_P, dtype=float).reshape(3)
    N_C = np.asarray(N_C, dtype=float).reshape(3)
    k = len(p)
    w = np.ones(k) if weights is None else np.asarray(weights, dtype=float).reshape(k)
    if not np.all(w > 0.0):
        raise ValueError("weights must be positive")
    fixed = {int(i): np.asarray(f, dtype=float).reshape(3) for i, f in (fixed or {}).items()}
    free = [i for i in range(k) if i not in fixed]
    length = float(np.sqrt(np.mean(np.sum((p - p_C) ** 2, axis=1)))) or 1.0
    scale = max(float(np.linalg.norm(f_P)), float(np.linalg.norm(N_C)) / length) or 1.0
    A_all = wrench_rows(p, p_C, length)
    f_fixed = np.zeros(3 * k)
    for i, f in fixed.items():
        f_fixed[3 * i:3 * i + 3] = f
    cols = (3 * np.asarray(free, dtype=int)[:, None] + np.arange(3)).reshape(-1)
    A = A_all[:, cols]
    # Share rows on the free points; a fixed member's normal force counts as given.
    B = np.zeros((len(shares), 3 * k))
    c = np.zeros(len(shares))
    for r, share in enumerate(shares):
        for i in share.points:
            B[r, 3 * i:3 * i + 3] = pyramids.n_W[i]
        c[r] = (share.share * f_P[2] - B[r] @ f_fixed) / scale
    B = B[:, cols]
    given = A_all @ f_fixed / scale
    b_vertical = np.concatenate([[0.0, 0.0, f_P[2]], N_C / length]) / scale - given
    b_horizontal = np.concatenate([f_P[:2], np.zeros(4)]) / scale
    sub = Pyramids(*(np.asarray(a, dtype=float)[free] for a in pyramids))
    D = face_rows(sub)
    rows = np.vstack([A, B])
    sqrt_v = np.repeat(1.0 / np.sqrt(w[free]), 3)

    def solve(s: float) -> np.ndarray | None:
        return least_norm_in_pyramids(rows, np.concatenate([b_vertical + s * b_horizontal, c]),
                                      D, sqrt_v)

    status, s = WrenchStatus.EXACT, 1.0
    if not free:  # every force given: the request is met or not
        f_free = np.zeros(0)
        if np.abs(b_vertical + b_horizontal).max() > _TOL or np.abs(c).max(initial=0.0) > _TOL:
            status, s = WrenchStatus.NEAREST_WRENCH, 0.0
    elif (f_free := solve(1.0)) is None:
        G = edge_generators(sub)
        reduced = _largest_fraction(rows @ G, np.concatenate([b_vertical, c]),
                                    np.concatenate([b_horizontal, np.zeros(len(c))]))
        if reduced is None:
            status, s = WrenchStatus.NEAREST_WRENCH, 0.0
            f_free = _nearest_wrench(A, b_vertical, B, c, G)
            # The least-norm forces for that wrench, where they can be found.
            f_least = least_norm_in_pyramids(rows, np.concatenate([A @ f_free, c]), D, sqrt_v)
            f_free = f_free if f_least is None else f_least
        else:
            s, lam = reduced
            status = WrenchStatus.EXACT if s == 1.0 else WrenchStatus.REDUCED_HORIZONTAL
            f_free = solve(s)
            if f_free is None:  # on the boundary, within rounding: the NNLS's forces
                f_free = G @ lam
    f = f_fixed.copy()
    f[cols] = scale * f_free
    produced = A_all @ f
    return WholeWrenchResult(f.reshape(k, 3), status, status is WrenchStatus.NEAREST_WRENCH,
                             produced[:3], produced[3:] * length, s, -1)


def is_ground_set(pyramids: Pyramids) -> bool:
    """Every point a foot on the ground: normal +z, pyramid axes along world x
    and y (either order or sign), one mu; the heights do not matter, as today's
    law sees only the points' horizontal positions."""
    n, t1, t2, mu = (np.asarray(a, dtype=float) for a in pyramids)
    if not (np.all(n == (0.0, 0.0, 1.0)) and np.all(mu == mu[0])):
        return False
    a1, a2 = np.abs(t1), np.abs(t2)
    x, y = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)
    return bool(np.all(((a1 == x).all(axis=1) & (a2 == y).all(axis=1))
                       | ((a1 == y).all(axis=1) & (a2 == x).all(axis=1))))


def allocate_whole_wrench(
    p_WS: np.ndarray,
    pyramids: Pyramids,
    p_WC: np.ndarray,
    f_P: np.ndarray,
    r_P: np.ndarray,
    moment: np.ndarray | None = None,
    weights: np.ndarray | None = None,
    *,
    fixed: Mapping[int, np.ndarray] | None = None,
    shares: Sequence[LoadShare] = (),
) -> WholeWrenchResult:
    """The allocator's request (the CoP stage's ``f_P`` at ``r_P`` = [x, y,
    z_ground], plus the couple ``moment``, as ``allocate``) over any points.
    A ground-foot set without load shares takes today's
    ``feasible_allocation`` with exactly ``allocate``'s arguments; any other
    set the whole wrench, ``N_C = (r_P - p_C) x f_P + moment``."""
    p = np.asarray(p_WS, dtype=float).reshape(-1, 3)
    if not shares and is_ground_set(pyramids):
        mu = float(np.asarray(pyramids.mu, dtype=float)[0])
        result = feasible_allocation(p[:, :2], f_P, r_P[:2], mu, weights, fixed=fixed,
                                     moment=moment)
        N_C = np.cross(p - np.asarray(p_WC, dtype=float), result.f_S).sum(axis=0)
        return WholeWrenchResult(result.f_S, WrenchStatus.GROUND, False, result.f_P, N_C, 1.0,
                                 int(result.kind))
    r = np.asarray(r_P, dtype=float).reshape(3)
    N_C = np.cross(r - np.asarray(p_WC, dtype=float), np.asarray(f_P, dtype=float))
    if moment is not None:
        N_C = N_C + np.asarray(moment, dtype=float).reshape(3)
    return whole_wrench_allocation(p, pyramids, p_WC, f_P, N_C, weights, fixed=fixed,
                                   shares=shares)
