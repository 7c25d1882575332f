"""The whole wrench over any contact points: P5 for points with any normal.

    minimise    sum_i w_i ((n_i . f_i)^2 + c_i |f_i - (n_i . f_i) n_i|^2)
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

import math
from collections.abc import Mapping, Sequence
from enum import IntEnum
from typing import NamedTuple

import numpy as np

from systems.allocation.feasible import feasible_allocation
from systems.allocation.wrench.least_distance import TOL, Cone, LeastDistance, nearest_wrench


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
    active_faces: np.ndarray | None = None
    """(k, faces per point) the pyramid faces held at equality (None on the
    GROUND path): pass it back as ``active_faces`` to start from them."""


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
    A[0, 0::3] = A[1, 1::3] = A[2, 2::3] = 1.0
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


# Face i of a pyramid is -mu n + _SIGNS[i] t_(_AXES[i]): t1 -+, then t2 -+.
_SIGNS = np.array([-1.0, 1.0, -1.0, 1.0])[None, :, None]
# Edge j is -(n + mu (a_j t1 + b_j t2)), (a, b) = (1, 1), (1, -1), (-1, 1), (-1, -1).
_EDGE_A = np.array([1.0, 1.0, -1.0, -1.0])[None, None, :]
_EDGE_B = np.array([1.0, -1.0, 1.0, -1.0])[None, None, :]


def face_rows(pyramids: Pyramids) -> np.ndarray:
    """(4k, 3k) D with ``D f >= 0`` exactly the pyramids: mu (-n.f) -+ t.f >= 0
    (which implies pushing, -n.f >= 0, when mu > 0; a push row is added where
    mu = 0)."""
    n, t1, t2, mu = pyramids
    axes = np.stack([t1, t1, t2, t2], axis=1)
    faces = -mu[:, None, None] * n[:, None, :] + _SIGNS * axes
    if np.any(mu <= 0.0):
        faces = np.concatenate([faces, -n[:, None, :]], axis=1)
    return _per_point(faces)


def edge_generators(pyramids: Pyramids) -> np.ndarray:
    """(3k, 4k) G with ``f = G lam``, lam >= 0, exactly the pyramids: the
    edges -(n + mu (+-t1 +-t2)) (GAFs point into the surface)."""
    n, t1, t2, mu = pyramids
    m = mu[:, None, None]
    edges = -(n[:, :, None] + m * (_EDGE_A * t1[:, :, None] + _EDGE_B * t2[:, :, None]))
    return _per_point(edges)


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
    active_faces: np.ndarray | None = None,
    tangential_weights: np.ndarray | None = None,
) -> WholeWrenchResult:
    """The module's problem for points ``p_WS`` (k, 3), the CoM ``p_WC``, the
    desired GAF ``f_P`` and ground-applied moment about the CoM ``N_C``
    (``sum_i (p_i - p_C) x f_i``), positive ``weights`` (None: ones).
    ``tangential_weights`` (k, positive; None: ones, ``c_i`` above) multiply a
    point's weight on its force across its normal: large on a hand, they keep
    the moment rows from being met by a hand and the feet pushing against
    each other (docs/allocation.md, "Load shares").
    ``fixed``: point -> its given force (P5, not checked), the rest produce
    what is left; a fixed member of a load share counts with its force.
    ``active_faces``: a previous result's, to start from its active faces (a
    control loop's last tick); the forces do not depend on it."""
    p = np.asarray(p_WS, dtype=float).reshape(-1, 3)
    p_C = np.asarray(p_WC, dtype=float).reshape(3)
    f_P = np.asarray(f_P, dtype=float).reshape(3)
    N_C = np.asarray(N_C, dtype=float).reshape(3)
    k = len(p)
    w = np.ones(k) if weights is None else np.asarray(weights, dtype=float).reshape(k)
    if not (w > 0.0).all():
        raise ValueError("weights must be positive")
    c_t = None if tangential_weights is None else \
        np.asarray(tangential_weights, dtype=float).reshape(k)
    if c_t is not None and not (c_t > 0.0).all():
        raise ValueError("tangential weights must be positive")
    fixed = {int(i): np.asarray(f, dtype=float).reshape(3) for i, f in (fixed or {}).items()}
    free = [i for i in range(k) if i not in fixed]
    d = p - p_C
    length = math.sqrt(float((d * d).sum()) / k) or 1.0
    scale = max(math.sqrt(f_P @ f_P), math.sqrt(N_C @ N_C) / length) or 1.0
    A_all = wrench_rows(p, p_C, length)
    f_fixed = np.zeros(3 * k)
    for i, f in fixed.items():
        f_fixed[3 * i:3 * i + 3] = f
    cols = (3 * np.asarray(free, dtype=int)[:, None] + np.arange(3)).reshape(-1)
    A = A_all[:, cols] if fixed else A_all
    # Share rows on the free points; a fixed member's normal force counts as given.
    B = np.zeros((len(shares), 3 * k))
    c = np.zeros(len(shares))
    for r, share in enumerate(shares):
        for i in share.points:
            B[r, 3 * i:3 * i + 3] = pyramids.n_W[i]
        c[r] = (share.share * f_P[2] - B[r] @ f_fixed) / scale
    B = B[:, cols]
    b_vertical = np.array([0.0, 0.0, f_P[2], *(N_C / length)]) / scale
    if fixed:
        b_vertical -= A_all @ f_fixed / scale
    b_horizontal = np.array([f_P[0], f_P[1], 0.0, 0.0, 0.0, 0.0]) / scale
    sub = Pyramids(*(np.asarray(a, dtype=float) for a in pyramids))
    if fixed:
        sub = Pyramids(*(a[free] for a in sub))
    D = face_rows(sub)
    faces = len(D) // max(len(free), 1)  # per point: 4, or 5 with a push row
    rows = np.vstack([A, B]) if len(c) else A
    start = None
    if active_faces is not None and np.shape(active_faces) == (k, faces):
        start = np.asarray(active_faces, dtype=bool)[free].reshape(-1)
    b_exact = np.concatenate([b_vertical + b_horizontal, c])
    bh = np.concatenate([b_horizontal, np.zeros(len(c))])
    b0 = np.concatenate([b_vertical, c])
    cone: Cone | None = None

    def infeasible() -> bool:
        """Whether the edges cannot produce the request (the Newton search's
        first step, kept): a long least-distance NNLS is most often one
        proving infeasibility, which the few wrench rows settle sooner."""
        nonlocal cone
        cone = Cone(rows @ edge_generators(sub), b0, bh)
        return cone.distance(1.0)[0] > TOL

    status, s = WrenchStatus.EXACT, 1.0
    ldp = None
    if not free:  # every force given: the request is met or not
        f_free = np.zeros(0)
        if np.abs(b_vertical + b_horizontal).max() > TOL or np.abs(c).max(initial=0.0) > TOL:
            status, s = WrenchStatus.NEAREST_WRENCH, 0.0
    elif (f_free := (ldp := _least_distance(rows, D, w[free], sub, c_t, free)
                     ).solve(b_exact, start, infeasible)) is None:
        G = edge_generators(sub)
        if cone is None:
            cone = Cone(rows @ G, b0, bh)
        reduced = cone.largest_fraction()
        if reduced is None:
            status, s = WrenchStatus.NEAREST_WRENCH, 0.0
            f_free = nearest_wrench(A, b_vertical, B, c, G)
            # The least-norm forces for that wrench, where they can be found.
            f_least = ldp.solve(np.concatenate([A @ f_free, c]), start, svd=True)
            f_free = f_free if f_least is None else f_least
        else:
            s, lam = reduced
            status = WrenchStatus.EXACT if s == 1.0 else WrenchStatus.REDUCED_HORIZONTAL
            f_free = ldp.solve(np.concatenate([b_vertical + s * b_horizontal, c]), start)
            if f_free is None:  # on the boundary, within rounding: the NNLS's forces
                f_free = G @ lam
    f = f_fixed.copy()
    f[cols] = scale * f_free
    produced = A_all @ f
    active = np.zeros((k, faces), dtype=bool)
    if ldp is not None:
        active[free] = ldp.active.reshape(len(free), faces)
    return WholeWrenchResult(f.reshape(k, 3), status, status is WrenchStatus.NEAREST_WRENCH,
                             produced[:3], produced[3:] * length, s, -1, active)


