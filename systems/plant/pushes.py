"""External pushes: scheduled forces on named bodies, into the plant's
``applied_spatial_force`` input.

The forces change only when a push starts or ends, so the source keeps them as
state, updated by events before the first plant step of each change, and its
outputs are state output ports: the plant reads them every step in C++, with
no call into Python."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import LeafSystem, OutputPort

from systems.leaf_utils import declare_events_at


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


def active_forces(pushes: list[PushSchedule], t: float
                  ) -> tuple[list[ExternallyAppliedSpatialForce], np.ndarray]:
    """The spatial forces of the pushes active at t, and every push's current
    world force (3 per push, zero when inactive)."""
    forces, push_force = [], np.zeros(3 * len(pushes))
    for i, push in enumerate(pushes):
        if push_is_active(push, t):
            applied = ExternallyAppliedSpatialForce()
            applied.body_index = push.body_index
            applied.p_BoBq_B = push.p_BQ
            applied.F_Bq_W = SpatialForce(np.zeros(3), push.f_W)
            forces.append(applied)
            push_force[3 * i:3 * i + 3] = push.f_W
    return forces, push_force


class PushSource(LeafSystem):
    """Outputs ``spatial_forces`` (list of ExternallyAppliedSpatialForce) and
    ``push_force`` (3 x number of pushes, each push's current world force),
    both state: set at initialisation and, around each push's start and end,
    to the values at the first plant step (every ``time_step``) at or after
    it: what a plant step at t reads is what the pushes apply at t."""

    def __init__(self, pushes: list[PushSchedule], time_step: float):
        super().__init__()
        self._pushes = list(pushes)
        forces, push_force = active_forces(self._pushes, 0.0)
        model = AbstractValue.Make([ExternallyAppliedSpatialForce()])  # the C++ type
        model.set_value(forces)
        self._forces_index = self.DeclareAbstractState(model)
        self._push_force_index = self.DeclareDiscreteState(push_force)
        self._spatial_forces = self.DeclareStateOutputPort("spatial_forces",
                                                           self._forces_index)
        self._push_force = self.DeclareStateOutputPort("push_force", self._push_force_index)
        self.DeclareInitializationUnrestrictedUpdateEvent(
            lambda context, state: self._update(state, context.get_time()))
        changes = [p.start for p in self._pushes] + [p.start + p.duration for p in self._pushes]
        declare_events_at(self, changes, self._update, time_step)

    def _update(self, state, t: float) -> None:
        forces, push_force = active_forces(self._pushes, t)
        state.get_mutable_abstract_state(self._forces_index).set_value(forces)
        state.get_mutable_discrete_state(self._push_force_index).SetFromVector(push_force)

    def get_spatial_forces_output_port(self) -> OutputPort:
        return self._spatial_forces

    def get_push_force_output_port(self) -> OutputPort:
        return self._push_force
