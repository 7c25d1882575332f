"""The whole wrench in a control loop: last tick's active faces tried first.

Between two control ticks the contact points, the CoM and the request move
little, so the pyramid faces held at equality at the optimum are, as a rule,
the last tick's. With the active faces S known, the problem of
``whole_wrench.py`` (in the scaled coordinates y of ``LeastDistance``) is an
equality-constrained least-norm problem, solved by one linear system:

    min |y|^2  s.t.  E y = r,  E = [A_y; B_y; D_y,S],  r = [b; c; 0]
    y = E^T lam,  (E E^T) lam = r

and its solution is the optimum exactly when it is inside every pyramid
(``D_y y >= 0``) and the multipliers of the faces in S are not negative (the
KKT conditions; the objective is strictly convex, so the optimum is unique).
Otherwise ``whole_wrench_allocation`` runs from scratch, started from S.

What does not change while the active points stay the same (the faces, the
rotation into each point's (n, t1, t2) axes, the weights, the load-share
rows) is built once (``WarmWrench``); a tick builds only the six wrench rows.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from systems.allocation.wrench.least_distance import TOL
from systems.allocation.wrench.whole_wrench import (
    LoadShare,
    Pyramids,
    WholeWrenchResult,
    WrenchStatus,
    face_rows,
    whole_wrench_allocation,
    wrench_rows,
)


class WarmWrench:
    """``whole_wrench_allocation`` for one set of points, pyramids, weights,
    tangential weights and load-share points (no fixed forces), with the
    previous solution's active faces tried first (module doc)."""

    def __init__(self, pyramids: Pyramids, weights: np.ndarray | None = None,
                 tangential_weights: np.ndarray | None = None,
                 shares: Sequence[LoadShare] = ()) -> None:
        self.pyramids = Pyramids(*(np.asarray(a, dtype=float) for a in pyramids))
        n_W = self.pyramids.n_W
        k = len(n_W)
        self.weights = None if weights is None else np.asarray(weights, dtype=float)
        self.tangential_weights = None if tangential_weights is None else \
            np.asarray(tangential_weights, dtype=float)
        w = np.ones(k) if self.weights is None else self.weights
        c_t = np.ones(k) if self.tangential_weights is None else self.tangential_weights
        self.share_points = tuple(s.points for s in shares)
        D = face_rows(self.pyramids)
        self.faces = len(D) // k
        B = np.zeros((len(shares), 3 * k))
        for r, points in enumerate(self.share_points):
            for i in points:
                B[r, 3 * i:3 * i + 3] = n_W[i]
        # y = f / sqrt_v in each point's (n, t1, t2) axes where a tangential
        # weight is not one (as whole_wrench's _Rotated), else in world axes.
        self.Q = None
        sqrt_v = np.repeat(1.0 / np.sqrt(w), 3)
        if np.any(c_t != 1.0):
            Q = np.zeros((k, 3, k, 3))
            Q[np.arange(k), :, np.arange(k), :] = np.stack(
                [n_W, self.pyramids.t1_W, self.pyramids.t2_W], axis=2)
            self.Q = Q.reshape(3 * k, 3 * k)
            sqrt_v = sqrt_v / np.sqrt(np.stack([np.ones(k), c_t, c_t], axis=1).reshape(-1))
            D, B = D @ self.Q, B @ self.Q
        self.sqrt_v = sqrt_v
        self.D_y, self.B_y = D * sqrt_v, B * sqrt_v
        # A_y = A Q diag(sqrt_v) in one product a tick.
        self._to_y = np.diag(sqrt_v) if self.Q is None else self.Q * sqrt_v
        self._w_inv = np.repeat(1.0 / w, 3)
        # wrench_rows' entries, filled in one assignment a tick: the force rows
        # are constant, the moment rows' entries go where ``_moment_at`` says.
        self._A0 = wrench_rows(np.zeros((k, 3)), np.zeros(3), 1.0)
        n = 3 * k
        at = [(3, 1), (3, 2), (4, 0), (4, 2), (5, 0), (5, 1)]  # -z, y, z, -x, -y, x
        self._moment_at = np.concatenate([r * n + np.arange(c, n, 3) for r, c in at])

    def allocate(self, p_WS: np.ndarray, p_WC: np.ndarray, f_P: np.ndarray, N_C: np.ndarray,
                 share_values: Sequence[float], active_faces: np.ndarray | None
                 ) -> tuple[WholeWrenchResult, float | None]:
        """The forces for this tick: ``active_faces`` (k, faces), the last
        tick's, tried first; else the full solution started from them. With
        them the largest normal GAF n_i . f_i of the wrench rows' weighted
        least-norm forces, pyramids left out (``request.least_norm_normal_gaf``
        from the same rows; None where they are dependent, e.g. collinear
        points)."""
        p = np.asarray(p_WS, dtype=float).reshape(-1, 3)
        A, b, length, scale = self._scaled_rows(p, p_WC, f_P, N_C)
        result = None
        if active_faces is not None and np.shape(active_faces) == (len(p), self.faces):
            result = self._with_faces(A, b, length, scale, share_values,
                                      np.asarray(active_faces, dtype=bool))
        if result is None:
            shares = tuple(LoadShare(points, float(s))
                           for points, s in zip(self.share_points, share_values, strict=True))
            result = whole_wrench_allocation(p, self.pyramids, p_WC, f_P, N_C, self.weights,
                                             shares=shares, active_faces=active_faces,
                                             tangential_weights=self.tangential_weights)
        return result, self._least_norm_normal_gaf(A, b, scale)

    def from_faces(self, p_WS: np.ndarray, p_WC: np.ndarray, f_P: np.ndarray,
                   N_C: np.ndarray, share_values: Sequence[float],
                   active_faces: np.ndarray) -> WholeWrenchResult | None:
        """The optimum if ``active_faces`` are its active faces (one solve),
        else None."""
        A, b, length, scale = self._scaled_rows(np.asarray(p_WS, dtype=float).reshape(-1, 3),
                                                p_WC, f_P, N_C)
        return self._with_faces(A, b, length, scale, share_values,
                                np.asarray(active_faces, dtype=bool))

    def _scaled_rows(self, p: np.ndarray, p_WC: np.ndarray, f_P: np.ndarray, N_C: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, float, float]:
        """(A, b, length, scale): the wrench rows and the request as
        whole_wrench_allocation scales them (moments over the points' rms
        distance from the CoM, the request over its size)."""
        d = p - p_WC
        length = math.sqrt(float((d * d).sum()) / len(p)) or 1.0
        scale = max(math.sqrt(f_P @ f_P), math.sqrt(N_C @ N_C) / length) or 1.0
        x, y, z = (d / length).T
        A = self._A0.copy()
        A.flat[self._moment_at] = np.concatenate((-z, y, z, -x, -y, x))
        return A, np.concatenate([f_P, N_C / length]) / scale, length, scale

    def _least_norm_normal_gaf(self, A: np.ndarray, b: np.ndarray, scale: float
                               ) -> float | None:
        AW = A * self._w_inv  # A W^-1
        try:  # f = W^-1 A^T (A W^-1 A^T)^-1 b
            f = np.linalg.solve(AW @ A.T, b) @ AW
        except np.linalg.LinAlgError:
            return None
        if np.abs(A @ f - b).max() > TOL:
            return None
        return scale * float(np.einsum("ij,ij->i", f.reshape(-1, 3), self.pyramids.n_W).max())

    def _with_faces(self, A: np.ndarray, b: np.ndarray, length: float, scale: float,
                    share_values: Sequence[float],
                    active_faces: np.ndarray) -> WholeWrenchResult | None:
        """The optimum if ``active_faces`` are its active faces, else None.
        ``A`` the wrench rows and ``b`` the request, both scaled as
        whole_wrench_allocation scales them (``length``, ``scale``)."""
        A_y = A @ self._to_y
        S = active_faces.reshape(-1)
        E = np.vstack([A_y, self.B_y, self.D_y[S]])
        m = 6 + len(self.B_y)
        r = np.zeros(len(E))
        r[:6] = b
        r[6:m] = np.asarray(share_values, dtype=float) * b[2]
        try:
            lam = np.linalg.solve(E @ E.T, r)
        except np.linalg.LinAlgError:
            return None
        y = E.T @ lam
        if (lam[m:] < 0.0).any() or (self.D_y @ y).min() < -TOL \
                or np.abs(E[:m] @ y - r[:m]).max() > TOL:
            return None
        g = self.sqrt_v * y
        f = scale * (g if self.Q is None else self.Q @ g)
        k = len(f) // 3
        # The rows are met to TOL: what the forces produce is the request.
        return WholeWrenchResult(f.reshape(k, 3), WrenchStatus.EXACT, False, scale * b[:3],
                                 scale * length * b[3:], 1.0, -1, S.reshape(k, self.faces))