class _Rotated(LeastDistance):
    """``LeastDistance`` in each point's (n, t1, t2) coordinates ``g``, ``f =
    Q g``: there the weight on the tangential components is diagonal."""

    def __init__(self, A: np.ndarray, D: np.ndarray, sqrt_v: np.ndarray, Q: np.ndarray):
        super().__init__(A @ Q, D @ Q, sqrt_v)
        self.Q = Q

    def solve(self, b, start=None, give_up=None, patience=8, svd=False):  # noqa: D102
        g = super().solve(b, start, give_up, patience, svd)
        return None if g is None else self.Q @ g


def _least_distance(rows: np.ndarray, D: np.ndarray, w: np.ndarray, sub: Pyramids,
                    c_t: np.ndarray | None, free: list[int]) -> LeastDistance:
    """The least-distance problem of the free points' weights: world axes as
    before where no tangential weight differs from one, else rotated."""
    sqrt_v = np.repeat(1.0 / np.sqrt(w), 3)
    if c_t is None or np.all(c_t[free] == 1.0):
        return LeastDistance(rows, D, sqrt_v)
    Q = _per_point(np.stack([sub.n_W, sub.t1_W, sub.t2_W], axis=2))
    scale = np.stack([np.ones(len(free)), c_t[free], c_t[free]], axis=1).reshape(-1)
    return _Rotated(rows, D, sqrt_v / np.sqrt(scale), Q)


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
