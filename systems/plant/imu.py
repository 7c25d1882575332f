"""An IMU's attitude output: the orientation q_WI of a frame I fixed on a body
M, as an ideal attitude filter would give it, turned by a noise rotation.

The gyro and the accelerometer are Drake's own (pydrake.systems.sensors);
Drake has no attitude sensor, so this one is a thin LeafSystem on the plant's
body poses. ``imu_attitude`` is the law in numpy.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import InputPort, LeafSystem, OutputPort


def rotation_vector_matrix(r: np.ndarray) -> np.ndarray:
    """exp([r]x): the rotation by |r| about r (Rodrigues)."""
    angle = float(np.linalg.norm(r))
    if angle < 1e-12:
        return np.eye(3)
    k = r / angle
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * K @ K


def imu_attitude(R_WM: np.ndarray, R_MI: np.ndarray, noise: np.ndarray) -> np.ndarray:
    """q_WI [w, x, y, z], w >= 0, of R_WM R_MI exp([noise]x): the noise is a
    rotation vector in I."""
    R = R_WM @ R_MI @ rotation_vector_matrix(np.asarray(noise, dtype=float))
    q = RotationMatrix(RotationMatrix.ProjectToRotationMatrix(R)).ToQuaternion().wxyz()
    return q if q[0] >= 0.0 else -q  # one sign: q and -q are the same attitude


class ImuAttitude(LeafSystem):
    """Inputs ``body_poses`` (the plant's, a list of RigidTransform) and
    ``attitude_noise`` (3, a rotation vector in I [rad]); output ``attitude``
    (q_WI, [w, x, y, z]) of the frame I, at ``R_MI`` in the body ``body_index``."""

    def __init__(self, body_index: BodyIndex, R_MI: RotationMatrix):
        super().__init__()
        self._body = int(body_index)
        self._R_MI = R_MI.matrix().copy()
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()]))
        self._noise = self.DeclareVectorInputPort("attitude_noise", 3)
        self.DeclareVectorOutputPort("attitude", 4, self._calc)

    def _calc(self, context, output) -> None:
        R_WM = self._poses.Eval(context)[self._body].rotation().matrix()
        output.SetFromVector(imu_attitude(R_WM, self._R_MI, self._noise.Eval(context)))

    def get_body_poses_input_port(self) -> InputPort:
        return self._poses

    def get_attitude_noise_input_port(self) -> InputPort:
        return self._noise

    def get_attitude_output_port(self) -> OutputPort:
        return self.GetOutputPort("attitude")
