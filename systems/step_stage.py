"""A capture-point step, the paper's way (P4), without inverse kinematics.

When the capture point leaves the support polygon (systems.step_planner),
the stance foot's points become the active set and carry all the weight,
the balancer aims the CoM at the stance foot, and the swing foot is driven
by a task-space spring-damper on each of its contact points through their
own Jacobians J_i (``own_jacobian``, from their rows of J_S):

    tau_swing = sum_i J_i^T (K (p_i* - p_i) - D J_i qdot)

along a lift, a swing to the landing point and a set-down, the landing
point re-planned until ``replan_before`` seconds before touch-down.

Gravity is compensated once: the swing foot's rows of J_S stay in the
torque mapping, but its points are inactive and carry f = 0, while the
stance points' rows, d(r_S - r_C)/dq, have -J_C columns on the swing leg's
joints, so -J_C^T f_P (the stance force, about the weight) already holds the
swing leg up; tau_swing adds only the spring-damper.

Touch-down is read from kinematics alone (every swing point within
``touchdown_height`` of the stance foot's height, past the swing's middle):
the foot's points become active again, the balancer aims at the centre of
both feet (the support's own weights over the moved points), and the
posture springs' reference moves to the posture at touch-down, by adding
K_q (q_td - q_0) to the torque mapping's -K_q (q - q_0). During the swing
that reference is the posture at the trigger.

The phase lives in the Context's abstract state, updated every control tick.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import EventStatus, InputPort, LeafSystem, OutputPort

from systems.step_planner import capture_point, needs_step, plan_step


@dataclass(frozen=True)
class StepSettings:
    margin: float = 0.0  # [m] inward margin of the support polygon for the trigger
    max_step_length: float = 0.45  # [m] reach of the swing foot's centre
    swing_time: float = 0.2  # [s] trigger to touch-down
    max_steps: int = 1
    clearance: float = 0.15  # [m] swing foot centre outboard of the stance foot's
    lift_height: float = 0.06  # [m] of the swing foot at mid-swing
    replan_before: float = 0.1  # [s] before touch-down the landing point stays put
    stiffness: float = 15000.0  # [N/m] per swing point
    damping: float = 424.0  # [N s/m] per swing point
    touchdown_height: float = 0.004  # [m] above the stance foot's points
    press_depth: float = 0.01  # [m] the target sinks below the ground after the swing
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


def swing_targets(start: np.ndarray, landing: np.ndarray, stance_z: float, s: float,
                  lift: float, press: float) -> np.ndarray:
    """The swing points' targets at phase s = t / swing_time: the footprint
    moves with a smooth blend to the landing point by s = 0.8, lifted by
    lift sin(pi s) (lift, set-down), then pressed ``press`` below the ground."""
    shift = np.append(landing - start[:, :2].mean(axis=0), 0.0)
    b = min(1.0, max(0.0, s / 0.8))
    blend = b * b * (3.0 - 2.0 * b)
    targets = start + blend * shift
    ground = stance_z + (start[:, 2] - start[:, 2].mean())  # keep the footprint's shape
    z = lift * math.sin(math.pi * s) if s < 1.0 else -press * min(1.0, (s - 1.0) / 0.2)
    targets[:, 2] = ground + z
    return targets


def own_jacobian(J_swing: np.ndarray, J_stance: np.ndarray) -> np.ndarray:
    """The swing points' own translational Jacobians (3k x n) from rows of
    J_S = d(r_S - r_C)/dq: on every joint a point moves with, the swing
    points' columns differ from one another (each sits elsewhere on the
    foot); on those, the stance points' columns are -J_C alone (their foot
    does not move with the swing leg), so J_swing - J_stance leaves J_WS.
    Every other column is zero: the spring moves the swing leg only, not
    the CoM through the trunk and arms."""
    rows = J_swing.reshape(-1, 3, J_swing.shape[1])
    moves = np.abs(rows - rows.mean(axis=0)).max(axis=(0, 1)) > 1e-9
    stance = J_stance.reshape(-1, 3, J_stance.shape[1]).mean(axis=0)
    own = np.zeros_like(rows)
    own[:, :, moves] = rows[:, :, moves] - stance[np.newaxis, :, moves]
    return own.reshape(J_swing.shape)


def spring_torques(J: np.ndarray, p: np.ndarray, targets: np.ndarray, qdot: np.ndarray,
                   k: float, d: float) -> np.ndarray:
    """sum_i J_i^T (K (p_i* - p_i) - D J_i qdot), J stacked (3k x n)."""
    f = k * (targets - p).reshape(-1) - d * (J @ qdot)
    return J.T @ f


def foot_tilt(points: np.ndarray) -> float:
    """Angle [rad] between the normal of the foot's points' best-fit plane and z."""
    centred = points - points.mean(axis=0)
    normal = np.linalg.svd(centred)[2][-1]
    return math.acos(min(1.0, abs(float(normal[2]))))


class StepStage(LeafSystem):
    """Inputs ``com_position``, ``com_velocity``, ``contact_positions``,
    ``contact_jacobian`` (J_S row-major), ``joint_positions``,
    ``joint_velocities``, and the support's ``support_active_contacts`` and
    ``support_com_target_weights``; outputs ``active_contacts`` and
    ``com_target_weights`` (the support's, overridden while stepping),
    ``swing_torque`` (n, added to the torque mapping's) and ``steps`` (the
    steps taken, abstract)."""

    def __init__(self, feet: list[np.ndarray], num_joints: int, posture_stiffness: np.ndarray,
                 q0: np.ndarray, settings: StepSettings, period: float):
        super().__init__()
        self._feet = [np.asarray(f, int) for f in feet]
        self._alpha = sum(len(f) for f in self._feet)
        self._n = num_joints
        self._K_q = np.asarray(posture_stiffness, float)
        self._q0 = np.asarray(q0, float)
        self._s = settings
        a, n = self._alpha, num_joints
        self._com_position = self.DeclareVectorInputPort("com_position", 3)
        self._com_velocity = self.DeclareVectorInputPort("com_velocity", 3)
        self._contact_positions = self.DeclareVectorInputPort("contact_positions", 3 * a)
        self._contact_jacobian = self.DeclareVectorInputPort("contact_jacobian", 3 * a * n)
        self._joint_positions = self.DeclareVectorInputPort("joint_positions", n)
        self._joint_velocities = self.DeclareVectorInputPort("joint_velocities", n)
        self._support_active = self.DeclareVectorInputPort("support_active_contacts", a)
        self._support_weights = self.DeclareVectorInputPort("support_com_target_weights", a)
        self._state = self.DeclareAbstractState(AbstractValue.Make(StepState()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._tick)
        state_only = {self.abstract_state_ticket(self._state)}
        self.DeclareVectorOutputPort(
            "active_contacts", a, self._calc_active,
            state_only | {self._support_active.ticket()})
        self.DeclareVectorOutputPort(
            "com_target_weights", a, self._calc_weights,
            state_only | {self._support_weights.ticket()})
        self.DeclareVectorOutputPort("swing_torque", n, self._calc_torque)
        self.DeclareAbstractOutputPort(
            "steps", lambda: AbstractValue.Make(()),
            lambda c, out: out.set_value(self._read(c).steps), state_only)

    def _read(self, context) -> StepState:
        return context.get_abstract_state(self._state).get_value()

    def _feet_xy(self, p_WS: np.ndarray) -> list[np.ndarray]:
        return [p_WS[f, :2] for f in self._feet]

    def _tick(self, context, state) -> EventStatus:
        old = self._read(context)
        t = context.get_time()
        p_WS = self._contact_positions.Eval(context).reshape(-1, 3)
        p_WC = self._com_position.Eval(context)
        v_WC = self._com_velocity.Eval(context)
        if not (np.all(np.isfinite(p_WS)) and np.all(np.isfinite(p_WC))
                and np.all(np.isfinite(v_WC))):
            return EventStatus.DidNothing()
        tick = self._swing_tick if old.swinging else self._stand_tick
        new = tick(context, old, t, p_WS, p_WC, v_WC)
        if new is old:
            return EventStatus.DidNothing()
        state.get_mutable_abstract_state(self._state).set_value(new)
        return EventStatus.Succeeded()

    def _omega(self, p_WC: np.ndarray, ground_z: float) -> float:
        return math.sqrt(self._s.gravity / max(p_WC[2] - ground_z, 1e-3))

    def _stand_tick(self, context, old: StepState, t: float, p_WS, p_WC, v_WC) -> StepState:
        if old.landed is not None and old.steps:  # measure the landed foot
            last = old.steps[-1]
            points = p_WS[self._feet[last.foot]]
            slide = float(np.max(np.linalg.norm(points[:, :2] - old.landed[:, :2], axis=1)))
            tilt = math.degrees(foot_tilt(points))
            if slide > last.slide or tilt != last.tilt_deg:
                last = dataclasses.replace(last, slide=max(slide, last.slide), tilt_deg=tilt)
                old = dataclasses.replace(old, steps=old.steps[:-1] + (last,))
        if len(old.steps) >= self._s.max_steps:
            return old
        active = self._support_active.Eval(context) > 0.5
        if not all(active[f].all() for f in self._feet) or len(self._feet) < 2:
            return old  # steps start from full support only
        omega = self._omega(p_WC, float(p_WS[:, 2].mean()))
        xi = capture_point(p_WC, v_WC, omega)
        if not needs_step(xi, p_WS[:, :2], self._s.margin):
            return old
        s = self._s
        plan = plan_step(xi, self._feet_xy(p_WS), omega, s.swing_time, s.max_step_length,
                         s.clearance)
        stance = np.concatenate([f for k, f in enumerate(self._feet) if k != plan.swing])
        step = Step(t, plan.swing, tuple(float(x) for x in plan.landing), plan.reach,
                    plan.capturable)
        return StepState(True, plan.swing, t, p_WS[self._feet[plan.swing]].copy(),
                         plan.landing, float(p_WS[stance, 2].mean()),
                         self._joint_positions.Eval(context).copy(), None,
                         old.steps + (step,))

    def _swing_tick(self, context, old: StepState, t: float, p_WS, p_WC, v_WC) -> StepState:
        s = self._s
        elapsed = t - old.t0
        points = p_WS[self._feet[old.foot]]
        if elapsed >= 0.5 * s.swing_time and np.all(
                points[:, 2] <= old.stance_z + s.touchdown_height):
            last = dataclasses.replace(old.steps[-1], touchdown_time=t, landed=tuple(
                float(x) for x in points[:, :2].mean(axis=0)),
                tilt_deg=math.degrees(foot_tilt(points)))
            return StepState(False, -1, old.t0, None, None, old.stance_z,
                             self._joint_positions.Eval(context).copy(), points.copy(),
                             old.steps[:-1] + (last,))
        if elapsed < s.swing_time - s.replan_before:
            omega = self._omega(p_WC, old.stance_z)
            xi = capture_point(p_WC, v_WC, omega)
            feet = self._feet_xy(p_WS)
            feet[old.foot] = old.start[:, :2]  # plan from where the foot took off
            plan = plan_step(xi, feet, omega, s.swing_time - elapsed, s.max_step_length,
                             s.clearance, swing=old.foot)
            step = dataclasses.replace(old.steps[-1], landing=tuple(
                float(x) for x in plan.landing), reach=plan.reach, capturable=plan.capturable)
            return dataclasses.replace(old, landing=plan.landing,
                                       steps=old.steps[:-1] + (step,))
        return old

    def _calc_active(self, context, out) -> None:
        st = self._read(context)
        active = self._support_active.Eval(context)
        if st.swinging:
            active = active.copy()
            active[self._feet[st.foot]] = 0.0
        out.SetFromVector(active)

    def _calc_weights(self, context, out) -> None:
        st = self._read(context)
        if not st.swinging:
            out.SetFromVector(self._support_weights.Eval(context))
            return
        weights = np.zeros(self._alpha)
        for k, f in enumerate(self._feet):
            if k != st.foot:
                weights[f] = 1.0
        out.SetFromVector(weights)

    def _calc_torque(self, context, out) -> None:
        st = self._read(context)
        if st.q_ref is None:
            out.SetFromVector(np.zeros(self._n))
            return
        tau = self._K_q * (st.q_ref - self._q0)  # moves the posture springs' reference
        if st.swinging:
            s = self._s
            J_S = self._contact_jacobian.Eval(context).reshape(self._alpha, 3, self._n)
            stance = np.concatenate([f for k, f in enumerate(self._feet) if k != st.foot])
            J = own_jacobian(J_S[self._feet[st.foot]].reshape(-1, self._n),
                             J_S[stance].reshape(-1, self._n))
            p = self._contact_positions.Eval(context).reshape(-1, 3)[self._feet[st.foot]]
            phase = (context.get_time() - st.t0) / s.swing_time
            targets = swing_targets(st.start, st.landing, st.stance_z, phase, s.lift_height,
                                    s.press_depth)
            qdot = self._joint_velocities.Eval(context)
            if np.all(np.isfinite(J)) and np.all(np.isfinite(qdot)):
                tau = tau + spring_torques(J, p, targets, qdot, s.stiffness, s.damping)
        out.SetFromVector(tau)

    def get_active_contacts_output_port(self) -> OutputPort:
        return self.GetOutputPort("active_contacts")

    def get_com_target_weights_output_port(self) -> OutputPort:
        return self.GetOutputPort("com_target_weights")

    def get_swing_torque_output_port(self) -> OutputPort:
        return self.GetOutputPort("swing_torque")

    def get_steps_output_port(self) -> OutputPort:
        return self.GetOutputPort("steps")

    def get_support_active_contacts_input_port(self) -> InputPort:
        return self.GetInputPort("support_active_contacts")

    def get_support_com_target_weights_input_port(self) -> InputPort:
        return self.GetInputPort("support_com_target_weights")
