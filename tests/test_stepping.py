"""The step stage: the swing foot's own Jacobian, its targets, the active set
it overrides, and the step_push scenario with stepping on and off."""

from __future__ import annotations

import dataclasses
import logging
import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from hyon.commands.recovery_map import standing_geometry
from hyon.measure.report import steps_lines
from hyon.scenario.controller_config import SteppingConfig
from hyon.scenario.loading import load_scenario
from hyon.sim.build import make_assembly
from hyon.sim.run import run
from hyon.sim.stepping import swing_damping_ratios
from systems.stepping.records import StepSettings
from systems.stepping.stage import StepStage, angular_jacobian, settled, stance_hold_torques
from systems.stepping.swing import own_jacobian, swing_target_velocities, swing_targets
from systems.stepping.torques import (
    centre_spring_torques,
    hold_within_cop,
    rotation_between,
    spring_torques,
)
from tests.conftest import NEEDS_ROBOTS, SCENARIOS, installed, scenario

# Two feet of four points (as in tests/test_support.py), CoM 0.88 m up.
FEET = np.array([[x, y, 0.0] for y0 in (0.1, -0.1) for x in (0.15, -0.07)
                 for y in (y0 + 0.05, y0 - 0.05)])
LEFT, RIGHT = np.arange(4), np.arange(4, 8)


def test_own_jacobian_keeps_the_swing_legs_columns_without_the_com_part():
    """Joints: 0 moves the swing foot (each point differently), 1 the stance
    foot, 2 neither (a trunk joint): J_S = J_WS - J_C on every column."""
    rng = np.random.default_rng(0)
    J_WS_swing = np.zeros((12, 3))
    J_WS_swing[:, 0] = rng.normal(size=12)
    J_WS_stance = np.zeros((12, 3))
    J_WS_stance[:, 1] = rng.normal(size=12)
    J_C = rng.normal(size=(3, 3))
    J_swing = J_WS_swing - np.tile(J_C, (4, 1))
    J_stance = J_WS_stance - np.tile(J_C, (4, 1))
    own = own_jacobian(J_swing, J_stance)
    assert own[:, 0] == pytest.approx(J_WS_swing[:, 0])
    assert np.all(own[:, 1:] == 0.0)


def test_swing_targets_lift_move_and_press_the_footprint():
    start = FEET[LEFT]
    landing = np.array([0.3, 0.1])
    shift = landing - start[:, :2].mean(axis=0)
    at = {s: swing_targets(start, landing, 0.0, s, 0.06, 0.01) for s in (0.0, 0.5, 0.8, 1.2)}
    assert at[0.0] == pytest.approx(start)
    assert at[0.5][:, 2] == pytest.approx(0.06)  # lifted at mid-swing
    assert at[0.8][:, :2] == pytest.approx(start[:, :2] + shift)  # over the landing point
    assert at[1.2][:, 2] == pytest.approx(-0.01)  # pressed below the ground
    # the footprint keeps its shape throughout
    for targets in at.values():
        assert targets[:, :2] - targets[:, :2].mean(axis=0) == pytest.approx(
            start[:, :2] - start[:, :2].mean(axis=0))


def _stage_context(com_velocity, settings: StepSettings | None = None):
    n = 2
    stage = StepStage([LEFT, RIGHT], n, np.zeros(n), np.zeros(n), settings or StepSettings(),
                      0.001)
    context = stage.CreateDefaultContext()
    fixed = {"com_position": [0.04, 0.0, 0.88], "com_velocity": com_velocity,
             "contact_positions": FEET.reshape(-1), "contact_jacobian": np.zeros(24 * n),
             "joint_positions": np.zeros(n), "joint_velocities": np.zeros(n),
             "support_active_contacts": np.ones(8), "support_com_target_weights": np.ones(8)}
    for name, value in fixed.items():
        stage.GetInputPort(name).FixValue(context, value)
    return stage, context


