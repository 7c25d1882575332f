"""The joint gains the control tick can carry on the robot's own inertias.

The torque mapping's damping D and posture stiffness K (eq 25), and the P7
hold's gains on a held joint, are computed from the state sampled at one
tick and held until the next: on a joint of inertia I the sampled law

    v[k+1] = v[k] - (D dt + b h) / I v[k] - K dt / I q[k],   q[k+1] = q[k] + dt v[k+1]

(b the actuator's viscous friction, applied at the plant's step h) is stable
while 2 (D dt + b h) + K dt^2 < 4 I. Before that it already chatters: over
D dt / I = 1 the velocity is not stopped but reversed every tick, and over
(D dt + K dt^2) / I = 2 the spring's mode flips sign from tick to tick. So
the gains a joint carries are those under both, TICK_DAMPING and TICK_GAINS
(docs/actuators.md, "Gains at the control tick"). I is the diagonal of the
mass matrix in the initial posture: the inertia the joint moves when every
other joint stands still, that of a lifted foot about its ankle.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from pydrake.multibody.plant import MultibodyPlant

from hyon.scenario.controller_config import ControllerConfig
from hyon.scenario.schema import Robot

log = logging.getLogger("hyon.model")

TICK_DAMPING = 1.0  # (D dt + b h) / I: the velocity stopped in a tick, not reversed
TICK_GAINS = 2.0  # (D dt + b h + K dt^2) / I: no mode flipping sign each tick


def damping_limit(inertia: np.ndarray, period: float, friction_step: np.ndarray
                  ) -> np.ndarray:
    """The largest D with (D dt + b h) / I <= TICK_DAMPING (``friction_step``
    is b h) [N m s/rad]."""
    return np.maximum(TICK_DAMPING * inertia - friction_step, 0.0) / period


def stiffness_limit(inertia: np.ndarray, period: float, damping: np.ndarray,
                    friction_step: np.ndarray) -> np.ndarray:
    """The largest K with (D dt + b h + K dt^2) / I <= TICK_GAINS [N m/rad]."""
    return np.maximum(TICK_GAINS * inertia - damping * period - friction_step,
                      0.0) / period ** 2


def exact_damping(damping: np.ndarray, inertia: np.ndarray, period: float) -> np.ndarray:
    """The sampled damper that takes off per tick what D does in continuous
    time on the inertia I, (I / dt) (1 - exp(-D dt / I)): D itself where
    D dt << I, never over TICK_DAMPING."""
    ratio = damping * period / inertia
    positive = np.where(ratio > 0.0, ratio, 1.0)
    return np.where(ratio > 0.0, inertia / period * -np.expm1(-positive), damping)


@dataclass(frozen=True)
class OverLimit:
    """One gain over what the tick carries on its joint."""

    joint: str
    key: str  # the scenario key that gave it
    value: float
    limit: float
    unit: str


@dataclass(frozen=True)
class TickGains:
    """The gains the torque mapping applies, per actuated joint, after the
    check (``controller.tick_gains``), and what was over the limit."""

    damping: np.ndarray
    stiffness: np.ndarray
    hold_damping: np.ndarray
    hold_stiffness: np.ndarray
    over: list[OverLimit]


def joint_inertias(plant: MultibodyPlant, instance, joint_names: list[str],
                   posture: dict[str, float] | None = None) -> np.ndarray:
    """The mass matrix's diagonal entry of each joint in the plant's default
    (initial) posture, or with ``posture``'s joint angles set [kg m^2]."""
    context = plant.CreateDefaultContext()
    for name, angle in (posture or {}).items():
        plant.GetJointByName(name, instance).set_angle(context, angle)
    M = plant.CalcMassMatrix(context)
    v = [plant.GetJointByName(name, instance).velocity_start() for name in joint_names]
    return np.array([M[i, i] for i in v])


def _keys(robot: Robot, joint_names: list[str]) -> list[str]:
    """The joint group key of each joint (the defaults' for a joint in none)."""
    group_of = {j: name for name, g in robot.joint_groups.items() for j in g.joints}
    return [f"robot.joint_groups.{group_of[j]}" if j in group_of
            else "robot.joint_groups (a joint in no group: the defaults)" for j in joint_names]


def _checked(values: np.ndarray, limits: np.ndarray, names: list[str], keys: list[str],
             field: str, unit: str, mask: np.ndarray) -> list[OverLimit]:
    return [OverLimit(names[i], f"{keys[i]}.{field}", float(values[i]), float(limits[i]), unit)
            for i in np.flatnonzero(mask & (values > limits * (1.0 + 1e-9)))]


def tick_gains(inertia: np.ndarray, names: list[str], robot: Robot,
               damping: np.ndarray, stiffness: np.ndarray, hold_damping: np.ndarray,
               hold_stiffness: np.ndarray, friction: np.ndarray,
               controller: ControllerConfig, plant_step: float) -> TickGains:
    """The check and, with ``controller.tick_gains`` cap or exact, the gains
    brought under the limits. The hold's gains count only on the joints a
    support phase holds."""
    dt, mode = controller.period, controller.tick_gains
    b_h = friction * plant_step
    keys = _keys(robot, names)
    held = np.array([any(n in p.held_joints for p in controller.support_schedule)
                     for n in names], dtype=bool)
    every = np.ones(len(names), dtype=bool)
    out, over = [], []
    for (D, K), mask, prefix in (((damping, stiffness), every, ""),
                                 ((hold_damping, hold_stiffness), held, "hold_")):
        D_max = damping_limit(inertia, dt, b_h)
        over += _checked(D, D_max, names, keys, f"{prefix}damping", "N m s/rad", mask)
        if mode == "cap":
            D = np.where(mask, np.minimum(D, D_max), D)
        elif mode == "exact":
            D = np.where(mask, exact_damping(D, inertia, dt), D)
        K_max = stiffness_limit(inertia, dt, np.minimum(D, D_max), b_h)
        over += _checked(K, K_max, names, keys,
                         "hold_stiffness" if prefix else "posture_stiffness", "N m/rad", mask)
        if mode != "note":
            K = np.where(mask, np.minimum(K, K_max), K)
        out.append((D, K))
    (D, K), (hold_D, hold_K) = out
    return TickGains(D, K, hold_D, hold_K, over)


def note_tick_gains(gains: TickGains, inertia: np.ndarray, names: list[str],
                    controller: ControllerConfig) -> None:
    """One note per gain over its limit: the joint, the gain, the largest it
    carries, and what the mode did with it."""
    index = {n: i for i, n in enumerate(names)}
    ms = controller.period * 1e3
    done = {"note": "controller.tick_gains: cap lowers it to that",
            "cap": "lowered to that (controller.tick_gains: cap)",
            "exact": "applied as its exact sampled damper (controller.tick_gains: exact)"}
    for g in gains.over:
        action = done[controller.tick_gains]
        if g.unit == "N m/rad" and controller.tick_gains == "exact":
            action = "lowered to that (controller.tick_gains: exact)"
        inertia_j = float(inertia[index[g.joint]])
        log.info(f"{g.key}: {g.value:g} {g.unit} on {g.joint} is more than the "
                 f"{ms:g} ms control tick carries on its {inertia_j:.3g} kg m^2: at most "
                 f"{round_down(g.limit)} {g.unit}; {action}")


def round_down(x: float) -> str:
    """``x`` to 3 significant digits, never rounded up (the note's limit holds)."""
    if x <= 0.0 or not math.isfinite(x):
        return f"{max(x, 0.0):g}"
    scale = 10.0 ** (math.floor(math.log10(x)) - 2)
    return f"{math.floor(x / scale) * scale:.3g}"
