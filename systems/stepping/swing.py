"""The swing foot's path for the step stage (systems.stepping.stage): the
targets of its contact points through the lift, the swing to the landing
point and the set-down (``swing_targets``), the targets' own velocities
(``swing_target_velocities``), and the points' own Jacobians the
spring-damper acts through (``own_jacobian``). Pure numpy on one foot's
points, apart from the stage's ports and phase bookkeeping.
"""

from __future__ import annotations

import math

import numpy as np

# Phases of a swing, in units of swing_time: the footprint is over the landing
# point by MOVED, and after touch-down's phase 1 the target sinks for PRESSING.
MOVED, PRESSING = 0.8, 0.2


def swing_targets(start: np.ndarray, landing: np.ndarray, stance_z: float, s: float,
                  lift: float, press: float) -> np.ndarray:
    """The swing points' targets at phase s = t / swing_time: the footprint
    moves with a smooth blend to the landing point by s = MOVED, lifted by
    lift sin(pi s) (lift, set-down), then pressed ``press`` below the ground."""
    shift = np.append(landing - start[:, :2].mean(axis=0), 0.0)
    b = min(1.0, max(0.0, s / MOVED))
    blend = b * b * (3.0 - 2.0 * b)
    targets = start + blend * shift
    ground = stance_z + (start[:, 2] - start[:, 2].mean())  # keep the footprint's shape
    z = lift * math.sin(math.pi * s) if s < 1.0 else -press * min(1.0, (s - 1.0) / PRESSING)
    targets[:, 2] = ground + z
    return targets


def swing_target_velocities(start: np.ndarray, landing: np.ndarray, s: float, lift: float,
                            press: float, swing_time: float) -> np.ndarray:
    """d/dt of ``swing_targets`` at phase s (the landing point held)."""
    shift = np.append(landing - start[:, :2].mean(axis=0), 0.0)
    b = s / MOVED
    rate = 6.0 * b * (1.0 - b) / MOVED if 0.0 < b < 1.0 else 0.0  # of the smoothstep blend
    v = np.tile(rate * shift, (len(start), 1))
    if s < 1.0:
        v[:, 2] = lift * math.pi * math.cos(math.pi * s)
    elif s < 1.0 + PRESSING:
        v[:, 2] = -press / PRESSING
    return v / swing_time


def own_jacobian(J_swing: np.ndarray, J_stance: np.ndarray) -> np.ndarray:
    """The swing points' own translational Jacobians (3k x n) from rows of
    J_S = d(r_S - r_C)/dq: on every joint a point moves with, the swing
    points' columns differ from one another (each sits elsewhere on the
    foot); on those, the stance points' columns are -J_C alone (their foot
    does not move with the swing leg), so J_swing - J_stance leaves J_WS.
    Every other column is zero: the spring moves the swing leg only, not
    the CoM through the trunk and arms."""
    rows = J_swing.reshape(-1, 3, J_swing.shape[1])
    moves = np.abs(rows - rows.mean(axis=0)).max(axis=(0, 1)) > 1e-9
    stance = J_stance.reshape(-1, 3, J_stance.shape[1]).mean(axis=0)
    own = np.zeros_like(rows)
    own[:, :, moves] = rows[:, :, moves] - stance[np.newaxis, :, moves]
    return own.reshape(J_swing.shape)
