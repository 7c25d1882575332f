"""A hand brought onto a point of a scene face, without inverse kinematics.

A point H fixed on any body (``p_BH``; which one is the caller's) is driven to
a target T by a Cartesian spring and damper through its own translational
Jacobian ``J_WH`` (3 x n, joint columns, as the step stage drives the swing
foot):

    tau_reach = J_WH^T (sat(K (p_WT - p_WH)) - D v_WH),   |sat(f)| <= f_max

The spring force is cut to ``max_force`` along its own direction, so a far
target does not fling the arm; the damper is not (it only takes energy out).
Gravity is not the reach's job: the whole-body law's -J_C^T f_P already holds
every link up. The target is first the via point ``p_WV = p_WF + c n_W``, the
face point moved by the clearance c along the face's normal (from the face
toward the robot), then, once the hand is within ``via_tolerance`` of it, the
face point ``p_WF``: the hand comes onto the face along its normal instead of
sweeping across it.

Arrival is read from kinematics alone (no force sensing): the hand within
``tolerance`` of the face point and slower than ``speed_tolerance``, for
``dwell`` seconds of ticks in a row. It latches. The contact's load share
then ramps in from the arrival time and out from the release time with the
support schedule's own linear ramp (``ramp_fraction``):

    s(t) = s_max min(r(t; t_arrive, T), 1 - r(t; t_release, T))

continuous in t. Once the share is back to zero the target is the via point
again: the hand lifts off along the normal. A release before arrival gives
the reach up (the via point at once, no share).

The phase is discrete state of the Context (``ReachState``), updated every
control tick: what is decided at one tick acts from the next.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.common.containers import namedview
from pydrake.systems.framework import (
    BasicVector,
    EventStatus,
    InputPort,
    LeafSystem,
    OutputPort,
)

from systems.leaf_utils import GainStage, all_finite
from systems.support_schedule import ramp_fraction

# The reach's discrete state: whether the via point has been passed (0/1),
# when the hand came to rest at the face point (NaN: not at rest) and when it
# arrived (NaN: not yet).
ReachState = namedview("ReachState", ["approached", "settle_start", "arrival_time"])
# The scalar outputs after the torque in the law's ``signals``.
ReachSignals = namedview("ReachSignals", ["arrived", "arrival_time", "load_share", "fault"])


@dataclass(frozen=True, eq=False)
class ReachSettings:
    """A reach onto the face point ``p_WF`` [m] whose face has the normal
    ``n_W`` (from the face toward the robot; normalised here). Gains
    (``stiffness`` [N/m], ``damping`` [N s/m]) are the stage's numeric
    parameters; these are fixed at build."""

    p_WF: np.ndarray  # noqa: N815 (monogram notation)
    n_W: np.ndarray  # noqa: N815
    max_force: float = 60.0  # [N] the spring's saturation
    clearance: float = 0.05  # [m] the via point's height over the face
    via_tolerance: float = 0.02  # [m] the via point counts as reached
    tolerance: float = 0.01  # [m] arrival: distance to the face point
    speed_tolerance: float = 0.02  # [m/s] arrival: the hand's speed
    dwell: float = 0.1  # [s] arrival: both held this long
    share: float = 0.2  # s_max, the share of the weight once ramped in
    ramp: float = 0.5  # [s] the load share's ramps, in and out
    start: float = 0.0  # [s] the reach starts
    release: float = math.inf  # [s] the load share starts ramping out

    def __post_init__(self) -> None:
        p = np.asarray(self.p_WF, dtype=float).reshape(3)
        n = np.asarray(self.n_W, dtype=float).reshape(3)
        norm = float(np.linalg.norm(n))
        if not (all_finite(p) and math.isfinite(norm) and norm > 0.0):
            raise ValueError("the face point and normal must be finite, the normal nonzero")
        scalars = (self.max_force, self.clearance, self.via_tolerance, self.tolerance,
                   self.speed_tolerance, self.dwell, self.share, self.ramp, self.start)
        if not all(math.isfinite(x) and x >= 0.0 for x in scalars):
            raise ValueError("the reach's forces, lengths and times must be finite and >= 0")
        if not self.release >= self.start:
            raise ValueError("the release cannot come before the start")
        object.__setattr__(self, "p_WF", p)
        object.__setattr__(self, "n_W", n / norm)

    @property
    def p_WV(self) -> np.ndarray:  # noqa: N802
        """The via point: the face point moved ``clearance`` along the normal."""
        return self.p_WF + self.clearance * self.n_W


def reach_force(p_WT: np.ndarray, p_WH: np.ndarray, v_WH: np.ndarray, stiffness: float,
                damping: float, max_force: float) -> np.ndarray:
    """sat(K (p_WT - p_WH)) - D v_WH: the spring force cut to ``max_force``
    along its direction, plus the damper."""
    spring = stiffness * (p_WT - p_WH)
    size = math.sqrt(float(spring @ spring))
    if size > max_force:
        spring = spring * (max_force / size)
    return spring - damping * v_WH


def reach_torque(J_WH: np.ndarray, p_WT: np.ndarray, p_WH: np.ndarray, v_WH: np.ndarray,
                 stiffness: float, damping: float, max_force: float) -> np.ndarray:
    """tau_reach = J_WH^T (sat(K (p_WT - p_WH)) - D v_WH), J_WH (3 x n)."""
    return J_WH.T @ reach_force(p_WT, p_WH, v_WH, stiffness, damping, max_force)


def load_share(t: float, t_arrive: float, share: float, ramp: float,
               t_release: float = math.inf) -> float:
    """s_max min(r(t; t_arrive, ramp), 1 - r(t; t_release, ramp)), r the
    support schedule's linear ramp: 0 until arrival (``t_arrive`` NaN: none
    yet), ``share`` after the ramp in, back to 0 over the ramp from the
    release. Continuous in t for ``ramp`` > 0."""
    if not math.isfinite(t_arrive):
        return 0.0
    ramped_in = ramp_fraction(t, t_arrive, ramp)
    ramped_out = 1.0 - ramp_fraction(t, t_release, ramp)
    return share * max(0.0, min(ramped_in, ramped_out))


def initial_reach_state(settings: ReachSettings) -> np.ndarray:
    """No via point to pass when the clearance is zero; not at rest, not arrived."""
    state = ReachState(np.full(len(ReachState.get_fields()), math.nan))
    state.approached = 1.0 if settings.clearance == 0.0 else 0.0
    return np.asarray(state)


def reach_target(state: np.ndarray, t: float, settings: ReachSettings) -> np.ndarray | None:
    """What the hand is aimed at, at t: nothing before the start (None); the
    via point until it is passed; the face point; the via point again once
    the load share has ramped out after the release (or at the release, if it
    came before arrival)."""
    s = settings
    if t < s.start:
        return None
    st = ReachState(state)
    arrived = math.isfinite(st.arrival_time)
    if t >= s.release and (not arrived or t >= s.release + s.ramp):
        return s.p_WV
    return s.p_WF if st.approached > 0.5 else s.p_WV


def reach_update(state: np.ndarray, t: float, p_WH: np.ndarray, v_WH: np.ndarray,
                 settings: ReachSettings) -> np.ndarray:
    """The state after the tick at t (a new array; the same one when nothing
    changes): pass the via point, start or restart the dwell at the face
    point, latch the arrival once at rest for ``dwell``. Non-finite inputs
    restart the dwell and decide nothing."""
    s = settings
    st = ReachState(state)
    if t < s.start or t >= s.release or math.isfinite(st.arrival_time):
        return state
    new = ReachState(np.array(state, dtype=float))
    if not all_finite(p_WH, v_WH):
        new.settle_start = math.nan
    elif st.approached < 0.5:
        if np.linalg.norm(s.p_WV - p_WH) < s.via_tolerance:
            new.approached = 1.0
    elif (np.linalg.norm(s.p_WF - p_WH) < s.tolerance
          and np.linalg.norm(v_WH) < s.speed_tolerance):
        if not math.isfinite(st.settle_start):
            new.settle_start = t
        if t - new.settle_start >= s.dwell:
            new.arrival_time = t
    else:
        new.settle_start = math.nan
    out = np.asarray(new)
    return state if np.array_equal(out, state, equal_nan=True) else out


class ReachLaw(LeafSystem):
    """The reach's law: inputs as ``Reach``'s; output ``signals`` = [tau_reach
    (n); ``ReachSignals``]. The gains are numeric parameters [K (N/m), D
    (N s/m)]; the phase is discrete state (``ReachState``), updated every
    ``period`` from t = 0."""

    def __init__(self, num_joints: int, settings: ReachSettings, stiffness: float,
                 damping: float, period: float):
        super().__init__()
        if not (period > 0.0 and stiffness >= 0.0 and damping >= 0.0):
            raise ValueError("the period must be positive, the gains >= 0")
        self._n = int(num_joints)
        self._settings = settings
        self.gains_index = self.DeclareNumericParameter(BasicVector([stiffness, damping]))
        self._hand_position = self.DeclareVectorInputPort("hand_position", 3)
        self._hand_velocity = self.DeclareVectorInputPort("hand_velocity", 3)
        # J_WH row-major (3 x n), as the kinematics stage passes J_S.
        self._hand_jacobian = self.DeclareVectorInputPort("hand_jacobian", 3 * self._n)
        self.state_index = self.DeclareDiscreteState(initial_reach_state(settings))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        # Depends on the time too (the target's phase, the load share's ramps).
        self.DeclareVectorOutputPort("signals", self._n + len(ReachSignals.get_fields()),
                                     self._calc)

    def _update(self, context, discrete_state) -> EventStatus:
        state = context.get_discrete_state(self.state_index).value()
        new = reach_update(state, context.get_time(), self._hand_position.Eval(context),
                           self._hand_velocity.Eval(context), self._settings)
        if new is state:
            return EventStatus.DidNothing()
        discrete_state.get_mutable_vector(self.state_index).SetFromVector(new)
        return EventStatus.Succeeded()

    def _calc(self, context, output) -> None:
        s = self._settings
        t = context.get_time()
        state = context.get_discrete_state(self.state_index).value()
        st = ReachState(state)
        signals = np.zeros(self._n + len(ReachSignals.get_fields()))
        out = ReachSignals(signals[self._n:])
        out.arrived = 1.0 if math.isfinite(st.arrival_time) else 0.0
        out.arrival_time = st.arrival_time
        out.load_share = load_share(t, st.arrival_time, s.share, s.ramp, s.release)
        p_WH = self._hand_position.Eval(context)
        v_WH = self._hand_velocity.Eval(context)
        J_WH = self._hand_jacobian.Eval(context)
        if not all_finite(p_WH, v_WH, J_WH):
            out.fault = 1.0  # no torque
        elif (p_WT := reach_target(state, t, s)) is not None:
            k, d = context.get_numeric_parameter(self.gains_index).value()
            signals[:self._n] = reach_torque(J_WH.reshape(3, self._n), p_WT, p_WH, v_WH, k, d,
                                             s.max_force)
        output.SetFromVector(signals)


class Reach(GainStage):
    """Inputs ``hand_position`` p_WH (3), ``hand_velocity`` v_WH (3),
    ``hand_jacobian`` J_WH (3 x n row-major, joint columns); outputs
    ``reach_torque`` (n, to add to the torque mapping's), ``arrived`` (0/1,
    latched), ``arrival_time`` [s] (NaN until arrived), ``load_share`` (the
    share of the weight the contact is to carry now) and ``fault`` (1 when an
    input is not finite; no torque then). The gains [K, D] are numeric
    parameters (``get_gains``, ``set_gains``)."""

    def __init__(self, num_joints: int, settings: ReachSettings, stiffness: float = 400.0,
                 damping: float = 40.0, period: float = 1e-3):
        outputs = {"reach_torque": int(num_joints)}
        outputs.update(dict.fromkeys(ReachSignals.get_fields(), 1))
        super().__init__("reach_law", ReachLaw(num_joints, settings, stiffness, damping,
                                               period), outputs)

    def state(self, context) -> np.ndarray:
        """The law's discrete state (``ReachState``) in this stage's ``context``."""
        law_context = self.GetSubsystemContext(self.law, context)
        return law_context.get_discrete_state(self.law.state_index).value().copy()

    def get_hand_position_input_port(self) -> InputPort:
        return self.GetInputPort("hand_position")

    def get_hand_velocity_input_port(self) -> InputPort:
        return self.GetInputPort("hand_velocity")

    def get_hand_jacobian_input_port(self) -> InputPort:
        return self.GetInputPort("hand_jacobian")

    def get_reach_torque_output_port(self) -> OutputPort:
        return self.GetOutputPort("reach_torque")

    def get_arrived_output_port(self) -> OutputPort:
        return self.GetOutputPort("arrived")

    def get_arrival_time_output_port(self) -> OutputPort:
        return self.GetOutputPort("arrival_time")

    def get_load_share_output_port(self) -> OutputPort:
        return self.GetOutputPort("load_share")

    def get_fault_output_port(self) -> OutputPort:
        return self.GetOutputPort("fault")
