"""The step stage: the swing foot's own Jacobian, its targets, the active set
it overrides, and the step_push scenario with stepping on and off."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from hyon.run import run
from systems.step_stage import StepSettings, StepStage, own_jacobian, swing_targets
from tests.conftest import SCENARIOS, scenario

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


def _stage_context(com_velocity):
    n = 2
    stage = StepStage([LEFT, RIGHT], n, np.zeros(n), np.zeros(n), StepSettings(), 0.001)
    context = stage.CreateDefaultContext()
    fixed = {"com_position": [0.04, 0.0, 0.88], "com_velocity": com_velocity,
             "contact_positions": FEET.reshape(-1), "contact_jacobian": np.zeros(24 * n),
             "joint_positions": np.zeros(n), "joint_velocities": np.zeros(n),
             "support_active_contacts": np.ones(8), "support_com_target_weights": np.ones(8)}
    for name, value in fixed.items():
        stage.GetInputPort(name).FixValue(context, value)
    return stage, context


def _tick(stage, context):
    """Two control ticks (the first at t = 0) with the inputs held."""
    simulator = Simulator(stage, context)
    simulator.AdvanceTo(0.0015)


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
    assert step["capturable"] and step["landing_xy_m"][0] > 0.15
    assert step["tilt_deg"] < 2.0  # the landed foot flat
    assert step["slide_m"] < 0.005  # and not sliding after touch-down
    assert report["sim_time_s"] - step["touchdown_time_s"] >= 2.0  # standing 2 s after
    assert report["final_com_horizontal_error_m"] < 0.005  # the CoM settled
