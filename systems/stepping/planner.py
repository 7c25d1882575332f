"""The capture-point step planner: when to step, with which foot, and where.

With the CoM at height z over flat ground the linear inverted pendulum gives
the instantaneous capture point

    xi = p_C + v_C / omega,   omega = sqrt(g / z),

the point the CoP must reach to bring the CoM to rest. While the CoP stays
at r_P the capture point diverges from it,

    xi(T) = r_P + (xi_0 - r_P) e^(omega T).

Standing balance can hold the push while xi stays inside the support polygon
(shrunk by a margin); once it leaves, one foot swings and lands where the
capture point will be at touch-down, with the CoP held at the stance foot's
point nearest xi meanwhile. Pure numpy/float functions on horizontal (x, y)
points; nothing here names a body of any model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from systems.support_polygon import contains, convex_hull, nearest_point, shrink


def capture_point(p_WC: np.ndarray, v_WC: np.ndarray, omega: float) -> np.ndarray:
    """xi = p_C + v_C / omega, horizontal (2,)."""
    return np.asarray(p_WC[:2], float) + np.asarray(v_WC[:2], float) / omega


def pendulum_frequency(com_height: float, gravity: float = 9.81) -> float:
    """omega = sqrt(g / z) [1/s] for a CoM ``com_height`` above the ground."""
    return math.sqrt(gravity / max(com_height, 1e-3))


def capture_point_at(xi_0: np.ndarray, r_P: np.ndarray, omega: float, T: float) -> np.ndarray:
    """xi(T) = r_P + (xi_0 - r_P) e^(omega T) with the CoP held at r_P."""
    return r_P + (xi_0 - r_P) * math.exp(omega * T)


def needs_step(xi: np.ndarray, support_xy: np.ndarray, margin: float) -> bool:
    """True when xi is outside the support polygon shrunk by ``margin``; a
    negative margin asks for xi more than -margin outside it (the feet alone
    hold a capture point a little past the edge, by turning the body)."""
    hull = convex_hull(support_xy)
    if margin >= 0.0:
        return not contains(shrink(hull, margin), xi)
    return outside_distance(xi, hull) > -margin


def outside_distance(xi: np.ndarray, hull: list) -> float:
    """How far xi lies outside the convex polygon ``hull`` [m] (0 inside)."""
    return float(np.linalg.norm(np.subtract(nearest_point(hull, xi), xi)))


@dataclass(frozen=True)
class StepPlan:
    swing: int  # index of the swing foot among the feet given
    landing: np.ndarray  # (2,) where the swing foot's centre lands
    reach: float  # |landing - swing foot's centre now| [m]
    capturable: bool  # xi(T) inside the support after touch-down
    predicted_xi: np.ndarray  # (2,) xi at touch-down


def landing_point(xi_T: np.ndarray, swing_xy: np.ndarray, stance_xy: np.ndarray,
                  max_step_length: float, clearance: float) -> np.ndarray:
    """xi_T moved to within ``max_step_length`` of the swing foot's centre and
    at least ``clearance`` from the stance foot's centre on the swing foot's
    own side (the line through the stance centre normal to their offset), so
    the feet neither cross nor collide."""
    side = swing_xy - stance_xy
    u = side / max(float(np.linalg.norm(side)), 1e-9)
    target = np.array(xi_T, float)
    gap = float((target - stance_xy) @ u)
    if gap < clearance:
        target = target + (clearance - gap) * u
    step = target - swing_xy
    length = float(np.linalg.norm(step))
    if length > max_step_length:
        target = swing_xy + step * (max_step_length / length)
        # the reach limit may bring it back toward the stance foot: keep the side
        gap = float((target - stance_xy) @ u)
        if gap < clearance:
            target = target + (clearance - gap) * u
    return target


def _plan_for(k: int, xi: np.ndarray, feet_xy: list[np.ndarray], omega: float,
              swing_time: float, max_step_length: float, clearance: float,
              margin: float) -> tuple[StepPlan, float]:
    """Foot k's step and how far xi(T) misses the support after touch-down."""
    swing_points = np.asarray(feet_xy[k], float)
    swing_centre = swing_points.mean(axis=0)
    stance_points = np.vstack([f for j, f in enumerate(feet_xy) if j != k])
    stance_centre = stance_points.mean(axis=0)
    r_P = np.array(nearest_point(convex_hull(stance_points), xi))
    xi_T = capture_point_at(xi, r_P, omega, swing_time)
    target = landing_point(xi_T, swing_centre, stance_centre, max_step_length, clearance)
    after = shrink(convex_hull(np.vstack([stance_points,
                                          swing_points - swing_centre + target])), margin)
    miss = outside_distance(xi_T, after)
    return StepPlan(k, target, float(np.linalg.norm(target - swing_centre)), miss <= 1e-9,
                    xi_T), miss


def headroom(k: int, xi: np.ndarray, feet_xy: list[np.ndarray], omega: float,
             swing_time: float, max_step_length: float, clearance: float,
             margin: float = 0.0, most: float = 3.0) -> float:
    """The largest s in [1, most] for which foot k's step still captures
    xi_s = c + s (xi - c), c the centre of the feet (0 when it does not
    capture xi itself): how much further the capture point may still run,
    e.g. while the push that moves it is still on, before that step fails."""
    c = np.vstack(feet_xy).mean(axis=0)

    def captures(scale: float) -> bool:
        return _plan_for(k, c + scale * (xi - c), feet_xy, omega, swing_time,
                         max_step_length, clearance, margin)[0].capturable

    if not captures(1.0):
        return 0.0
    if captures(most):
        return most
    lo, hi = 1.0, most
    for _ in range(14):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if captures(mid) else (lo, mid)
    return lo


def plan_step(xi: np.ndarray, feet_xy: list[np.ndarray], omega: float, swing_time: float,
              max_step_length: float, clearance: float, margin: float = 0.0,
              swing: int | None = None) -> StepPlan:
    """The best single step from the feet's contact points (one (k, 2) array
    per foot): for each choice of swing foot, the CoP waits at the stance
    foot's point nearest xi for ``swing_time``, and the swing foot's centre
    lands at the predicted capture point, within reach and clear of the stance
    foot. The step is capturable when xi(T) lies inside the support polygon
    after touch-down shrunk by ``margin``. The plan leaving xi(T) nearest that
    polygon wins; between capturable ones, the one with the most
    ``headroom`` (a trigger may fire while the push still drives xi); then
    the foot farther from xi swings (the nearer one can carry the CoP).
    ``swing`` fixes the swing foot."""
    best: tuple[tuple[float, float, float], StepPlan] | None = None
    args = (omega, swing_time, max_step_length, clearance, margin)
    for k in range(len(feet_xy)) if swing is None else [swing]:
        plan, miss = _plan_for(k, xi, feet_xy, *args)
        room = 0.0 if swing is not None or miss > 1e-9 else headroom(k, xi, feet_xy, *args)
        distance = -float(np.linalg.norm(np.asarray(feet_xy[k], float).mean(axis=0) - xi))
        key = (round(miss, 6), -round(room, 3), distance)
        if best is None or key < best[0]:
            best = (key, plan)
    assert best is not None, "plan_step needs at least two feet"
    return best[1]
