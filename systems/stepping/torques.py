"""The step stage's torque laws (systems.stepping.stage): the swing foot's
spring-damper and the stance leg's hold of the base, pure numpy."""

from __future__ import annotations

import numpy as np

from systems.cop_clamp import moment_fraction


def angular_jacobian(J_points: np.ndarray, p_WS: np.ndarray) -> np.ndarray:
    """The angular velocity Jacobian (3 x n) of a rigid foot from its points'
    own translational Jacobians (3k x n, k >= 3 not collinear): v_i - v_mean =
    w x r_i = -[r_i]x w, solved in the least-squares sense."""
    r = p_WS - p_WS.mean(axis=0)
    skew = np.vstack([[[0.0, r_i[2], -r_i[1]], [-r_i[2], 0.0, r_i[0]],
                       [r_i[1], -r_i[0], 0.0]] for r_i in r])  # -[r_i]x
    rows = J_points.reshape(len(r), 3, -1)
    relative = (rows - rows.mean(axis=0)).reshape(J_points.shape)
    return np.linalg.lstsq(skew, relative, rcond=None)[0]


def rotation_between(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """The small rotation (3,) taking a rigid set of points (k x 3, k >= 3 not
    collinear) from ``before`` to ``after``, least squares (as
    ``angular_jacobian``)."""
    return angular_jacobian((after - before).reshape(-1, 1), before)[:, 0]


def stance_hold_torques(J_w: np.ndarray, dq: np.ndarray, qdot: np.ndarray, k: float,
                        d: float) -> np.ndarray:
    """tau = -J_w^T (K J_w dq + D J_w qdot): a rotational spring-damper
    between the stance foot and the base, through the stance leg's joints
    (J_w: the foot's angular velocity Jacobian on them). The foot on the
    ground takes the moment, and its reaction turns the base back to its
    orientation at the trigger: in single support nothing else holds it
    (the stance torques -J_C^T f_P set only the CoM's force)."""
    return -J_w.T @ (k * (J_w @ dq) + d * (J_w @ qdot))


def hold_within_cop(m: np.ndarray, f_P: np.ndarray, r_P: np.ndarray, stance_xy: np.ndarray,
                    margin: float) -> np.ndarray:
    """The hold's moment m on the base, cut to what the stance foot's CoP can
    carry. The foot takes -m and the ground must give it back as the ground-
    applied moment N = -m (``moment_fraction``); past the stance foot's
    polygon shrunk by ``margin`` the ground cannot, and the foot rolls onto
    its edge. The roll and pitch are scaled down to the polygon; the yaw
    (friction) stays."""
    t = moment_fraction(f_P, r_P, -m, stance_xy, margin)
    if t == 0.0:
        return np.array([0.0, 0.0, m[2]])
    return np.array([t * m[0], t * m[1], m[2]])


def spring_torques(J: np.ndarray, p: np.ndarray, targets: np.ndarray, v_ref: np.ndarray,
                   qdot: np.ndarray, k: float, d: float) -> np.ndarray:
    """sum_i J_i^T (K (p_i* - p_i) + D (v_i* - J_i qdot)), J stacked (3k x n),
    the targets p_i* moving at v_i*."""
    f = k * (targets - p).reshape(-1) + d * (v_ref.reshape(-1) - J @ qdot)
    return J.T @ f


def centre_spring_torques(J: np.ndarray, p: np.ndarray, targets: np.ndarray,
                          v_ref: np.ndarray, qdot: np.ndarray, k: float, d: float, k_r: float,
                          d_r: float) -> np.ndarray:
    """The swing foot's spring-damper, J its points' own Jacobians stacked
    (3k x n): on the footprint's centre J_c^T (k (K (p_c* - p_c) + D (v_c* -
    J_c qdot))) (the k per-point springs' resultant), and on its orientation
    J_w^T (K_r theta - D_r J_w qdot), theta the small rotation taking the
    points to their targets (which translate only). Per-point springs turn
    the foot about the ankle with K and D times the points' squared
    distances, which must stay within what the foot's small inertia allows
    at the control tick, or the ankle chatters."""
    k_pts = len(p)
    J_c = J.reshape(k_pts, 3, -1).mean(axis=0)
    e = targets - p
    f = k_pts * (k * e.mean(axis=0) + d * (v_ref.mean(axis=0) - J_c @ qdot))
    J_w = angular_jacobian(J, p)
    theta = rotation_between(p, targets)
    return J_c.T @ f + J_w.T @ (k_r * theta - d_r * (J_w @ qdot))
