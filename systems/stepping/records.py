"""The step stage's plain data (systems.stepping.stage): its settings
(``StepSettings``, what the scenario's ``controller.stepping`` sets), one
step as the report lists it (``Step``), and the phase the stage keeps in the
Context's abstract state (``StepState``). Frozen dataclasses without
behaviour, kept apart from the LeafSystem that acts on them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class StepSettings:
    margin: float = -0.03  # [m] inward margin for the trigger (negative: outside)
    max_step_length: float = 0.45  # [m] reach of the swing foot's centre
    swing_time: float = 0.2  # [s] trigger to touch-down
    max_steps: int = 1  # per episode: from a trigger until the CoM has settled
    min_swing_time: float = 0.1  # [s] trigger to the earliest touch-down
    settle_tolerance: float = 0.005  # [m] CoM to the support centre: the episode is over
    clearance: float = 0.15  # [m] swing foot centre outboard of the stance foot's
    lift_height: float = 0.06  # [m] of the swing foot at mid-swing
    replan_before: float = 0.1  # [s] before touch-down the landing point stays put
    stiffness: float = 6000.0  # [N/m] per swing point
    damping: float = 100.0  # [N s/m] per swing point
    # "points": the per-point springs above; "centre": they act on the
    # footprint's centre, and the foot's orientation has its own gains
    swing_law: str = "points"
    rotation_stiffness: float = 300.0  # [N m/rad] of the swing foot's orientation ("centre")
    rotation_damping: float = 2.0  # [N m s/rad]
    touchdown_height: float = 0.004  # [m] above the stance foot's points
    press_depth: float = 0.01  # [m] the target sinks below the ground after the swing
    stance_stiffness: float = 300.0  # [N m/rad] base to stance foot, while a foot swings
    stance_damping: float = 60.0  # [N m s/rad]
    # "relative": the hold on the stance foot's turning relative to the base;
    # "base": on the base's turning in the world, cut to the stance foot's CoP
    stance_hold: str = "relative"
    hold_margin: float = 0.01  # [m] ("base") the hold's CoP kept this far inside the stance foot
    gravity: float = 9.81


@dataclass(frozen=True)
class Step:
    """One step, as the report lists it."""

    time: float  # trigger [s]
    foot: int  # contact set index of the swing foot
    landing: tuple[float, float]  # planned landing point of the foot's centre [m]
    reach: float  # [m] planned step length
    capturable: bool
    touchdown_time: float | None = None
    landed: tuple[float, float] | None = None  # the foot's centre at touch-down
    tilt_deg: float | None = None  # of the landed foot's points' plane, latest
    slide: float = 0.0  # [m] largest horizontal slide of the foot since touch-down


@dataclass(frozen=True)
class StepState:
    swinging: bool = False
    foot: int = -1
    t0: float = 0.0
    start: np.ndarray | None = None  # (k, 3) the swing foot's points at the trigger
    landing: np.ndarray | None = None  # (2,)
    stance_z: float = 0.0
    q_ref: np.ndarray | None = None  # posture springs' reference, None: q_0
    landed: np.ndarray | None = None  # (k, 3) the last step's foot at touch-down
    steps: tuple[Step, ...] = ()
    episode_steps: int = 0  # steps since the episode's first trigger
    # trigger times when a step was needed but the episode had none left
    refused: tuple[float, ...] = ()
    episode_start: float = math.nan  # first trigger of the episode, NaN between episodes
    stance_start: np.ndarray | None = None  # (k, 3) the stance foot's points at the trigger
    stance_last: np.ndarray | None = None  # (k, 3) ... at the last tick
    stance_rate: np.ndarray | None = None  # (3,) its angular velocity, from the last two ticks
