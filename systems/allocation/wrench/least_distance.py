"""The solvers behind systems/allocation/wrench/whole_wrench.py, numpy only: the
active-set NNLS of Lawson and Hanson on a Gram matrix, the least-distance
problem over the friction pyramids (rows eliminated once per call, so every
right-hand side reuses the factorisation), the largest producible fraction
of the horizontal request (D.9 generalised) and the nearest wrench.

The matrices are small (tens of rows and columns), so numpy's per-call
overhead, not the arithmetic, sets the cost: each step here uses as few
numpy calls as it can, and solves the passive set's normal equations (one
``solve``) instead of a fresh least-squares factorisation (``lstsq``, an SVD).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

# Constraint violations and wrench residuals allowed, relative to the request's
# scale (the problem is solved on the request divided by it).
TOL = 1e-11
# Newton steps of the D.9 generalisation (a few suffice: each passes a face).
_NEWTON_STEPS = 40
# Weight of the load-share rows in the nearest-wrench NNLS before they are made
# exact on its active set.
_SHARE_WEIGHT = 1e4
_EPS = float(np.finfo(float).eps)


def nnls(E: np.ndarray, e: np.ndarray, stop: float = 0.0, *, H: np.ndarray | None = None,
         start: np.ndarray | None = None, x: np.ndarray | None = None,
         max_steps: int | None = None, svd: bool = False) -> tuple[np.ndarray, bool]:
    """``argmin |E x - e|`` over ``x >= 0``, and whether it finished: the
    active-set method of Lawson and Hanson (Solving Least Squares Problems,
    1974, ch. 23), which keeps the passive columns independent and terminates.
    It stops early once the residual is at most ``stop`` (a residual of zero
    is all a caller asks).

    ``H``: ``E.T @ E`` when the caller reuses it. ``start``: a guess of the
    passive set (a previous solution's), taken when its least-squares solution
    is positive, else ignored. ``x``: a state returned unfinished, resumed
    exactly. ``max_steps``: return unfinished after that many passive steps.
    ``svd``: solve each passive set by ``lstsq`` (badly scaled columns, whose
    normal equations would square their condition)."""
    m, n = E.shape
    H = E.T @ E if H is None else H
    q = E.T @ e
    tol = 10.0 * _EPS * max(m, n) * (float(np.abs(E).sum(axis=0).max()) + 1.0)

    def passive_solve(passive: np.ndarray) -> np.ndarray:
        idx = np.flatnonzero(passive)
        z = np.zeros(n)
        if not svd:
            try:
                z[idx] = np.linalg.solve(H[idx[:, None], idx], q[idx])
                return z
            except np.linalg.LinAlgError:  # dependent columns by rounding: the SVD's
                pass
        z[idx] = np.linalg.lstsq(E[:, idx], e, rcond=None)[0]
        return z

    if x is None:
        x = np.zeros(n)
        r = e
        if start is not None and start.any():
            z = passive_solve(start)
            if (z[start] > tol).all():
                x, r = z, e - E @ z
    else:
        r = e - E @ x
    passive = x > 0.0
    w = E.T @ r
    residual = math.sqrt(r @ r)
    steps = 0
    for _ in range(3 * n + 10):
        if residual <= stop:
            break
        if max_steps is not None and steps >= max_steps:
            return x, False
        steps += 1
        candidates = np.where(passive, -np.inf, w)
        j = int(candidates.argmax())
        if candidates[j] <= tol:
            break
        passive[j] = True
        while True:
            z = passive_solve(passive)
            if (z[passive] > tol).all():
                break
            # Step back to the first passive x that reaches zero and free it.
            bad = passive & (z <= tol)
            alpha = (x[bad] / (x[bad] - z[bad])).min()
            x = x + alpha * (z - x)
            passive &= x > tol
            x[~passive] = 0.0
            if not passive.any():
                z = x
                break
        r = e - E @ z
        previous, residual = residual, math.sqrt(r @ r)
        if residual >= previous:  # rounding cycles an index in and out: done
            break
        x, w = z, E.T @ r
    return x, True


class LeastDistance:
    """``argmin |f / sqrt_v|^2`` s.t. ``A f = b``, ``D f >= 0`` for one ``A``,
    ``D`` and many ``b`` (of order one; None when infeasible within TOL).

    With ``y = f / sqrt_v`` this is a least-distance problem. The rows are
    eliminated once (``y = y0 + Z z``, ``y0`` the rows' least-norm solution,
    ``Z`` their null space, so ``|y|^2 = |y0|^2 + |z|^2``), leaving
    ``min |z|`` s.t. ``G z >= h``, solved through its dual NNLS (Lawson and
    Hanson, ch. 23). The NNLS's positive multipliers name the active faces;
    the forces are then the least-norm solution of the rows with those faces
    held at equality, exact to rounding."""

    def __init__(self, A: np.ndarray, D: np.ndarray, sqrt_v: np.ndarray) -> None:
        self.sqrt_v = sqrt_v
        self.Ay = A * sqrt_v
        self.Dy = D * sqrt_v
        U, sigma, Vt = np.linalg.svd(self.Ay)
        rank = int((sigma > 1e-12 * sigma[0]).sum())
        # Rows of full rank produce any b: y0's residual needs no check then.
        self.deficient = rank < len(self.Ay)
        # y0 = pinv(Ay) b, one product per right-hand side.
        self.pinv = (Vt[:rank].T / sigma[:rank]) @ U[:, :rank].T
        self.Z = Vt[rank:].T
        self.G = self.Dy @ self.Z
        # E = [G.T; -g] with the last row filled per b; its Gram is G G^T + g g^T.
        self.E = np.vstack([self.G.T, np.zeros(len(self.Dy))])
        self.GG = self.G @ self.G.T
        self.e = np.zeros(len(self.E))
        self.e[-1] = 1.0
        self.active = np.zeros(len(self.Dy), dtype=bool)

    def solve(self, b: np.ndarray, start: np.ndarray | None = None,
              give_up: Callable[[], bool] | None = None, patience: int = 8,
              svd: bool = False) -> np.ndarray | None:
        """The forces for ``b``, or None. ``start``: a guess of the active
        faces. ``give_up``: asked once the NNLS has taken ``patience`` steps
        without finishing; True abandons ``b`` as infeasible (an infeasible
        ``b`` takes about as many steps as ``z`` has coordinates). ``svd``:
        every solve by ``lstsq``, for a ``b`` on the boundary of the producible
        wrenches, where the forces within TOL of the faces spread widest."""
        Ay, Dy = self.Ay, self.Dy
        self.active = np.zeros(len(Dy), dtype=bool)
        y0 = self.pinv @ b
        if self.deficient and np.abs(Ay @ y0 - b).max() > TOL:
            return None  # the rows alone cannot produce b (e.g. collinear points)
        g = Dy @ y0
        if g.min() >= -TOL:
            return self.sqrt_v * y0  # no face active
        E = self.E
        E[-1] = -g
        H = self.GG + np.outer(g, g)
        # A zero residual proves the faces and rows inconsistent: stop there.
        u, done = nnls(E, self.e, 1e-8, H=H, start=start,
                       max_steps=None if give_up is None else patience, svd=svd)
        if not done:
            if give_up():
                return None
            u, _ = nnls(E, self.e, 1e-8, H=H, x=u)
        active = u > 0.0
        if active.any():
            rows = np.vstack([Ay, Dy[active]])
            rhs = np.concatenate([b, np.zeros(int(active.sum()))])
            # The rows' least-norm solution through their normal equations (full
            # row rank as a rule); the SVD's where that fails the checks below.
            y = None
            if not svd:
                try:
                    y = rows.T @ np.linalg.solve(rows @ rows.T, rhs)
                except np.linalg.LinAlgError:
                    pass
            if y is not None and self._inside(y, b):
                self.active = active
                return self.sqrt_v * y
            y = np.linalg.lstsq(rows, rhs, rcond=None)[0]
            if self._inside(y, b):
                self.active = active
                return self.sqrt_v * y
        r = E @ u - self.e
        if -r[-1] > 1e-12:
            y = y0 - self.Z @ (r[:-1] / r[-1])
            if self._inside(y, b):
                self.active = active
                return self.sqrt_v * y
        return None

    def _inside(self, y: np.ndarray, b: np.ndarray) -> bool:
        return bool((self.Dy @ y).min() >= -TOL and np.abs(self.Ay @ y - b).max() <= TOL)


class Cone:
    """The distance of ``b0 + s bh`` from the cone of ``M``'s columns (the
    edges' wrenches), each an NNLS on one Gram matrix, started from the last
    distance's passive set (a Newton step rarely changes more than a face)."""

    def __init__(self, M: np.ndarray, b0: np.ndarray, bh: np.ndarray) -> None:
        self.M, self.b0, self.bh = M, b0, bh
        self.H = M.T @ M
        self.passive: np.ndarray | None = None
        self.cache: dict[float, tuple[float, np.ndarray, np.ndarray]] = {}

    def distance(self, s: float) -> tuple[float, np.ndarray, np.ndarray]:
        """``d(s)``, the residual ``r`` and the multipliers ``lam``."""
        if s not in self.cache:
            target = self.b0 + s * self.bh
            lam, _ = nnls(self.M, target, H=self.H, start=self.passive)
            self.passive = lam > 0.0
            r = target - self.M @ lam
            self.cache[s] = math.sqrt(r @ r), r, lam
        return self.cache[s]

    def largest_fraction(self) -> tuple[float, np.ndarray] | None:
        """The largest ``s`` in [0, 1] with ``b0 + s bh = M lam`` for some lam
        >= 0, and that lam; None when there is none (within TOL).

        ``d(s)`` is convex, so the feasible fractions are an interval
        [s_lo, s_hi] (not always containing 0: a wall alone needs a horizontal
        push). Newton's step from the right, ``s - d / d'`` with
        ``d' = r . bh / d``, is the root of a tangent below d, so it never
        passes s_hi, and it lands on s_hi once on the last face (d is linear
        there); a root below 0 or a slope that is not positive proves the
        interval empty."""
        s = 1.0
        for _ in range(_NEWTON_STEPS):
            d, r, lam = self.distance(s)
            if d <= TOL:
                return s, lam
            slope = float(r @ self.bh) / d
            if not slope > 0.0 or s - d / slope < 0.0:
                return None
            s -= d / slope
        return None  # not settled: reported as not producible (the fault)


def nearest_wrench(A: np.ndarray, b: np.ndarray, B: np.ndarray, c: np.ndarray,
                   G: np.ndarray) -> np.ndarray:
    """Forces in the pyramids (``f = G lam``, lam >= 0) whose wrench ``A f`` is
    nearest ``b`` in the Euclidean norm of the (scaled) rows, with the share
    rows ``B f = c`` held: an NNLS with the share rows weighted, then made
    exact on its active set where that keeps lam >= 0."""
    M, S = A @ G, B @ G
    lam, _ = nnls(np.vstack([M, _SHARE_WEIGHT * S]), np.concatenate([b, _SHARE_WEIGHT * c]),
                  svd=True)
    if len(c):
        P = lam > 0.0
        _, sigma, Vt = np.linalg.svd(S[:, P])
        rank = int(np.sum(sigma > 1e-12 * (sigma[0] if len(sigma) else 1.0)))
        x_p = np.linalg.lstsq(S[:, P], c, rcond=None)[0]
        N = Vt[rank:].T
        xi = np.linalg.lstsq(M[:, P] @ N, b - M[:, P] @ x_p, rcond=None)[0]
        exact = x_p + N @ xi
        if exact.min() >= -TOL:
            lam[P] = np.maximum(exact, 0.0)
    return G @ lam
