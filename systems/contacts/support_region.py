"""The static-equilibrium support region of contacts with any normals and
friction (Bretl and Lall, "Testing static equilibrium for legged robots",
IEEE Transactions on Robotics 24(4), 2008).

The CoM ground positions c = (x, y) at which push-only forces inside the
contacts' friction pyramids hold the robot still against gravity alone:

    sum_i f_i = (0, 0, -m g)                           (the weight; GAFs)
    sum_i (p_i - c) x f_i = 0                          (moment about the CoM)
    f_i = G_i lam_i,  lam_i >= 0                       (the pyramid's 4 edges)
    sum_{i in S} n_i . f_i = -s_S m g   (or <=: at least that share)

The CoM's height drops out (the weight is vertical), so the region is a prism
over a convex polygon: the projection onto (x, y) of a polyhedron in (c, lam).
It is found by iterative projection: an LP maximising a . c gives a vertex
and a supporting line; the vertices so far span an inner polygon, their lines
bound an outer one, and each step probes the inner edge with the most outer
area beyond it, along its outward normal, until the area between them is
under ``tolerance``. The problem is homogeneous in the weight, so the region
does not depend on m or g (they scale the forces only); with every point at
one height and normal +z it is the convex hull of the points, whatever the mu.

The LPs go through Drake's MathematicalProgram and CLP (an exact simplex, so
a vertex is a basic solution, exact to rounding); the program is built once
and only its cost changes. For a contact set, not per control tick.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from pydrake.solvers import ClpSolver, MathematicalProgram, SolutionResult

from systems.allocation.wrench.whole_wrench import LoadShare, Pyramids, edge_generators, wrench_rows

# An LP optimum less than this beyond an inner edge (m) closes the edge: it is
# on the region's boundary. CLP's vertices are exact to about 1e-12 m here.
EDGE_TOL = 1e-9
# The first directions probed: three, 120 deg apart, positively spanning the plane.
_FIRST_DIRECTIONS = 3
_SOLVER = ClpSolver()


class _EquilibriumLP:
    """max a . c over the equilibrium constraints, for one contact set and
    many directions a: the program is built once, its cost updated."""

    def __init__(self, p: np.ndarray, pyramids: Pyramids, shares: Sequence[LoadShare],
                 min_shares: Sequence[LoadShare], bound: float) -> None:
        self.origin = p[:, :2].mean(axis=0)
        G = edge_generators(pyramids)  # (3k, 4k): f = G lam
        # Forces in units of the weight, the moment about the points' centroid.
        centre = np.append(self.origin, p[:, 2].mean())
        W = wrench_rows(p, centre, 1.0) @ G  # (6, 4k)
        k4 = G.shape[1]
        prog = MathematicalProgram()
        lam = prog.NewContinuousVariables(k4, "lam")
        d = prog.NewContinuousVariables(2, "d")  # c - origin
        # sum (p_i - o) x f_i = (c - o) x (0, 0, -1) = (-d_y, d_x, 0).
        A = np.zeros((6, k4 + 2))
        A[:, :k4] = W
        A[3, k4 + 1] = 1.0
        A[4, k4] = -1.0
        prog.AddLinearEqualityConstraint(A, np.array([0.0, 0.0, -1.0, 0.0, 0.0, 0.0]),
                                         np.concatenate([lam, d]))
        for group, exact in ((shares, True), (min_shares, False)):
            for share in group:
                row = np.zeros(3 * len(p))
                for i in share.points:
                    row[3 * i:3 * i + 3] = pyramids.n_W[i]
                # n . f is negative when pushing: -share, or at most -share.
                lo = -share.share if exact else -math.inf
                prog.AddLinearConstraint((row @ G)[None, :], [lo], [-share.share], lam)
        prog.AddBoundingBoxConstraint(0.0, math.inf, lam)
        prog.AddBoundingBoxConstraint(-bound, bound, d)
        self.cost = prog.AddLinearCost(np.zeros(2), 0.0, d)
        self.prog, self.d = prog, d
        self.solves = 0

    def support(self, a: np.ndarray) -> np.ndarray | None:
        """The c maximising a . c, or None when no c balances."""
        self.cost.evaluator().UpdateCoefficients(-a, 0.0)
        self.solves += 1
        result = _SOLVER.Solve(self.prog)
        if result.get_solution_result() == SolutionResult.kInfeasibleConstraints:
            return None
        if not result.is_success():
            raise RuntimeError(f"the support-region LP failed: {result.get_solution_result()}")
        return self.origin + result.GetSolution(self.d)


def _cross(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


class _Vertex:
    """An inner vertex, the first and last directions it maximised (ccw), and
    whether the edge to the next vertex is on the region's boundary."""

    __slots__ = ("p", "first", "last", "closed")

    def __init__(self, p: np.ndarray, a: np.ndarray) -> None:
        self.p, self.first, self.last, self.closed = p, a, a, False


