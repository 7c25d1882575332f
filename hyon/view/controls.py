"""The live view's controls in Meshcat (hyon.view.live): the push buttons and
their keys, and the sliders that retune the running controller.

Button pushes come from ``LivePushes``, a source whose click counts and
active push are discrete state; its forces join the scheduled ``pushes``
before the plant's one ``applied_spatial_force`` input. ``LiveControls``
writes the sliders, when they change, into the balancer's and torque
mapping's numeric parameters in the diagram context (the live session's
monitor calls it after every simulator step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Meshcat
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import (
    BasicVector,
    Context,
    LeafSystem,
    OutputPort,
)

# Button -> (key, direction in the robot's initial heading frame: forward, left).
PUSH_BUTTONS = {
    "push forward \N{UPWARDS ARROW}": ("ArrowUp", (1.0, 0.0)),
    "push backward \N{DOWNWARDS ARROW}": ("ArrowDown", (-1.0, 0.0)),
    "push left \N{LEFTWARDS ARROW}": ("ArrowLeft", (0.0, 1.0)),
    "push right \N{RIGHTWARDS ARROW}": ("ArrowRight", (0.0, -1.0)),
}
PUSH_FORCE_SLIDER = "push force [N]"
PUSH_DURATION_SLIDER = "push duration [s]"
KP_SLIDER = "balancer kp"  # [1/s^2]
KD_SLIDER = "balancer kd"  # [1/s]
DAMPING_SLIDER = "joint damping \N{MULTIPLICATION SIGN}"  # times the scenario's



class LivePushes(LeafSystem):
    """Pushes started from Meshcat's buttons: a force of the ``push force``
    slider's magnitude on one body's origin, for ``push duration`` seconds.

    Discrete state: [clicks seen per button (4), push end time, f_W (3)].
    Outputs ``spatial_forces`` (list of ExternallyAppliedSpatialForce) and
    ``push_force`` (3, the current world force)."""

    def __init__(self, meshcat: Meshcat, body_index: BodyIndex, heading_yaw: float,
                 poll_period: float):
        super().__init__()
        self._meshcat = meshcat
        self._body_index = body_index
        c, s = math.cos(heading_yaw), math.sin(heading_yaw)
        self._directions = np.array([[c * fx - s * fy, s * fx + c * fy, 0.0]
                                     for _, (fx, fy) in PUSH_BUTTONS.values()])
        n = len(PUSH_BUTTONS)
        self._clicks = slice(0, n)
        self._until = n
        self._force = slice(n + 1, n + 4)
        self._state = self.DeclareDiscreteState(BasicVector(np.r_[np.zeros(n), -np.inf,
                                                                  np.zeros(3)]))
        self.DeclareInitializationDiscreteUpdateEvent(self._start)
        self.DeclarePeriodicDiscreteUpdateEvent(poll_period, 0.0, self._poll)
        deps = {self.time_ticket(), self.xd_ticket()}
        self._spatial_forces = self.DeclareAbstractOutputPort(
            "spatial_forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc_spatial_forces, prerequisites_of_calc=deps)
        self._push_force = self.DeclareVectorOutputPort(
            "push_force", 3, self._calc_push_force, prerequisites_of_calc=deps)

    def _counts(self) -> np.ndarray:
        return np.array([self._meshcat.GetButtonClicks(name) for name in PUSH_BUTTONS],
                        dtype=float)

    def _start(self, context, discrete_state) -> None:
        # Clicks made before this run started do not push.
        x = discrete_state.get_mutable_vector(self._state)
        x.SetAtIndex(self._until, -np.inf)
        x.get_mutable_value()[self._clicks] = self._counts()

    def _poll(self, context, discrete_state) -> None:
        x = context.get_discrete_state(self._state).value().copy()
        counts = self._counts()
        pressed = np.flatnonzero(counts > x[self._clicks])
        if pressed.size:
            m = self._meshcat
            x[self._force] = m.GetSliderValue(PUSH_FORCE_SLIDER) * self._directions[pressed[-1]]
            x[self._until] = context.get_time() + m.GetSliderValue(PUSH_DURATION_SLIDER)
        x[self._clicks] = counts
        discrete_state.get_mutable_vector(self._state).SetFromVector(x)

    def _current_force(self, context) -> np.ndarray:
        x = context.get_discrete_state(self._state).value()
        return x[self._force] if context.get_time() < x[self._until] else np.zeros(3)

    def _calc_spatial_forces(self, context, output) -> None:
        f_W = self._current_force(context)
        forces = []
        if f_W.any():
            applied = ExternallyAppliedSpatialForce()
            applied.body_index = self._body_index
            applied.p_BoBq_B = np.zeros(3)
            applied.F_Bq_W = SpatialForce(np.zeros(3), f_W)
            forces.append(applied)
        output.set_value(forces)

    def _calc_push_force(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._current_force(context))

    def get_spatial_forces_output_port(self) -> OutputPort:
        return self._spatial_forces

    def get_push_force_output_port(self) -> OutputPort:
        return self._push_force


@dataclass
class LiveControls:
    """The gain and damping sliders (added as it is made), written into the
    controller's parameters."""

    meshcat: Meshcat
    balancer: LeafSystem
    torque_mapping: LeafSystem
    damping: np.ndarray  # the scenario's per-joint damping, scaled by the slider
    gains: tuple[float, float]  # the balancer's (kp, kd) at the start: the sliders' values

    def __post_init__(self) -> None:
        m, (kp, kd) = self.meshcat, self.gains
        m.AddSlider(KP_SLIDER, 0.0, max(200.0, 2.0 * kp), 1.0, kp)
        m.AddSlider(KD_SLIDER, 0.0, max(40.0, 2.0 * kd), 0.5, kd)
        m.AddSlider(DAMPING_SLIDER, 0.0, 5.0, 0.05, 1.0)

    def apply(self, root_context: Context) -> None:
        """Sets the parameters that differ from the sliders."""
        m = self.meshcat
        context = self.balancer.GetMyMutableContextFromRoot(root_context)
        gains = np.array([m.GetSliderValue(KP_SLIDER), m.GetSliderValue(KD_SLIDER)])
        if not np.array_equal(self.balancer.get_gains(context), gains):
            self.balancer.set_gains(context, *gains)
        context = self.torque_mapping.GetMyMutableContextFromRoot(root_context)
        damping = m.GetSliderValue(DAMPING_SLIDER) * self.damping
        if not np.array_equal(self.torque_mapping.get_damping(context), damping):
            self.torque_mapping.set_damping(context, damping)
