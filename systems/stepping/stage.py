"""A capture-point step, the paper's way (P4), without inverse kinematics.

When the capture point leaves the support polygon (systems.stepping.planner),
the stance foot's points become the active set and carry all the weight,
the balancer aims the CoM at the stance foot, and the swing foot is driven
by a task-space spring-damper on each of its contact points through their
own Jacobians J_i (``own_jacobian``, from their rows of J_S):

    tau_swing = sum_i J_i^T (K (p_i* - p_i) + D (v_i* - J_i qdot))

along a lift, a swing to the landing point and a set-down, the landing
point re-planned until ``replan_before`` seconds before touch-down. The
damper acts on the error to the targets' own velocity v_i*: damping the
foot's velocity to zero while its target moves makes the spring drag the
leg, and the torque it needs saturates the servos.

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

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import EventStatus, InputPort, LeafSystem, OutputPort

from systems.stepping.planner import capture_point, needs_step, plan_step
from systems.stepping.records import Step, StepSettings, StepState
from systems.stepping.swing import own_jacobian, swing_target_velocities, swing_targets
from systems.stepping.torques import (
    angular_jacobian,
    centre_spring_torques,
    hold_within_cop,
    rotation_between,
    spring_torques,
    stance_hold_torques,
)
from systems.support_polygon import contains, convex_hull

MARKERS = 8  # step_markers: capture point (2), ground z, planned landing (2), swing target (3)


def settled(p_WC: np.ndarray, xi: np.ndarray, p_WS: np.ndarray, tolerance: float) -> bool:
    """The episode is over: the CoM within ``tolerance`` of the centre of
    the contact points and the capture point inside their polygon."""
    centre = p_WS[:, :2].mean(axis=0)
    return (float(np.linalg.norm(p_WC[:2] - centre)) < tolerance
            and contains(convex_hull(p_WS[:, :2]), xi))


def foot_tilt(points: np.ndarray) -> float:
    """Angle [rad] between the normal of the foot's points' best-fit plane and z."""
    centred = points - points.mean(axis=0)
    normal = np.linalg.svd(centred)[2][-1]
    return math.acos(min(1.0, abs(float(normal[2]))))


class StepStage(LeafSystem):
    """Inputs ``com_position``, ``com_velocity``, ``contact_positions``,
    ``contact_jacobian`` (J_S row-major), ``joint_positions``,
    ``joint_velocities``, the support's ``support_active_contacts`` and
    ``support_com_target_weights``, and the CoP clamp's ``desired_gaf`` and
    ``desired_cop`` (the stance hold's budget); outputs ``active_contacts`` and
    ``com_target_weights`` (the support's, overridden while stepping),
    ``swing_torque`` (n, added to the torque mapping's), ``step_markers``
    (what Meshcat draws: see _calc_markers), ``steps`` (the
    steps taken, abstract) and ``steps_refused`` (the times a step was needed
    with the episode's ``max_steps`` spent, abstract)."""

    def __init__(self, feet: list[np.ndarray], num_joints: int, posture_stiffness: np.ndarray,
                 q0: np.ndarray, settings: StepSettings, period: float):
        super().__init__()
        self._feet = [np.asarray(f, int) for f in feet]
        self._alpha = sum(len(f) for f in self._feet)
        self._n = num_joints
        self._K_q = np.asarray(posture_stiffness, float)
        self._q0 = np.asarray(q0, float)
        self._s = settings
        self._period = period
        a, n = self._alpha, num_joints
        self._com_position = self.DeclareVectorInputPort("com_position", 3)
        self._com_velocity = self.DeclareVectorInputPort("com_velocity", 3)
        self._contact_positions = self.DeclareVectorInputPort("contact_positions", 3 * a)
        self._contact_jacobian = self.DeclareVectorInputPort("contact_jacobian", 3 * a * n)
        self._joint_positions = self.DeclareVectorInputPort("joint_positions", n)
        self._joint_velocities = self.DeclareVectorInputPort("joint_velocities", n)
        self._support_active = self.DeclareVectorInputPort("support_active_contacts", a)
        self._support_weights = self.DeclareVectorInputPort("support_com_target_weights", a)
        self._desired_gaf = self.DeclareVectorInputPort("desired_gaf", 3)
        self._desired_cop = self.DeclareVectorInputPort("desired_cop", 3)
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
        self.DeclareVectorOutputPort("step_markers", MARKERS, self._calc_markers)
        self.DeclareAbstractOutputPort(
            "steps", lambda: AbstractValue.Make(()),
            lambda c, out: out.set_value(self._read(c).steps), state_only)
        self.DeclareAbstractOutputPort(
            "steps_refused", lambda: AbstractValue.Make(()),
            lambda c, out: out.set_value(self._read(c).refused), state_only)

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

    def _measure_landed(self, old: StepState, p_WS: np.ndarray) -> StepState:
        """The last step's landed foot: its tilt now and its largest slide."""
        if old.landed is None or not old.steps:
            return old
        last = old.steps[-1]
        points = p_WS[self._feet[last.foot]]
        slide = float(np.max(np.linalg.norm(points[:, :2] - old.landed[:, :2], axis=1)))
        tilt = math.degrees(foot_tilt(points))
        if slide <= last.slide and tilt == last.tilt_deg:
            return old
        last = dataclasses.replace(last, slide=max(slide, last.slide), tilt_deg=tilt)
        return dataclasses.replace(old, steps=old.steps[:-1] + (last,))

    def _stand_tick(self, context, old: StepState, t: float, p_WS, p_WC, v_WC) -> StepState:
        old = self._measure_landed(old, p_WS)
        s = self._s
        omega = self._omega(p_WC, float(p_WS[:, 2].mean()))
        xi = capture_point(p_WC, v_WC, omega)
        outside = needs_step(xi, p_WS[:, :2], s.margin)
        if not math.isnan(old.episode_start) and settled(p_WC, xi, p_WS, s.settle_tolerance):
            old = dataclasses.replace(old, episode_steps=0, episode_start=math.nan)
        if not outside:
            return old
        active = self._support_active.Eval(context) > 0.5
        if not all(active[f].all() for f in self._feet) or len(self._feet) < 2:
            return old  # steps start from full support only
        start = t if math.isnan(old.episode_start) else old.episode_start
        if old.episode_steps >= s.max_steps:  # say so once per episode, do not flail
            if old.refused and old.refused[-1] >= start:
                return old
            return dataclasses.replace(old, episode_start=start, refused=old.refused + (t,))
        # a step of the same episode swings another foot than the last one: the
        # foot that just landed carries the CoP now (and would not land again)
        swing = None
        if old.episode_steps > 0 and old.steps and len(self._feet) == 2:
            swing = 1 - old.steps[-1].foot
        plan = plan_step(xi, self._feet_xy(p_WS), omega, s.swing_time, s.max_step_length,
                         s.clearance, swing=swing)
        stance = self._stance_rows(plan.swing)
        step = Step(t, plan.swing, tuple(float(x) for x in plan.landing), plan.reach,
                    plan.capturable)
        return dataclasses.replace(
            old, swinging=True, foot=plan.swing, t0=t,
            start=p_WS[self._feet[plan.swing]].copy(), landing=plan.landing,
            stance_z=float(p_WS[stance, 2].mean()),
            q_ref=self._joint_positions.Eval(context).copy(), landed=None,
            steps=old.steps + (step,), episode_steps=old.episode_steps + 1,
            episode_start=start, stance_start=p_WS[stance].copy(),
            stance_last=p_WS[stance].copy(), stance_rate=np.zeros(3))

    def _stance_rows(self, swing: int) -> np.ndarray:
        """The contact points' rows of every foot but the swinging one."""
        return np.concatenate([f for k, f in enumerate(self._feet) if k != swing])

    def _swing_tick(self, context, old: StepState, t: float, p_WS, p_WC, v_WC) -> StepState:
        new = self._swing_phase(context, old, t, p_WS, p_WC, v_WC)
        if not new.swinging or self._s.stance_hold != "base":
            return new
        # the stance foot's own turning, so the hold damps the base's, not the foot's
        stance = p_WS[self._stance_rows(new.foot)]
        rate = rotation_between(old.stance_last, stance) / self._period
        return dataclasses.replace(new, stance_last=stance.copy(), stance_rate=rate)

    def _swing_phase(self, context, old: StepState, t: float, p_WS, p_WC, v_WC) -> StepState:
        s = self._s
        elapsed = t - old.t0
        points = p_WS[self._feet[old.foot]]
        if elapsed >= s.min_swing_time and np.all(
                points[:, 2] <= old.stance_z + s.touchdown_height):
            last = dataclasses.replace(old.steps[-1], touchdown_time=t, landed=tuple(
                float(x) for x in points[:, :2].mean(axis=0)),
                tilt_deg=math.degrees(foot_tilt(points)))
            return dataclasses.replace(
                old, swinging=False, foot=-1, start=None, landing=None, stance_start=None,
                stance_last=None, stance_rate=None,
                q_ref=self._joint_positions.Eval(context).copy(), landed=points.copy(),
                steps=old.steps[:-1] + (last,))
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
            stance = self._stance_rows(st.foot)
            J_swing_rows = J_S[self._feet[st.foot]].reshape(-1, self._n)
            J_stance_rows = J_S[stance].reshape(-1, self._n)
            J = own_jacobian(J_swing_rows, J_stance_rows)
            p_WS = self._contact_positions.Eval(context).reshape(-1, 3)
            p = p_WS[self._feet[st.foot]]
            phase = (context.get_time() - st.t0) / s.swing_time
            targets = swing_targets(st.start, st.landing, st.stance_z, phase, s.lift_height,
                                    s.press_depth)
            v_ref = swing_target_velocities(st.start, st.landing, phase, s.lift_height,
                                            s.press_depth, s.swing_time)
            qdot = self._joint_velocities.Eval(context)
            if np.all(np.isfinite(J)) and np.all(np.isfinite(qdot)):
                if s.swing_law == "centre":
                    tau = tau + centre_spring_torques(J, p, targets, v_ref, qdot, s.stiffness,
                                                      s.damping, s.rotation_stiffness,
                                                      s.rotation_damping)
                else:
                    tau = tau + spring_torques(J, p, targets, v_ref, qdot, s.stiffness,
                                               s.damping)
                if s.stance_stiffness > 0.0 or s.stance_damping > 0.0:
                    J_own = own_jacobian(J_stance_rows, J_swing_rows)
                    p_stance = p_WS[stance]
                    J_w = angular_jacobian(J_own, p_stance)
                    dq = self._joint_positions.Eval(context) - st.q_ref
                    if s.stance_hold == "base":
                        tau = tau - J_w.T @ self._base_hold(context, st, J_w, dq, qdot,
                                                            p_stance)
                    else:
                        tau = tau + stance_hold_torques(J_w, dq, qdot, s.stance_stiffness,
                                                        s.stance_damping)
        out.SetFromVector(tau)

    def _base_hold(self, context, st: StepState, J_w: np.ndarray, dq: np.ndarray,
                   qdot: np.ndarray, p_stance: np.ndarray) -> np.ndarray:
        """The "base" hold's moment m on the base: -K theta_B - D w_B, the base's
        turning in the world since the trigger (the stance foot's, less its
        turning relative to the base J_w dq) and its rate, cut to what the
        stance foot's CoP can carry (``hold_within_cop``). A rocking foot is
        then no part of the loop: on its small inertia, damping its rotation
        relative to the base is far too stiff for the control tick."""
        s = self._s
        m = (s.stance_stiffness * (J_w @ dq - rotation_between(st.stance_start, p_stance))
             + s.stance_damping * (J_w @ qdot - st.stance_rate))
        f_P, r_P = self._desired_gaf.Eval(context), self._desired_cop.Eval(context)
        if not (np.all(np.isfinite(f_P)) and np.all(np.isfinite(r_P))):
            return np.zeros(3)
        return hold_within_cop(m, f_P, r_P, p_stance[:, :2], s.hold_margin)

    def _calc_markers(self, context, out) -> None:
        """[xi (2), the ground's z under it, planned landing (2), swing target
        centre (3)], NaN where there is none (no step on)."""
        st = self._read(context)
        p_WS = self._contact_positions.Eval(context).reshape(-1, 3)
        p_WC = self._com_position.Eval(context)
        ground = st.stance_z if st.swinging else float(p_WS[:, 2].mean())
        markers = np.full(MARKERS, np.nan)
        markers[:2] = capture_point(p_WC, self._com_velocity.Eval(context),
                                    self._omega(p_WC, ground))
        markers[2] = ground
        if st.swinging:
            s = self._s
            markers[3:5] = st.landing
            phase = (context.get_time() - st.t0) / s.swing_time
            markers[5:8] = swing_targets(st.start, st.landing, st.stance_z, phase,
                                         s.lift_height, s.press_depth).mean(axis=0)
        out.SetFromVector(markers)

    def get_step_markers_output_port(self) -> OutputPort:
        return self.GetOutputPort("step_markers")

    def get_active_contacts_output_port(self) -> OutputPort:
        return self.GetOutputPort("active_contacts")

    def get_com_target_weights_output_port(self) -> OutputPort:
        return self.GetOutputPort("com_target_weights")

    def get_swing_torque_output_port(self) -> OutputPort:
        return self.GetOutputPort("swing_torque")

    def get_steps_output_port(self) -> OutputPort:
        return self.GetOutputPort("steps")

    def get_steps_refused_output_port(self) -> OutputPort:
        return self.GetOutputPort("steps_refused")

    def get_support_active_contacts_input_port(self) -> InputPort:
        return self.GetInputPort("support_active_contacts")

    def get_support_com_target_weights_input_port(self) -> InputPort:
        return self.GetInputPort("support_com_target_weights")

    def get_desired_gaf_input_port(self) -> InputPort:
        return self.GetInputPort("desired_gaf")

    def get_desired_cop_input_port(self) -> InputPort:
        return self.GetInputPort("desired_cop")
