"""The floating base's attitude and angular velocity from an IMU.

The IMU frame I is fixed on a body M (the base B itself, or a body the joints
move relative to it). Its attitude filter gives q_WI; its gyro gives w_WI in I.
With R_BI(q) = R_BM(q) R_MI from the joint angles,

    R_WB = R_WI R_BI^T                    (q_WB = q_WI (x) q_BI^*)
    w_WB = R_WI (w_I - b) - R_WB w_BI_B   (b the known gyro bias, in I)

w_BI_B is I's angular velocity relative to B (zero when M is B). The
accelerometer's specific force f_I gives I's acceleration in W,
a_WI = R_WI f_I + g_W. Quaternions are [w, x, y, z] (Drake's order).
"""

from __future__ import annotations

import math

import numpy as np


def quaternion_product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The Hamilton product a (x) b of two quaternions [w, x, y, z]: the
    rotation b, then a (q_AC = q_AB (x) q_BC)."""
    aw, ax, ay, az = a.tolist()
    bw, bx, by, bz = b.tolist()
    return np.array([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw])


def quaternion_conjugate(q: np.ndarray) -> np.ndarray:
    """q^*: the inverse rotation of a unit quaternion."""
    return np.array([q[0], -q[1], -q[2], -q[3]])


def unit_quaternion(q: np.ndarray) -> np.ndarray | None:
    """q normalised; None when it has no direction (zero or not finite), so
    that no attitude can be read from it."""
    norm = math.sqrt(float(q @ q))
    if not (math.isfinite(norm) and norm > 0.0):
        return None
    return q / norm


def rotation_matrix(q: np.ndarray) -> np.ndarray:
    """R_AB (3 x 3) of the unit quaternion q_AB [w, x, y, z]."""
    w, x, y, z = q.tolist()
    return np.array([
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
        [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
        [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)]])


def base_attitude(q_WI: np.ndarray, q_BI: np.ndarray) -> np.ndarray:
    """q_WB = q_WI (x) q_BI^*, normalised (both unit quaternions)."""
    q_WB = quaternion_product(q_WI, quaternion_conjugate(q_BI))
    return q_WB / math.sqrt(float(q_WB @ q_WB))


def base_angular_velocity(R_WI: np.ndarray, w_I: np.ndarray, bias_I: np.ndarray,
                          R_WB: np.ndarray | None = None,
                          w_BI_B: np.ndarray | None = None) -> np.ndarray:
    """w_WB = R_WI (w_I - b) - R_WB w_BI_B, in W; without w_BI_B the IMU is
    on the base and w_WB = w_WI."""
    w_WI = R_WI @ (w_I - bias_I)
    if w_BI_B is None:
        return w_WI
    return w_WI - R_WB @ w_BI_B


def imu_acceleration(R_WI: np.ndarray, f_I: np.ndarray, g_W: np.ndarray) -> np.ndarray:
    """a_WI = R_WI f_I + g_W: the accelerometer measures the specific force,
    the acceleration less gravity, in its own frame."""
    return R_WI @ f_I + g_W
