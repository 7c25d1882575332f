"""Measurements of the simulated robot, independent of the controller.

The monitor reads the simulated plant's state and Drake's contact results,
never the controller's own numbers (except the desired values it compares
against), so the report says what the physics did.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RollPitchYaw
from pydrake.multibody.plant import ContactResults, MultibodyPlant
from pydrake.systems.framework import BasicVector, LeafSystem

from hyon.robot import RobotInfo


@dataclass(frozen=True)
class MonitorLayout:
    """Slices of the monitor's output vector."""

    num_feet: int
    num_pushes: int

    @property
    def size(self) -> int:
        return self.push.stop

    com = slice(0, 3)  # p_WCm, measured
    support_center = slice(3, 5)
    cop = slice(5, 7)  # measured from contact results
    desired_cop = slice(7, 9)
    base_rpy = slice(9, 12)

    @property
    def measured_fz(self) -> slice:  # ground reaction, up, per foot [N]
        return slice(12, 12 + self.num_feet)

    @property
    def desired_fz(self) -> slice:  # -(sum of the foot's f_Sz) [N]
        return slice(self.measured_fz.stop, self.measured_fz.stop + self.num_feet)

    @property
    def push(self) -> slice:
        return slice(self.desired_fz.stop, self.desired_fz.stop + 3 * self.num_pushes)


def measured_contact(contact_results: ContactResults, foot_of_body: dict[int, int],
                     num_feet: int) -> tuple[np.ndarray, np.ndarray | None]:
    """Per-foot vertical ground reaction [N] and the CoP of all contacts."""
    fz = np.zeros(num_feet)
    moment = np.zeros(2)
    total = 0.0
    for i in range(contact_results.num_point_pair_contacts()):
        info = contact_results.point_pair_contact_info(i)
        f_Bc_W = info.contact_force()  # on body B
        a, b = int(info.bodyA_index()), int(info.bodyB_index())
        if b in foot_of_body:
            f_up = f_Bc_W[2]
            fz[foot_of_body[b]] += f_up
        elif a in foot_of_body:
            f_up = -f_Bc_W[2]
            fz[foot_of_body[a]] += f_up
        else:
            continue
        moment += f_up * info.contact_point()[:2]
        total += f_up
    cop = moment / total if total > 1e-9 else None
    return fz, cop


class BalanceMonitor(LeafSystem):
    """Inputs ``robot_state``, ``contact_results``, ``contact_forces`` (f_S),
    ``desired_cop``, ``push_force``; output ``measurements`` (MonitorLayout)."""

    def __init__(self, plant: MultibodyPlant, robot: RobotInfo, base_body: str,
                 num_pushes: int):
        super().__init__()
        self._plant = plant
        self._context = plant.CreateDefaultContext()
        self._instance = robot.instance
        self._base = plant.GetBodyByName(base_body, robot.instance)
        self._frames = [plant.GetBodyByName(c.body, robot.instance).body_frame()
                        for c in robot.contact_sets]
        self._p_BS = [c.p_BS.T.copy() for c in robot.contact_sets]
        self._foot_of_body = {int(plant.GetBodyByName(c.body, robot.instance).index()): i
                              for i, c in enumerate(robot.contact_sets)}
        self._points_per_foot = [len(c.p_BS) for c in robot.contact_sets]
        self.layout = MonitorLayout(len(robot.contact_sets), num_pushes)
        nx = plant.num_positions(robot.instance) + plant.num_velocities(robot.instance)
        alpha = sum(self._points_per_foot)
        self._state = self.DeclareVectorInputPort("robot_state", nx)
        self._contact_results = self.DeclareAbstractInputPort(
            "contact_results", AbstractValue.Make(ContactResults()))
        self._contact_forces = self.DeclareVectorInputPort("contact_forces", 3 * alpha)
        self._desired_cop = self.DeclareVectorInputPort("desired_cop", 3)
        self._push_force = self.DeclareVectorInputPort("push_force", 3 * num_pushes)
        # The balancer's target: the weighted centre of the support points.
        self._target_weights = self.DeclareVectorInputPort("com_target_weights", alpha)
        self.DeclareVectorOutputPort("measurements", self.layout.size, self._calc)

    def _calc(self, context, output: BasicVector) -> None:
        plant, ctx, L = self._plant, self._context, self.layout
        x = self._state.Eval(context)
        plant.SetPositionsAndVelocities(ctx, self._instance, x)
        out = np.zeros(L.size)
        out[L.com] = plant.CalcCenterOfMassPositionInWorld(ctx, [self._instance])
        W = plant.world_frame()
        p_WS = np.hstack([plant.CalcPointsPositions(ctx, f, p, W)
                          for f, p in zip(self._frames, self._p_BS, strict=True)])
        w = self._target_weights.Eval(context)
        out[L.support_center] = p_WS[:2] @ w / w.sum() if w.sum() > 0 else p_WS[:2].mean(1)
        fz, cop = measured_contact(self._contact_results.Eval(context), self._foot_of_body,
                                   L.num_feet)
        out[L.cop] = np.nan if cop is None else cop
        out[L.desired_cop] = self._desired_cop.Eval(context)[:2]
        X_WB = plant.EvalBodyPoseInWorld(ctx, self._base)
        out[L.base_rpy] = RollPitchYaw(X_WB.rotation()).vector()
        out[L.measured_fz] = fz
        f_S = self._contact_forces.Eval(context).reshape(-1, 3)
        bounds = np.cumsum([0] + self._points_per_foot)
        out[L.desired_fz] = [-f_S[bounds[i]:bounds[i + 1], 2].sum() for i in range(L.num_feet)]
        out[L.push] = self._push_force.Eval(context)
        output.SetFromVector(out)