def _gap(v: _Vertex, w: _Vertex) -> float:
    """The outer area beyond the inner edge v -> w: the triangle between the
    edge and the supporting lines through v (direction ``v.last``) and w
    (``w.first``); inf when those lines do not meet beyond it (the directions
    half a turn or more apart)."""
    if v.closed:
        return 0.0
    a, b = v.last, w.first
    det = _cross(a, b)
    if det <= 1e-12:
        return math.inf
    h_a, h_b = float(a @ v.p), float(b @ w.p)
    apex = np.array([h_a * b[1] - h_b * a[1], h_b * a[0] - h_a * b[0]]) / det
    return max(0.0, -0.5 * _cross(w.p - v.p, apex - v.p))


def _outward(v: np.ndarray, w: np.ndarray) -> np.ndarray:
    """The outward unit normal of the ccw edge v -> w (its right side)."""
    e = w - v
    return np.array([e[1], -e[0]]) / math.hypot(e[0], e[1])


def _without_collinear(points: list[np.ndarray]) -> list[np.ndarray]:
    """Drop vertices within EDGE_TOL of the line through their neighbours."""
    out = list(points)
    changed = True
    while changed and len(out) >= 3:
        changed = False
        for j in range(len(out)):
            u, v, w = out[j - 1], out[j], out[(j + 1) % len(out)]
            if abs(_cross(w - u, v - u)) <= EDGE_TOL * math.hypot(*(w - u)):
                del out[j]
                changed = True
                break
    return out


def static_support_region(
    points: np.ndarray,
    normals: np.ndarray,
    t1: np.ndarray,
    t2: np.ndarray,
    mu: float | np.ndarray,
    mass: float,
    gravity: float = 9.81,
    *,
    shares: Sequence[LoadShare] = (),
    min_shares: Sequence[LoadShare] = (),
    tolerance: float = 1e-6,
    bound: float = 10.0,
    max_lps: int = 200,
) -> tuple[np.ndarray, float]:
    """The support region of contact points ``points`` (k, 3) with normals
    ``normals`` (k, 3, from the surface toward the robot), pyramid axes
    ``t1``, ``t2`` (k, 3, unit, orthogonal to the normal and each other;
    ``whole_wrench.pyramids_from_normals`` makes them) and friction ``mu``
    (scalar or (k,)), for a robot of ``mass`` [kg] under ``gravity`` [m/s^2]
    along -z. ``shares``: the points of each carry exactly ``share`` of the
    weight along their normals (``LoadShare``, as the whole-wrench law);
    ``min_shares``: at least that.

    Returns the region's vertices (N, 2), counter-clockwise (N = 1 a point,
    2 a segment, 0 when no CoM position balances), and the area [m^2] still
    between the inner and outer approximations (under ``tolerance`` unless
    ``max_lps`` LPs were spent first; 0 once every edge is proven). Where
    forces squeezing between contacts can hold any moment the region is
    unbounded: it is cut to ``bound`` [m] about the points' centroid."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    k = len(p)
    n, a1, a2 = (np.asarray(x, dtype=float).reshape(k, 3) for x in (normals, t1, t2))
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    mu = np.broadcast_to(np.asarray(mu, dtype=float), k).copy()
    frame = np.stack([n, a1, a2], axis=1)  # (k, 3, 3): rows n, t1, t2
    if not np.allclose(frame @ frame.transpose(0, 2, 1), np.eye(3), atol=1e-9):
        raise ValueError("each point's normal, t1 and t2 must be orthonormal")
    if not (k > 0 and mass > 0.0 and gravity > 0.0 and (mu >= 0.0).all()):
        raise ValueError("a region needs points, a positive weight and mu >= 0")
    # The weight only scales the forces (the LP is posed per unit weight).
    lp = _EquilibriumLP(p, Pyramids(n, a1, a2, mu), shares, min_shares, bound)
    ring: list[_Vertex] = []
    for j in range(_FIRST_DIRECTIONS):
        angle = 2.0 * math.pi * j / _FIRST_DIRECTIONS
        a = np.array([math.cos(angle), math.sin(angle)])
        c = lp.support(a)
        if c is None:
            return np.zeros((0, 2)), 0.0
        if ring and np.linalg.norm(c - ring[-1].p) <= EDGE_TOL:
            ring[-1].last = a
        else:
            ring.append(_Vertex(c, a))
    if len(ring) > 1 and np.linalg.norm(ring[0].p - ring[-1].p) <= EDGE_TOL:
        ring[0].first = ring.pop().first
    if len(ring) == 1:  # three directions positively spanning the plane meet at one point
        return ring[0].p[None, :], 0.0
    # gaps[j]: the outer area beyond the edge from ring[j]; only a probed edge's change.
    gaps = [_gap(v, ring[(j + 1) % len(ring)]) for j, v in enumerate(ring)]
    while (total := sum(gaps)) > tolerance and lp.solves < max_lps:
        j = max(range(len(gaps)), key=gaps.__getitem__)
        v, w = ring[j], ring[(j + 1) % len(ring)]
        a = _outward(v.p, w.p)
        c = lp.support(a)
        if c is None:  # rounding on a region that is all but empty
            break
        if float(a @ (c - v.p)) <= EDGE_TOL:
            v.closed = True
            gaps[j] = 0.0
        else:
            u = _Vertex(c, a)
            ring.insert(j + 1, u)
            gaps[j:j + 1] = [_gap(v, u), _gap(u, w)]
    vertices = _without_collinear([v.p for v in ring])
    return np.array(vertices), float(total)
