"""Robot signals logged beside the monitor: joints, torques, pushed points, soles.

Like the monitor, this system reads the simulated plant (its state) and the
torque actually delivered to it by the torque servo; the only controller
number it passes on is the desired per-point force f_S, for comparison.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import BasicVector, LeafSystem

from hyon.errors import ScenarioError, choices
from hyon.robot import RobotInfo
from hyon.scenario import Plot, Push


@dataclass(frozen=True)
class SignalLayout:
    """Slices of the signals' output vector."""

    num_joints: int
    num_pushes: int
    num_points: int  # alpha
    num_feet: int

    def _after(self, previous: slice, size: int) -> slice:
        return slice(previous.stop, previous.stop + size)

    @property
    def q(self) -> slice:  # joint angles, actuator order [rad]
        return slice(0, self.num_joints)

    @property
    def tau(self) -> slice:  # delivered joint torques [N m]
        return self._after(self.q, self.num_joints)

    @property
    def push_points(self) -> slice:  # each push's point of application, world [m]
        return self._after(self.tau, 3 * self.num_pushes)

    @property
    def contact_points(self) -> slice:  # preset contact points, world, point-major [m]
        return self._after(self.push_points, 3 * self.num_points)

    @property
    def desired_point_fz(self) -> slice:  # -f_Sz per point (reaction, up) [N]
        return self._after(self.contact_points, self.num_points)

    @property
    def foot_tilt(self) -> slice:  # angle of each contact body's z axis from vertical
        return self._after(self.desired_point_fz, self.num_feet)

    @property
    def size(self) -> int:
        return self.foot_tilt.stop


class RobotSignals(LeafSystem):
    """Inputs ``robot_state``, ``torque`` (delivered), ``contact_forces``
    (desired f_S); output ``signals`` (SignalLayout)."""

    def __init__(self, plant: MultibodyPlant, robot: RobotInfo, pushes: list[Push]):
        super().__init__()
        self._plant = plant
        self._context = plant.CreateDefaultContext()
        self._instance = robot.instance
        joints = [plant.GetJointByName(name, robot.instance) for name in robot.joint_names]
        self._q_index = np.array([j.position_start() for j in joints], dtype=int)
        self._push_frames = [plant.GetBodyByName(p.body, robot.instance).body_frame()
                             for p in pushes]
        self._p_BQ = [np.array(p.p_BQ, dtype=float) for p in pushes]
        self._foot_bodies = [plant.GetBodyByName(c.body, robot.instance)
                             for c in robot.contact_sets]
        self._p_BS = [c.p_BS.T.copy() for c in robot.contact_sets]
        alpha = sum(p.shape[1] for p in self._p_BS)
        n = len(joints)
        self.layout = SignalLayout(n, len(pushes), alpha, len(self._foot_bodies))
        nx = plant.num_positions(robot.instance) + plant.num_velocities(robot.instance)
        self._state = self.DeclareVectorInputPort("robot_state", nx)
        self._torque = self.DeclareVectorInputPort("torque", n)
        self._contact_forces = self.DeclareVectorInputPort("contact_forces", 3 * alpha)
        self.DeclareVectorOutputPort("signals", self.layout.size, self._calc)

    def _calc(self, context, output: BasicVector) -> None:
        plant, ctx, L = self._plant, self._context, self.layout
        x = self._state.Eval(context)
        plant.SetPositionsAndVelocities(ctx, self._instance, x)
        W = plant.world_frame()
        out = np.empty(L.size)
        out[L.q] = plant.GetPositions(ctx)[self._q_index]
        out[L.tau] = self._torque.Eval(context)
        if self._push_frames:
            out[L.push_points] = np.concatenate([
                plant.CalcPointsPositions(ctx, f, p, W).ravel()
                for f, p in zip(self._push_frames, self._p_BQ, strict=True)])
        out[L.contact_points] = np.hstack([
            plant.CalcPointsPositions(ctx, b.body_frame(), p, W)
            for b, p in zip(self._foot_bodies, self._p_BS, strict=True)]).T.ravel()
        out[L.desired_point_fz] = -self._contact_forces.Eval(context)[2::3]
        out[L.foot_tilt] = [
            float(np.arccos(np.clip(plant.EvalBodyPoseInWorld(ctx, b).rotation().matrix()[2, 2],
                                    -1.0, 1.0)))
            for b in self._foot_bodies]
        output.SetFromVector(out)


def check_plot_joints(robot: RobotInfo, plot: Plot, where: str) -> None:
    """The plot's joints must be actuated joints of the loaded robot."""
    for key in ("torso_joints", "hip_joints"):
        for name in getattr(plot, key):
            if name not in robot.joint_names:
                raise ScenarioError(f"{where}: key 'plot.{key}': unknown joint {name!r}; "
                                    f"valid choices: {choices(robot.joint_names)}")
