"""The floating base's position and velocity from the legs (leg odometry).

A contact point S in stance is assumed pinned where it was when it entered
stance: its anchor p_WS, latched when its stance weight rises above 0.5 (at
the estimate of that tick) and released when the weight falls back. With the
base's attitude R_WB and angular velocity w_WB from the IMU, p_BS(q) and its
velocity relative to the base v_BS_B = J_BS(q) qdot from the joints, each
anchored point implies

    p_WB = p_WS - R_WB p_BS(q)
    v_WB = -w_WB x (R_WB p_BS) - R_WB v_BS_B        (v_WS = 0)

A contact body's implied base position and velocity are its anchored
points' means weighted by their stance weights; the estimate is the mean of
the bodies' that pass the residual test, weighted by their total weight.

The residual test (``consensus``): a body's residual is the distance of its
implied p_WB from the weighted mean of the other kept bodies' or, when it is
the only one, from the previous estimate propagated one tick. While a
residual exceeds the threshold, the failing body farthest from the
propagated estimate is dropped (with two feet their residuals are equal, and
the propagated estimate tells which moved). With no body anchored (flight,
or the tick of touch-down) or every body dropped, the estimate is the
previous one propagated with the IMU's acceleration:

    p_WB = p_WB' + dt v_WB' + dt^2 a_W / 2,    v_WB = v_WB' + dt a_W
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def skew(w: np.ndarray) -> np.ndarray:
    """[w]x, so that [w]x r = w x r, and for rows r (k x 3) w x r = -r [w]x."""
    x, y, z = w.tolist()
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def implied_base_positions(p_WS: np.ndarray, R_WB: np.ndarray, p_BS: np.ndarray) -> np.ndarray:
    """p_WB = p_WS - R_WB p_BS for each point (rows of the k x 3 arrays)."""
    return p_WS - p_BS @ R_WB.T


def implied_base_velocities(w_WB: np.ndarray, R_WB: np.ndarray, p_BS: np.ndarray,
                            v_BS_B: np.ndarray) -> np.ndarray:
    """v_WB = -w_WB x (R_WB p_BS) - R_WB v_BS_B for each point (k x 3): the
    time derivative of p_WS = p_WB + R_WB p_BS with v_WS = 0."""
    return (p_BS @ R_WB.T) @ skew(w_WB) - v_BS_B @ R_WB.T


def propagate(p_WB: np.ndarray, v_WB: np.ndarray, a_W: np.ndarray,
              dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The estimate dt later at the constant acceleration a_W."""
    return p_WB + dt * v_WB + (0.5 * dt * dt) * a_W, v_WB + dt * a_W


def consensus(p_b: np.ndarray, w_b: np.ndarray, candidates: np.ndarray, p_pred: np.ndarray,
              threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """(kept, residuals) of the residual test (module doc) over the bodies'
    implied base positions p_b (nb x 3) with weights w_b > 0 where
    ``candidates``. A dropped body's residual is the one it was dropped with;
    a body not a candidate has 0."""
    kept = candidates.copy()
    residuals = np.zeros(len(p_b))
    while kept.any():
        index = np.flatnonzero(kept)
        if len(index) == 1:
            r = _norms(p_b[index] - p_pred)
        else:  # each against the weighted mean of the others
            w = w_b[index]
            total = w @ p_b[index]
            others = (total - w[:, None] * p_b[index]) / (w.sum() - w)[:, None]
            r = _norms(p_b[index] - others)
        residuals[index] = r
        failing = index[r > threshold]
        if not len(failing):
            break
        moved = _norms(p_b[failing] - p_pred)
        kept[failing[int(np.argmax(moved))]] = False
    return kept, residuals


def _norms(rows: np.ndarray) -> np.ndarray:
    return np.sqrt((rows * rows).sum(axis=1))


@dataclass(frozen=True)
class Odometry:
    """One tick of leg odometry."""

    p_WB: np.ndarray  # (3,)
    v_WB: np.ndarray  # (3,)
    residuals: np.ndarray  # (nb,) [m], 0 where a body did not vote
    dropped: np.ndarray  # (nb,) bool: voted and failed the residual test
    all_dropped: bool  # some voted and every one was dropped
    anchors: np.ndarray  # (k, 3) p_WS after the tick (released ones as they were)
    latched: np.ndarray  # (k,) bool after the tick


def leg_odometry(p_WB: np.ndarray, v_WB: np.ndarray, a_W: np.ndarray, dt: float,
                 R_WB: np.ndarray, w_WB: np.ndarray, p_BS: np.ndarray, v_BS_B: np.ndarray,
                 weights: np.ndarray, anchors: np.ndarray, latched: np.ndarray,
                 bodies: np.ndarray, threshold: float,
                 point_speed_limit: float = math.inf) -> Odometry:
    """The estimate at this tick (module doc) from the previous one (p_WB,
    v_WB, dt ago), the IMU's a_W, R_WB and w_WB, the points' p_BS and v_BS_B
    (k x 3, from the joints), their stance ``weights`` (k,) and anchors
    (k x 3, valid where ``latched``); ``bodies`` (nb x k) is 1 where point j
    is on body b, else 0. ``point_speed_limit`` [m/s]: a point in stance
    whose implied base velocity is farther than that from the prediction
    moves (a foot rocking on an edge): it does not vote, and its anchor is
    released, to be latched afresh once it agrees again."""
    p_pred, v_pred = propagate(p_WB, v_WB, a_W, dt)
    stance = weights > 0.5
    v_i = implied_base_velocities(w_WB, R_WB, p_BS, v_BS_B)
    if dt > 0.0 and math.isfinite(point_speed_limit):
        stance = stance & (_norms(v_i - v_pred) <= point_speed_limit)
    voting = stance & latched
    W_b = bodies * (weights * voting)  # each body's row of its voting points' weights
    w_b = W_b.sum(axis=1)
    p_b = W_b @ implied_base_positions(anchors, R_WB, p_BS)
    v_b = W_b @ v_i
    voted = w_b > 0.0
    share = 1.0 / np.where(voted, w_b, 1.0)[:, None]  # rows of bodies that did not vote are 0
    p_b, v_b = p_b * share, v_b * share
    kept, residuals = consensus(p_b, w_b, voted, p_pred, threshold)
    if kept.any():
        w = w_b[kept] / w_b[kept].sum()
        p_new, v_new = w @ p_b[kept], w @ v_b[kept]
    else:
        p_new, v_new = p_pred, v_pred
    rising = stance & ~latched
    new_anchors = anchors.copy()
    if rising.any():
        new_anchors[rising] = p_new + p_BS[rising] @ R_WB.T
    dropped = voted & ~kept
    return Odometry(p_new, v_new, residuals, dropped, bool(voted.any() and not kept.any()),
                    new_anchors, stance.copy())
