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
rows) is built once (``WarmWrench``), and the KKT rows below the wrench rows
once per set S; a tick builds only the six wrench rows, and solves the KKT
system and the least-norm status figure's 6 x 6 system in one call. The
matrices are small: numpy's per-call overhead, not the arithmetic, sets the
cost, so a tick makes as few numpy calls as it can.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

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

# The active-face sets whose KKT rows a WarmWrench keeps at once.
_FACE_SETS = 16


class _FaceSet(NamedTuple):
    """A set S of active faces: the rows multiplying y, [0 (6, the wrench
    rows' place); B_y; D_y,S] (the KKT system's ``eq`` rows) then the tail
    (``WarmWrench._tail``)."""

    rows: np.ndarray
    eq: int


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
        # A_y = A Q diag(sqrt_v) = A to_y.
        self._to_y = np.diag(sqrt_v) if self.Q is None else self.Q * sqrt_v
        n = 3 * k
        self._k, self._n = k, n
        # AX = A [to_y, W^-1, W^-1 N, I] = [A_y, A W^-1, A W^-1 N, A]: N (3k, k)
        # has n_i in column i, so lam @ A W^-1 N are the normal GAFs n_i . f_i
        # of the least-norm forces f = W^-1 A^T lam. A is linear in d = p - p_C
        # (wrench_rows: constant force rows, moment rows [d_i]x / L), so AX is
        # too: AX = A0 X + [0; (d @ Y) / L], Y[(i, c)] = [e_c]x X_i, one product
        # a tick.
        w_inv = np.repeat(1.0 / w, 3)
        N = np.zeros((n, k))
        N[np.arange(n), np.repeat(np.arange(k), 3)] = n_W.reshape(-1)
        X = np.hstack([self._to_y, np.diag(w_inv), w_inv[:, None] * N, np.eye(n)])
        self._AX0 = wrench_rows(np.zeros((k, 3)), np.zeros(3), 1.0) @ X
        e_x = np.zeros((3, 3, 3))  # [e_c]x
        for c, (r, s) in enumerate(((1, 2), (2, 0), (0, 1))):
            e_x[c, s, r], e_x[c, r, s] = 1.0, -1.0
        self._Y = np.einsum("crs,ksx->kcrx", e_x, X.reshape(k, 3, -1)).reshape(n, -1)
        # What y gives besides the KKT rows, in the same product: the faces
        # D_y y, the forces f / scale = to_y y and their normal GAFs N^T f.
        self._tail = np.vstack([self.D_y, self._to_y, N.T @ self._to_y])
        # The KKT rows each set of active faces S fixes (below the wrench rows),
        # with the tail after them: pure functions of S, kept for the few sets
        # a run meets (the faces rarely change from tick to tick).
        self._face_sets: dict[bytes, _FaceSet] = {}

    def allocate(self, p_WS: np.ndarray, p_WC: np.ndarray, f_P: np.ndarray, N_C: np.ndarray,
                 share_values: Sequence[float], active_faces: np.ndarray | None
                 ) -> tuple[WholeWrenchResult, float | None]:
        """The forces for this tick: ``active_faces`` (k, faces), the last
        tick's, tried first; else the full solution started from them. With
        them the largest normal GAF n_i . f_i of the wrench rows' weighted
        least-norm forces, pyramids left out (``request.least_norm_normal_gaf``
        from the same rows; None where they are dependent, e.g. collinear
        points)."""
        return self.allocate_commanded(p_WS, p_WC, f_P, N_C, share_values, active_faces)[:2]

    def allocate_commanded(self, p_WS: np.ndarray, p_WC: np.ndarray, f_P: np.ndarray,
                           N_C: np.ndarray, share_values: Sequence[float],
                           active_faces: np.ndarray | None
                           ) -> tuple[WholeWrenchResult, float | None, float | None]:
        """``allocate``'s, and the forces' largest normal GAF n_i . f_i where
        the last faces gave them (None: the full solution ran)."""
        p = np.asarray(p_WS, dtype=float).reshape(-1, 3)
        AX, b, length, scale = self._scaled_rows(p, p_WC, f_P, N_C)
        n = self._n
        M = AX[:, n:2 * n] @ AX[:, 2 * n + self._k:].T  # A W^-1 A^T, the least-norm rows
        result, commanded, lam = None, None, None
        if active_faces is not None and np.shape(active_faces) == (len(p), self.faces):
            result, commanded, lam = self._with_faces(
                AX[:, :self._n], b, length, scale, share_values,
                np.asarray(active_faces, dtype=bool), M)
        if result is None:
            shares = tuple(LoadShare(points, float(s))
                           for points, s in zip(self.share_points, share_values, strict=True))
            result = whole_wrench_allocation(p, self.pyramids, p_WC, f_P, N_C, self.weights,
                                             shares=shares, active_faces=active_faces,
                                             tangential_weights=self.tangential_weights)
        return result, self._least_norm_normal_gaf(AX, M, b, scale, lam), commanded

    def from_faces(self, p_WS: np.ndarray, p_WC: np.ndarray, f_P: np.ndarray,
                   N_C: np.ndarray, share_values: Sequence[float],
                   active_faces: np.ndarray) -> WholeWrenchResult | None:
        """The optimum if ``active_faces`` are its active faces (one solve),
        else None."""
        AX, b, length, scale = self._scaled_rows(np.asarray(p_WS, dtype=float).reshape(-1, 3),
                                                 p_WC, f_P, N_C)
        return self._with_faces(AX[:, :self._n], b, length, scale, share_values,
                                np.asarray(active_faces, dtype=bool))[0]

    def _scaled_rows(self, p: np.ndarray, p_WC: np.ndarray, f_P: np.ndarray, N_C: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, float, float]:
        """(AX, b, length, scale): the wrench rows A times X (see __init__) and
        the request, as whole_wrench_allocation scales them (moments over the
        points' rms distance from the CoM, the request over its size)."""
        d = (p - p_WC).reshape(-1)
        length = math.sqrt(float(d @ d) / len(p)) or 1.0
        fx, fy, fz = np.asarray(f_P, dtype=float).tolist()
        nx, ny, nz = np.asarray(N_C, dtype=float).tolist()
        scale = max(math.sqrt(fx * fx + fy * fy + fz * fz),
                    math.sqrt(nx * nx + ny * ny + nz * nz) / length) or 1.0
        AX = self._AX0.copy()
        AX[3:] = (d @ self._Y).reshape(3, -1) / length
        b = np.array([fx / scale, fy / scale, fz / scale,
                      nx / length / scale, ny / length / scale, nz / length / scale])
        return AX, b, length, scale

    def _least_norm_normal_gaf(self, AX: np.ndarray, M: np.ndarray, b: np.ndarray,
                               scale: float, lam: np.ndarray | None) -> float | None:
        """From ``lam``, (A W^-1 A^T) lam = b (None: solved here); the
        least-norm forces are f = W^-1 A^T lam."""
        if lam is None:
            try:
                lam = np.linalg.solve(M, b)
            except np.linalg.LinAlgError:
                return None
        if np.abs(M @ lam - b).max() > TOL:  # A f = b, else the rows are dependent
            return None
        return scale * float((lam @ AX[:, 2 * self._n:2 * self._n + self._k]).max())

    def _face_set(self, S: np.ndarray) -> _FaceSet:
        key = S.tobytes()
        face_set = self._face_sets.get(key)
        if face_set is None:
            if len(self._face_sets) >= _FACE_SETS:
                self._face_sets.clear()
            kkt = np.vstack([np.zeros((6, self._n)), self.B_y, self.D_y[S]])
            face_set = _FaceSet(np.vstack([kkt, self._tail]), len(kkt))
            self._face_sets[key] = face_set
        return face_set

    def _with_faces(self, A_y: np.ndarray, b: np.ndarray, length: float, scale: float,
                    share_values: Sequence[float], active_faces: np.ndarray,
                    M: np.ndarray | None = None
                    ) -> tuple[WholeWrenchResult | None, float | None, np.ndarray | None]:
        """(The optimum if ``active_faces`` are its active faces, else None;
        its largest normal GAF; with ``M`` = A W^-1 A^T, the solution of
        M lam = b, solved in the same call as the KKT system, block-diagonal
        with it). ``A_y`` the wrench rows in y and ``b`` the request, both
        scaled as whole_wrench_allocation scales them (``length``, ``scale``)."""
        face_set = self._face_set(active_faces.reshape(-1))
        rows = face_set.rows.copy()
        rows[:6] = A_y
        m, eq = 6 + len(self.B_y), face_set.eq
        E = rows[:eq]
        size = eq if M is None else eq + 6
        K = np.zeros((size, size))
        np.matmul(E, E.T, out=K[:eq, :eq])
        b_list = b.tolist()
        b_z = b_list[2]
        r_list = b_list + [s * b_z for s in share_values] + [0.0] * (eq - m)
        if M is not None:
            K[eq:, eq:] = M
            r_list += b_list
        r = np.array(r_list)
        try:
            lam = np.linalg.solve(K, r)
        except np.linalg.LinAlgError:  # the least-norm figure then solves M alone
            return None, None, None
        lam_M = None if M is None else lam[eq:]
        lam = lam[:eq]
        v = rows @ (lam @ E)  # [E y; D_y y; f / scale; N^T f / scale]
        faces, forces = eq + len(self.D_y), eq + len(self.D_y) + self._n
        if (eq > m and lam[m:].min() < 0.0) or v[eq:faces].min() < -TOL \
                or np.abs(v[:m] - r[:m]).max() > TOL:
            return None, None, lam_M
        f = v[faces:forces] * scale
        # The rows are met to TOL: what the forces produce is the request.
        result = WholeWrenchResult(
            f.reshape(self._k, 3), WrenchStatus.EXACT, False,
            np.array([scale * x for x in b_list[:3]]),
            np.array([scale * length * x for x in b_list[3:]]), 1.0, -1, active_faces)
        return result, scale * float(v[forces:].max()), lam_M