def _tick(stage, context, until: float = 0.0015):
    """Control ticks from t = 0 (two by default) with the inputs held."""
    simulator = Simulator(stage, context)
    simulator.AdvanceTo(until)


def test_stage_passes_the_support_through_until_the_capture_point_leaves_it():
    stage, context = _stage_context([0.1, 0.0, 0.0])  # xi 0.03 m ahead of the CoM
    _tick(stage, context)
    assert np.all(stage.GetOutputPort("active_contacts").Eval(context) == 1.0)
    assert stage.GetOutputPort("steps").Eval(context) == ()
    stage, context = _stage_context([0.6, 0.0, 0.0])  # xi 0.18 m ahead: past the toes
    _tick(stage, context)
    steps = stage.GetOutputPort("steps").Eval(context)
    assert len(steps) == 1
    active = stage.GetOutputPort("active_contacts").Eval(context)
    weights = stage.GetOutputPort("com_target_weights").Eval(context)
    swing = LEFT if steps[0].foot == 0 else RIGHT
    assert np.all(active[swing] == 0.0) and active.sum() == 4.0
    assert np.all(weights[swing] == 0.0) and weights.sum() == 4.0  # aim at the stance foot
    assert steps[0].landing[0] > 0.15 and steps[0].reach <= StepSettings().max_step_length


def test_stage_markers_show_the_capture_point_and_the_step_only_while_it_swings():
    stage, context = _stage_context([0.1, 0.0, 0.0])
    _tick(stage, context)
    markers = stage.GetOutputPort("step_markers").Eval(context)
    assert markers[:2] == pytest.approx([0.04 + 0.1 / np.sqrt(9.81 / 0.88), 0.0])
    assert markers[2] == 0.0  # on the ground
    assert np.all(np.isnan(markers[3:]))  # no step: no footstep, no swing target
    stage, context = _stage_context([0.6, 0.0, 0.0])
    _tick(stage, context)
    (step,) = stage.GetOutputPort("steps").Eval(context)
    markers = stage.GetOutputPort("step_markers").Eval(context)
    assert markers[3:5] == pytest.approx(step.landing)
    start = FEET[LEFT if step.foot == 0 else RIGHT]
    # at the start of the swing the target is where the foot took off
    assert markers[5:7] == pytest.approx(start[:, :2].mean(axis=0), abs=0.01)


def test_episode_takes_at_most_max_steps_then_says_no_step():
    """The capture point held outside (the inputs do not move): the first
    step lands at once (the points are on the ground) after min_swing_time;
    then, with max_steps 1, the stage records the refusal once and takes no
    second step; with max_steps 2 it takes one more."""
    for max_steps in (1, 2):
        settings = StepSettings(max_steps=max_steps, swing_time=0.02, min_swing_time=0.01)
        stage, context = _stage_context([0.6, 0.0, 0.0], settings)
        _tick(stage, context, 0.1)
        steps = stage.GetOutputPort("steps").Eval(context)
        refused = stage.GetOutputPort("steps_refused").Eval(context)
        assert len(steps) == max_steps
        if max_steps == 2:  # the landed foot carries the CoP: the other foot swings
            assert steps[1].foot != steps[0].foot
        for s in steps:  # each touches down min_swing_time after its trigger, no sooner
            assert s.touchdown_time == pytest.approx(s.time + 0.01)
        assert len(refused) == 1 and refused[0] > steps[-1].touchdown_time


def test_settled_needs_the_com_near_the_centre_and_the_capture_point_inside():
    centre = FEET[:, :2].mean(axis=0)
    com = np.append(centre + [0.004, 0.0], 0.88)
    assert settled(com, centre, FEET, 0.005)
    assert not settled(np.append(centre + [0.006, 0.0], 0.88), centre, FEET, 0.005)
    assert not settled(com, np.array([0.3, 0.0]), FEET, 0.005)  # still moving out


