"""External pushes: scheduled forces on named bodies, into the plant's
``applied_spatial_force`` input."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import BasicVector, LeafSystem


@dataclass(frozen=True)
class PushSchedule:
    """A constant world-frame force f_W [N] at point p_BQ [m] of a body,
    applied for ``duration`` seconds from ``start``."""

    body_index: BodyIndex
    p_BQ: np.ndarray
    f_W: np.ndarray
    start: float
    duration: float


def push_is_active(push: PushSchedule, t: float) -> bool:
    return push.start <= t < push.start + push.duration


class PushSource(LeafSystem):
    """Outputs ``spatial_forces`` (list of ExternallyAppliedSpatialForce) and
    ``push_force`` (3 x number of pushes, each push's current world force)."""

    def __init__(self, pushes: list[PushSchedule]):
        super().__init__()
        self._pushes = list(pushes)
        self._spatial_forces = self.DeclareAbstractOutputPort(
            "spatial_forces",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc_spatial_forces,
            prerequisites_of_calc={self.time_ticket()})
        self._push_force = self.DeclareVectorOutputPort(
            "push_force", 3 * len(self._pushes), self._calc_push_force,
            prerequisites_of_calc={self.time_ticket()})

    def _calc_spatial_forces(self, context, output) -> None:
        t = context.get_time()
        forces = []
        for push in self._pushes:
            if push_is_active(push, t):
                applied = ExternallyAppliedSpatialForce()
                applied.body_index = push.body_index
                applied.p_BoBq_B = push.p_BQ
                applied.F_Bq_W = SpatialForce(np.zeros(3), push.f_W)
                forces.append(applied)
        output.set_value(forces)

    def _calc_push_force(self, context, output: BasicVector) -> None:
        t = context.get_time()
        out = np.zeros(3 * len(self._pushes))
        for i, push in enumerate(self._pushes):
            if push_is_active(push, t):
                out[3 * i:3 * i + 3] = push.f_W
        output.SetFromVector(out)

    def get_spatial_forces_output_port(self):
        return self._spatial_forces

    def get_push_force_output_port(self):
        return self._push_force
