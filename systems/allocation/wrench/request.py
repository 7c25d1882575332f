"""The whole wrench for the CoP stage's request: f_P at the desired CoP r_P
(plus the yaw moment), as the allocator hands it over, with the status
figures the allocator reports."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from systems.allocation.feasible import AllocationKind
from systems.allocation.wrench.warm_start import WarmWrench
from systems.allocation.wrench.whole_wrench import (
    LoadShare,
    Pyramids,
    WholeWrenchResult,
    WrenchStatus,
    whole_wrench_allocation,
    wrench_rows,
)


def wrench_kind(result: WholeWrenchResult) -> int:
    """The whole wrench's status as the ``AllocationKind`` the report counts:
    the request exactly with no pyramid face active is CLOSED_FORM (the
    rows' least-norm forces), with faces active or the horizontal force cut
    (D.9 generalised, as friction saturates it on the feet) CONSTRAINED, and
    the nearest producible wrench (no fraction of the request producible)
    CLAMPED_COP."""
    if result.status is WrenchStatus.NEAREST_WRENCH:
        return int(AllocationKind.CLAMPED_COP)
    if result.status is WrenchStatus.EXACT and not result.active_faces.any():
        return int(AllocationKind.CLOSED_FORM)
    return int(AllocationKind.CONSTRAINED)


def least_norm_normal_gaf(p_WS: np.ndarray, n_W: np.ndarray, p_WC: np.ndarray,
                          f_P: np.ndarray, N_C: np.ndarray, weights: np.ndarray | None,
                          fixed: dict[int, np.ndarray] | None) -> float:
    """The largest normal GAF n_i . f_i of the wrench rows' weighted least-norm
    forces, pyramids left out (the closed form's largest vertical GAF for
    points with any normal): positive means a point would have to pull."""
    k = len(p_WS)
    A = wrench_rows(p_WS, p_WC, 1.0)
    b = np.concatenate([f_P, N_C])
    f = np.zeros(3 * k)
    cols = slice(None)
    if fixed:  # given (P5): the rest produce what is left
        for i, f_i in fixed.items():
            f[3 * i:3 * i + 3] = f_i
        b = b - A @ f
        cols = np.repeat([i not in fixed for i in range(k)], 3)
        if not cols.any():
            return float(np.einsum("ij,ij->i", f.reshape(-1, 3), n_W).max())
        A = A[:, cols]
    VA = A.T if weights is None else A.T / np.repeat(weights, 3)[cols, None]  # W^-1 A^T
    try:  # f = W^-1 A^T (A W^-1 A^T)^-1 b: a 6 x 6 solve, where the rows are independent
        f_free = VA @ np.linalg.solve(A @ VA, b)
    except np.linalg.LinAlgError:
        f_free = np.full(len(VA), np.nan)
    r = A @ f_free - b
    if not r @ r <= 1e-18 * (b @ b):  # points on a line: the least-norm least squares
        w = np.ones(len(VA)) if weights is None else np.repeat(weights, 3)[cols]
        f_free = np.linalg.lstsq(A / np.sqrt(w), b, rcond=None)[0] / np.sqrt(w)
    f[cols] = f_free
    return float(np.einsum("ij,ij->i", f.reshape(-1, 3), n_W).max())


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors (numpy's cross costs tens of microseconds)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def allocate_any_normals(
    p_WS: np.ndarray,
    pyramids: Pyramids,
    p_WC: np.ndarray,
    f_P: np.ndarray,
    r_P: np.ndarray,
    weights: np.ndarray | None = None,
    fixed: dict[int, np.ndarray] | None = None,
    moment: np.ndarray | None = None,
    shares: Sequence[LoadShare] = (),
    tangential_weights: np.ndarray | None = None,
    warm: WarmWrench | None = None,
    active_faces: np.ndarray | None = None,
) -> tuple[np.ndarray, int, float, float, np.ndarray | None]:
    """The whole wrench for the CoP stage's request: f_P at r_P (whose line
    carries the roll and pitch of the moment, as on the feet) plus the yaw
    ``moment[2]`` about the vertical, so about the CoM
    ``N_C = (r_P - p_WC) x f_P + N_z e_z``. Returns (f_S, ``wrench_kind``,
    ``least_norm_normal_gaf``, the commanded largest normal GAF, the active
    faces). ``shares`` and ``tangential_weights``: ``whole_wrench_allocation``'s;
    ``warm``, for the same pyramids, weights and shares (no ``fixed``), tries
    ``active_faces`` (the last tick's) first."""
    N_C = _cross(r_P - p_WC, f_P)
    if moment is not None:
        N_C[2] += moment[2]
    worst = commanded = None
    if warm is not None:  # commanded too where the last faces gave the forces
        result, worst, commanded = warm.allocate_commanded(
            p_WS, p_WC, f_P, N_C, [s.share for s in shares], active_faces)
    else:
        result = whole_wrench_allocation(p_WS, pyramids, p_WC, f_P, N_C, weights, fixed=fixed,
                                         shares=shares, tangential_weights=tangential_weights)
    if worst is None:
        worst = least_norm_normal_gaf(p_WS, pyramids.n_W, p_WC, f_P, N_C, weights, fixed)
    if commanded is None:
        commanded = float(np.einsum("ij,ij->i", result.f_S, pyramids.n_W).max())
    return result.f_S, wrench_kind(result), worst, commanded, result.active_faces