def test_stance_hold_turns_the_base_back_through_the_stance_leg():
    """The foot's angular Jacobian from its points' own Jacobians is exact for
    a rigid foot; the torque opposes a relative rotation and its rate, and
    leaves alone joint motions that do not turn the foot."""
    rng = np.random.default_rng(2)
    p = FEET[LEFT]
    J_v, J_w = rng.normal(size=(3, 5)), rng.normal(size=(3, 5))
    J_points = np.vstack([J_v - np.cross(p_i, J_w.T).T for p_i in p])  # v + w x p_i
    assert angular_jacobian(J_points, p) == pytest.approx(J_w, abs=1e-12)
    zero = np.zeros(5)
    dq = np.linalg.pinv(J_w) @ np.array([0.0, 0.1, 0.0])  # a pitch of the foot
    tau = stance_hold_torques(J_w, dq, zero, 300.0, 60.0)
    assert tau @ dq < 0.0
    assert J_w @ tau == pytest.approx(-300.0 * (J_w @ J_w.T) @ np.array([0.0, 0.1, 0.0]))
    null = np.linalg.svd(J_w)[2][-1]  # turns nothing
    assert stance_hold_torques(J_w, null, null, 300.0, 60.0) == pytest.approx(zero, abs=1e-9)
    assert stance_hold_torques(J_w, zero, dq, 300.0, 60.0) @ dq < 0.0  # damping


def _rigid_points_jacobian(rng, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Own Jacobians (3k x 5) of rigid points p: v_i = J_v qdot + w x p_i."""
    J_v, J_w = rng.normal(size=(3, 5)), rng.normal(size=(3, 5))
    return np.vstack([J_v - np.cross(p_i, J_w.T).T for p_i in p]), J_v, J_w


def test_scenario_defaults_are_the_stages():
    """Every stepping key the stage takes has the stage's default: stepping
    on with no other key runs the stage's own settings (the new laws off)."""
    config = dataclasses.asdict(SteppingConfig())
    for f in dataclasses.fields(StepSettings):
        if f.name in config:
            assert config[f.name] == getattr(StepSettings(), f.name), f.name
    assert StepSettings().swing_law == "points" and StepSettings().stance_hold == "relative"


def test_rotation_between_recovers_a_small_turn_of_rigid_points():
    p = FEET[LEFT] + [0.0, 0.0, 0.07]
    theta = np.array([0.002, -0.003, 0.001])
    turned = p + np.cross(theta, p - p.mean(axis=0)) + [0.01, 0.0, 0.0]
    assert rotation_between(p, turned) == pytest.approx(theta, abs=1e-12)


def test_centre_law_is_the_points_law_for_a_shift_and_turns_the_foot_with_its_own_gains():
    """A shift of the footprint: the centre law's torque is the per-point
    springs' (their resultant acts at the centre). A turn about the centre:
    the per-point springs give K sum r_i^2-like torques, the centre law
    J_w^T K_r theta alone."""
    rng = np.random.default_rng(3)
    p = FEET[LEFT] + [0.0, 0.0, 0.07]
    J, J_v, J_w = _rigid_points_jacobian(rng, p)
    zero, still = np.zeros(5), np.zeros_like(p)
    shift = p + [0.02, -0.01, 0.03]
    assert centre_spring_torques(J, p, shift, still, zero, 15000.0, 100.0, 300.0, 2.0) == \
        pytest.approx(spring_torques(J, p, shift, still, zero, 15000.0, 0.0))
    theta = np.array([0.0, 0.01, 0.0])
    turned = p + np.cross(theta, p - p.mean(axis=0))
    assert centre_spring_torques(J, p, turned, still, zero, 15000.0, 100.0, 300.0, 2.0) == \
        pytest.approx(J_w.T @ (300.0 * theta), rel=1e-9, abs=1e-9)
    qdot = rng.normal(size=5)  # damping: the centre's velocity and the foot's rate
    J_c = J.reshape(4, 3, 5).mean(axis=0)
    assert centre_spring_torques(J, p, p, still, qdot, 0.0, 100.0, 0.0, 2.0) == \
        pytest.approx(-4 * 100.0 * J_c.T @ (J_c @ qdot) - 2.0 * J_w.T @ (J_w @ qdot))


def test_swing_dampers_act_on_the_error_to_the_targets_velocity():
    """A foot moving with its targets (p = p*, J qdot = v*) gets no torque from
    either law; a still foot under moving targets is pulled along them."""
    rng = np.random.default_rng(5)
    p = FEET[LEFT] + [0.0, 0.0, 0.07]
    J, _, J_w = _rigid_points_jacobian(rng, p)
    qdot = np.linalg.svd(J_w)[2][-1]  # the foot translates without turning
    v_ref = (J @ qdot).reshape(4, 3)
    assert np.ptp(v_ref, axis=0) == pytest.approx(np.zeros(3), abs=1e-12)
    assert np.linalg.norm(v_ref[0]) > 0.1
    for torque in (spring_torques(J, p, p, v_ref, qdot, 15000.0, 150.0),
                   centre_spring_torques(J, p, p, v_ref, qdot, 15000.0, 150.0, 300.0, 2.0)):
        assert torque == pytest.approx(np.zeros(5), abs=1e-9)
    assert spring_torques(J, p, p, v_ref, np.zeros(5), 0.0, 150.0) == \
        pytest.approx(J.T @ (150.0 * v_ref.reshape(-1)))


def test_swing_target_velocities_are_the_targets_rate():
    """Central differences of swing_targets through the lift, the move, the
    set-down and the press, against the analytic rate."""
    start, landing, T = FEET[LEFT], np.array([0.3, 0.1]), 0.2
    h = 1e-6
    for s in (0.05, 0.3, 0.5, 0.79, 0.9, 1.1):
        numeric = (swing_targets(start, landing, 0.0, s + h, 0.06, 0.01)
                   - swing_targets(start, landing, 0.0, s - h, 0.06, 0.01)) / (2 * h * T)
        assert swing_target_velocities(start, landing, s, 0.06, 0.01, T) == \
            pytest.approx(numeric, rel=1e-6, abs=1e-6), s
    assert swing_target_velocities(start, landing, 1.3, 0.06, 0.01, T) == \
        pytest.approx(np.zeros((4, 3)))


def test_hold_within_cop_keeps_what_the_stance_foot_can_carry_and_cuts_the_rest():
    """m on the base; the ground gives the foot m back, moving the CoP of f_P
    by (m_y, -m_x) / f_Pz. Within the foot shrunk by the margin it stays;
    past the edge its roll and pitch are scaled to the edge, its yaw kept."""
    foot = FEET[RIGHT][:, :2]  # x in [-0.07, 0.15], y in [-0.15, -0.05]
    f_P = np.array([0.0, 0.0, -900.0])
    r_P = np.array([0.04, -0.1, 0.0])
    small = np.array([4.5, 9.0, 2.0])  # CoP moves by (-0.01, 0.005)
    assert hold_within_cop(small, f_P, r_P, foot, 0.01) == pytest.approx(small)
    big = np.array([0.0, -180.0, 5.0])  # would move the CoP 0.2 m forward
    cut = hold_within_cop(big, f_P, r_P, foot, 0.01)
    assert cut[2] == 5.0 and cut[0] == 0.0
    assert r_P[0] + cut[1] / f_P[2] == pytest.approx(0.15 - 0.01)  # at the shrunk toe
    # an edge CoP already: nothing outward is left, inward is all kept
    toe = np.array([0.14, -0.1, 0.0])
    assert hold_within_cop(big, f_P, toe, foot, 0.01)[:2] == pytest.approx([0.0, 0.0])
    assert hold_within_cop(-big, f_P, toe, foot, 0.01) == pytest.approx(-big)


def test_swing_dampers_within_the_tick_on_the_shipped_and_g1_feet(caplog):
    """D_rot dt / I of the per-point swing dampers about the ankle joint that
    carries each foot: the defaults on the shipped humanoid and the G1
    scenario's own are under 2 (explicit damping's limit at the tick), and
    the former default 424 N s/m gets a note naming the foot and the limit."""
    worst = {}
    for name, base in (("step_push.yaml", SCENARIOS),
                       ("g1_step_push.yaml", SCENARIOS / "robots")):
        if name.startswith("g1") and not installed("example-robot-data"):
            continue
        for text in ("{}", "{controller: {stepping: {damping: 424.0}}}"):
            loaded = load_scenario(base / name, text)
            caplog.clear()
            with caplog.at_level(logging.INFO, logger="hyon"):
                assembly = make_assembly(loaded, base, name)
            notes = [r.getMessage() for r in caplog.records if "D dt / I" in r.getMessage()]
            c, robot = loaded.controller, assembly.robot
            ratios = swing_damping_ratios(assembly.plant, robot.instance, robot.contact_sets,
                                          c.stepping.damping, c.period)
            assert len(ratios) == 2
            worst[name, text] = max(r[2] for r in ratios)
            assert (worst[name, text] >= 2.0) == bool(notes), (name, text)
    assert worst["step_push.yaml", "{}"] == pytest.approx(1.0, abs=0.05)
    assert worst["step_push.yaml", "{controller: {stepping: {damping: 424.0}}}"] > 4.0
    if ("g1_step_push.yaml", "{}") in worst:
        assert worst["g1_step_push.yaml", "{}"] < 1.0


def test_step_push_falls_without_the_step_and_recovers_with_one():
    runs = {}
    for on in (False, True):
        text = f"{{controller: {{stepping: {{enabled: {str(on).lower()}}}}}}}"
        runs[on] = run(scenario=scenario("step_push.yaml", text), base_dir=SCENARIOS,
                       where="step_push.yaml", progress=False).report
    assert runs[False]["fell"]
    report = runs[True]
    assert not report["fell"]
    (step,) = report["steps"]
    assert report["steps_refused_s"] == []
    assert step["capturable"] and step["landing_xy_m"][0] > 0.15
    assert step["tilt_deg"] < 2.0  # the landed foot flat
    assert step["slide_m"] < 0.005  # and not sliding after touch-down
    assert report["sim_time_s"] - step["touchdown_time_s"] >= 2.0  # standing 2 s after
    assert report["final_com_horizontal_error_m"] < 0.005  # the CoM settled


def test_base_hold_keeps_the_stance_foot_loaded_through_the_swing():
    """step_push with the hold on the base's turning in the world, cut to the
    stance foot's CoP, and the swing foot's centre law: the stance foot's
    measured vertical force stays above a fifth of the weight from just
    after the trigger to touch-down (with the default relative hold it
    falls to 0 N: the foot rocks on its edge, docs/sweeps.md)."""
    text = ("{duration: 1.0, controller: {stepping: {swing_law: centre, stance_hold: base, "
            "damping: 100.0, stance_damping: 0.0}}}")
    result = run(scenario=scenario("step_push.yaml", text), base_dir=SCENARIOS,
                 where="step_push.yaml", progress=False, drop_chunks=False)
    report, log = result.report, result.log
    assert not report["fell"]
    (step,) = report["steps"]
    stance = "right_foot" if step["foot"] == "left_foot" else "left_foot"
    swing = (log.t > step["time_s"] + 0.02) & (log.t < step["touchdown_time_s"])
    assert np.ptp(log.t[swing]) > 0.2 and swing.sum() > 100  # the swing, sampled
    weight = result.assembly.mass * 9.81
    assert log[f"fz_measured.{stance}"][swing].min() > 0.2 * weight
    assert step["tilt_deg"] < 2.0


def _pushed(name: str, impulse: float, direction_deg: float, stepping: bool,
            base_dir=SCENARIOS, duration: float = 3.0) -> dict:
    a = math.radians(direction_deg)
    force = [impulse / 0.1 * math.cos(a), impulse / 0.1 * math.sin(a), 0.0]
    on = str(stepping).lower()
    text = (f"{{duration: {duration}, controller: {{stepping: {{enabled: {on}}}}}, "
            f"pushes: [{{body: pelvis, force: {force}, start: 0.5, duration: 0.1}}]}}")
    return run(scenario=load_scenario(base_dir / name, text), base_dir=base_dir, where=name,
               progress=False).report


def test_pushes_of_80_percent_of_the_bound_never_step():
    """80 % of m omega d, forward and diagonally (the robot is mirror
    symmetric): no step, and the run is the standing one to the last digit
    (the stage adds exactly zero until it triggers). 2 s: from 1.5 s on the
    capture point of these runs stays within 7 mm of the support's centre
    (measured to 3 s), far from a trigger 3 cm outside the polygon."""
    geometry = standing_geometry(scenario("hip_push.yaml"), SCENARIOS, "hip_push.yaml")
    for direction in (0.0, 45.0):
        impulse = 0.8 * geometry.bound(direction)
        on = _pushed("hip_push.yaml", impulse, direction, True, duration=2.0)
        off = _pushed("hip_push.yaml", impulse, direction, False, duration=2.0)
        assert on["steps"] == [] and on["steps_refused_s"] == [], direction
        assert not on["fell"] and "steps" not in off
        assert on["max_com_horizontal_error_m"] == off["max_com_horizontal_error_m"]
        assert on["final_com_horizontal_error_m"] == off["final_com_horizontal_error_m"]



@NEEDS_ROBOTS
def test_g1_recovers_1_2_times_its_stepping_off_limit_with_one_step():
    """g1_step_push.yaml: 13.8 N s forward, 1.2 times the 11.5 N s the G1
    holds without a step (it falls at 11.5625 N s, docs/sweeps.md)."""
    robots = SCENARIOS / "robots"
    assert not _pushed("g1.yaml", 11.5, 0.0, False, robots)["fell"]
    assert _pushed("g1.yaml", 11.5625, 0.0, False, robots)["fell"]
    runs = {}
    for on in (False, True):
        text = f"{{controller: {{stepping: {{enabled: {str(on).lower()}}}}}}}"
        runs[on] = run(scenario=load_scenario(robots / "g1_step_push.yaml", text),
                       base_dir=robots, where="g1_step_push.yaml", progress=False).report
    assert runs[False]["fell"]
    report = runs[True]
    assert not report["fell"]
    (step,) = report["steps"]
    push = load_scenario(robots / "g1_step_push.yaml").pushes[0]
    assert push.force[0] * push.duration == pytest.approx(1.2 * 11.5)
    assert step["capturable"] and step["landing_xy_m"][0] > 0.15  # ahead of the toes (0.148 m)
    assert step["tilt_deg"] < 2.0
    assert report["sim_time_s"] - step["touchdown_time_s"] >= 2.0
    assert report["final_com_horizontal_error_m"] < 0.005


def test_run_summary_lists_each_step_and_says_when_none_was_left():
    report = {"steps": [
        {"time_s": 0.584, "foot": "left_foot", "landing_xy_m": [0.226, 0.057],
         "reach_m": 0.223, "capturable": True, "touchdown_time_s": 1.024},
        {"time_s": 2.0, "foot": "right_foot", "landing_xy_m": [0.5, -0.3],
         "reach_m": 0.45, "capturable": False, "touchdown_time_s": None}],
        "steps_refused_s": [2.5]}
    first, second, refused = steps_lines(report)
    assert first == ("step 1: 0.584 s, left_foot to (0.226, 0.057) m, reach 0.223 m, "
                     "touch-down 1.024 s")
    assert "no touch-down" in second and "not capturable within reach" in second
    assert refused.startswith("at 2.500 s") and "max_steps" in refused
    assert steps_lines({}) == []  # stepping off: nothing
