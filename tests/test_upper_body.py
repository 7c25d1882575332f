"""The upper-body strategy: the force D.9 cuts kept as a moment about the
CoM, within the lean budget."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from hyon.scenario.errors import ScenarioError
from hyon.sim.build import make_assembly
from hyon.sim.run import run
from scripts.lean_bound import ramp_factor
from systems.cop_clamp import CopClamp, desired_gaf_and_cop
from systems.upper_body import UpperBodyStrategy, lean_allowance, strategy_gaf, upper_body_gaf
from tests.conftest import SCENARIOS, fixed, out, scenario

FEET = np.array([[0.15, 0.15, 0.0], [0.15, -0.15, 0.0], [-0.07, 0.15, 0.0],
                 [-0.07, -0.15, 0.0]])
GRAVITY = np.array([0.0, 0.0, -9.81])
UPRIGHT = np.zeros(6)
MASS = 90.0
BUDGET = (0.3, 2.0, 20.0)  # max lean [rad], max rate [rad/s], max decel [rad/s^2]


def clamp_then_strategy():
    """The CoP clamp feeding the strategy, as in the controller; inputs the
    clamp's and ``trunk_lean``, outputs the strategy's."""
    builder = DiagramBuilder()
    clamp = builder.AddNamedSystem("cop_clamp", CopClamp(MASS, GRAVITY, len(FEET), 0.01))
    strategy = builder.AddNamedSystem("upper_body_strategy",
                                      UpperBodyStrategy(MASS, GRAVITY, *BUDGET))
    for clamp_out, strategy_in in (("desired_gaf", "clamped_gaf"),
                                   ("desired_cop", "desired_cop"), ("fault", "clamp_fault")):
        builder.Connect(clamp.GetOutputPort(clamp_out), strategy.GetInputPort(strategy_in))
    for name in ("user_force", "com_position"):
        builder.ExportInput(clamp.GetInputPort(name), name)
        builder.ConnectInput(name, strategy.GetInputPort(name))
    for name in ("contact_positions", "active_contacts"):
        builder.ExportInput(clamp.GetInputPort(name), name)
    builder.ExportInput(strategy.GetInputPort("trunk_lean"), "trunk_lean")
    for name in ("desired_gaf", "strategy_moment", "fault"):
        builder.ExportOutput(strategy.GetOutputPort(name), name)
    return builder.Build()


def test_cut_force_is_kept_and_its_moment_is_the_ground_reactions_miss():
    p_WCm = np.array([0.05, 0.0, 0.88])
    f_u = np.array([500.0, 100.0, 0.0])
    f_P, r_P, s = desired_gaf_and_cop(f_u, p_WCm, FEET, 90.0, GRAVITY, 0.01)
    assert 0.0 < s < 1.0  # D.9 cut it
    f_full = f_u + 90.0 * GRAVITY
    f_kept, N_u = upper_body_gaf(f_full, f_P, r_P, p_WCm, UPRIGHT, 0.3, 2.0)
    np.testing.assert_allclose(f_kept, f_full, atol=1e-9)  # the CoM gets all of it
    # N_u is the whole GAF's moment at the CoP about the CoM (roll, pitch)
    np.testing.assert_allclose(N_u[:2], np.cross(r_P - p_WCm, f_full)[:2], atol=1e-9)
    assert N_u[2] == 0.0
    assert N_u[1] < 0.0  # forward: the trunk is turned forward (about +y)


def test_nothing_to_do_inside_the_support():
    p_WCm = np.array([0.0, 0.0, 0.88])
    f_u = np.array([20.0, 0.0, 0.0])
    f_P, r_P, s = desired_gaf_and_cop(f_u, p_WCm, FEET, 90.0, GRAVITY, 0.01)
    assert s == 1.0
    f_kept, N_u = upper_body_gaf(f_u + 90.0 * GRAVITY, f_P, r_P, p_WCm, UPRIGHT, 0.3, 2.0)
    np.testing.assert_array_equal(f_kept, f_P)
    np.testing.assert_array_equal(N_u, np.zeros(3))


def test_lean_budget():
    N = np.array([0.0, -100.0, 0.0])  # turns the trunk about +y
    assert lean_allowance(N, np.zeros(3), np.zeros(3), 0.3, 2.0) == 1.0
    assert lean_allowance(N, np.array([0.0, 0.15, 0.0]), np.zeros(3), 0.3, 2.0) == \
        pytest.approx(0.5)
    assert lean_allowance(N, np.zeros(3), np.array([0.0, 1.5, 0.0]), 0.3, 2.0) == \
        pytest.approx(0.25)
    assert lean_allowance(N, np.array([0.0, 0.4, 0.0]), np.zeros(3), 0.3, 2.0) == 0.0
    # leaning the other way leaves the whole budget
    assert lean_allowance(N, np.array([0.0, -0.2, 0.0]), np.zeros(3), 0.3, 2.0) == 1.0
    assert lean_allowance(np.zeros(3), np.zeros(3), np.zeros(3), 0.3, 2.0) == 0.0


def test_needs_the_trunk_term():
    sc = scenario("stand.yaml", "{controller: {upper_body: {enabled: true}}}")
    with pytest.raises(ScenarioError, match="controller.upper_body.enabled"):
        make_assembly(sc, SCENARIOS, "stand.yaml")


def test_wired_when_on():
    sc = scenario("stand.yaml", "{controller: {trunk: {enabled: true, body: torso}, "
                                "upper_body: {enabled: true}}}")
    station = make_assembly(sc, SCENARIOS, "stand.yaml")
    controller = station.controller
    assert controller.HasSubsystemNamed("upper_body_torque")
    context = station.diagram.CreateDefaultContext()
    strategy = controller.GetSubsystemByName("upper_body_strategy")
    # standing still: no cut, no strategy moment
    moment = strategy.get_strategy_moment_output_port().Eval(
        strategy.GetMyContextFromRoot(context))
    np.testing.assert_array_equal(moment, np.zeros(3))


def test_stage_after_the_clamp_is_upper_body_gaf_exactly():
    """Fed the clamp's outputs, the stage gives upper_body_gaf's f_P and N_u
    on the clamp's f_P and r_P, to the bit."""
    diagram = clamp_then_strategy()
    context = diagram.CreateDefaultContext()
    rng = np.random.default_rng(3)
    strategy_used = 0
    for _ in range(40):
        f_u = np.array([rng.normal(scale=400.0), rng.normal(scale=400.0),
                        rng.normal(scale=100.0)])
        p_WCm = np.array([rng.normal(0.04, 0.05), rng.normal(0.0, 0.08), rng.uniform(0.7, 1.0)])
        lean = np.concatenate([rng.normal(scale=0.2, size=3), rng.normal(scale=1.5, size=3)])
        inputs = dict(user_force=f_u, com_position=p_WCm, contact_positions=FEET.reshape(-1),
                      active_contacts=np.ones(len(FEET)), trunk_lean=lean)
        for name, value in inputs.items():
            diagram.GetInputPort(name).FixValue(context, value)
        f_P, r_P, _ = desired_gaf_and_cop(f_u, p_WCm, FEET, MASS, GRAVITY, 0.01)
        f_kept, N_u = upper_body_gaf(f_u + MASS * GRAVITY, f_P, r_P, p_WCm, lean, *BUDGET)
        assert out(diagram, context, "desired_gaf").tobytes() == f_kept.tobytes()
        assert out(diagram, context, "strategy_moment").tobytes() == N_u.tobytes()
        assert out(diagram, context, "fault")[0] == 0.0
        strategy_used += bool(N_u.any())
    assert strategy_used >= 10  # the cases are not all inside the support


def cut_inputs() -> dict:
    """A forward push D.9 cuts: the strategy would keep some of it."""
    p_WCm = np.array([0.05, 0.0, 0.88])
    f_u = np.array([500.0, 100.0, 0.0])
    f_P, r_P, s = desired_gaf_and_cop(f_u, p_WCm, FEET, MASS, GRAVITY, 0.01)
    assert s < 1.0
    return dict(user_force=f_u, clamped_gaf=f_P, desired_cop=r_P, com_position=p_WCm,
                trunk_lean=UPRIGHT, clamp_fault=[0.0])


def test_clamp_fault_passes_the_clamps_gaf_through_with_no_moment():
    strategy = UpperBodyStrategy(MASS, GRAVITY, *BUDGET)
    inputs = cut_inputs()
    context = fixed(strategy, **inputs)
    assert out(strategy, context, "strategy_moment").any()  # on, without the fault
    strategy.GetInputPort("clamp_fault").FixValue(context, [1.0])
    np.testing.assert_array_equal(out(strategy, context, "desired_gaf"), inputs["clamped_gaf"])
    np.testing.assert_array_equal(out(strategy, context, "strategy_moment"), np.zeros(3))
    assert out(strategy, context, "fault")[0] == 0.0  # the clamp's fault, not this stage's


@pytest.mark.parametrize("name", ["user_force", "clamped_gaf", "desired_cop", "com_position",
                                  "trunk_lean", "clamp_fault"])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_input_raises_the_fault_with_finite_outputs(name: str, bad: float):
    strategy = UpperBodyStrategy(MASS, GRAVITY, *BUDGET)
    inputs = cut_inputs()
    value = np.array(inputs[name], dtype=float)
    value[-1] = bad
    inputs[name] = value
    context = fixed(strategy, **inputs)
    f_P = out(strategy, context, "desired_gaf")
    assert out(strategy, context, "fault")[0] == 1.0
    np.testing.assert_array_equal(out(strategy, context, "strategy_moment"), np.zeros(3))
    # the clamp's f_P when it is usable, else gravity compensation
    expected = MASS * GRAVITY if name == "clamped_gaf" else inputs["clamped_gaf"]
    np.testing.assert_array_equal(f_P, expected)
    # the same law without Drake
    law = strategy_gaf(*(np.asarray(inputs[k], dtype=float) for k in list(inputs)[:5]),
                       float(inputs["clamp_fault"][0]), MASS, GRAVITY, *BUDGET)
    np.testing.assert_array_equal(law[0], expected)
    assert law[2]


def test_lean_is_braked_before_it_would_overrun_the_budget():
    """theta_stop = theta + omega^2 / (2 a): at 0.1 rad, 2 rad/s and 20 rad/s^2
    B would stop at 0.2 rad, so a third of the moment is left; where it would
    stop past the budget the moment reverses (g < 0), down to g_min."""
    N = np.array([0.0, -100.0, 0.0])  # turns the trunk about +y
    lean, rate = np.array([0.0, 0.1, 0.0]), np.array([0.0, 1.0, 0.0])
    assert lean_allowance(N, lean, 2.0 * rate, 0.3, 10.0, 20.0, -1.0) == \
        pytest.approx(1.0 / 3.0)
    # without the prediction the same state keeps two thirds
    assert lean_allowance(N, lean, 2.0 * rate, 0.3, 10.0) == pytest.approx(2.0 / 3.0)
    # 0.2 rad at 2 rad/s would stop at 0.3 rad plus: braked
    g = lean_allowance(N, 2.0 * lean, 2.2 * rate, 0.3, 4.0, 20.0, -1.0)
    assert -1.0 < g < 0.0
    assert lean_allowance(N, 2.0 * lean, 3.0 * rate, 0.3, 4.0, 20.0, -0.4) == -0.4
    # returning (omega < 0): no stopping distance, the fade by the lean alone
    assert lean_allowance(N, 2.0 * lean, -rate, 0.3, 4.0, 20.0, -1.0) == \
        pytest.approx(1.0 / 3.0)


def test_braking_never_turns_the_horizontal_force_around():
    p_WCm = np.array([0.05, 0.0, 0.88])
    f_u = np.array([500.0, 0.0, 0.0])
    f_P, r_P, s = desired_gaf_and_cop(f_u, p_WCm, FEET, 90.0, GRAVITY, 0.01)
    f_full = f_u + 90.0 * GRAVITY
    leaning = np.array([0.0, 0.35, 0.0, 0.0, 1.0, 0.0])  # past the budget, still going
    f_kept, N_u = upper_body_gaf(f_full, f_P, r_P, p_WCm, leaning, 0.3, 2.0, 20.0)
    assert 0.0 <= f_kept[0] < f_P[0]  # less than D.9's, the same direction
    assert f_kept[0] == pytest.approx(max(0.0, (2.0 * s - 1.0) * f_full[0]))
    assert N_u[1] > 0.0  # the moment reversed: it turns the trunk back
    np.testing.assert_array_equal(f_kept[2], f_P[2])


SIDEWAYS_56 = ("pushes: [{body: pelvis, p_BQ: [0, 0, 0], force: [0.0, 560.0, 0.0], "
               "start: 0.5, duration: 0.1}], duration: 3.0")
STRATEGY_ON = ("controller: {trunk: {enabled: true, body: torso, kp: 10.0, kd: 5.0}, "
               "upper_body: {enabled: true, max_lean: 0.3, max_rate: 2.0, max_decel: 20.0}}")


def test_sideways_push_falls_without_the_strategy():
    """56 N s sideways at the pelvis is past the 52.3 N s recovered with the
    strategy off (docs/sweeps.md): the robot falls within the 3 s run."""
    report = run(scenario=scenario("hip_push.yaml", "{" + SIDEWAYS_56 + "}"),
                 base_dir=SCENARIOS, where="hip_push.yaml", progress=False).report
    assert report["fell"]


def test_sideways_push_is_recovered_with_the_torso_within_the_lean_budget():
    """The same push with the strategy on: the robot stands, and the torso's
    largest turn from its initial orientation (sampled every 5 ms) stays
    within 3 % of the 0.3 rad budget (measured 0.306 rad). Braking is what
    holds it: with the fade alone (before max_decel) it reached 0.386 rad."""
    sc = scenario("hip_push.yaml", "{" + STRATEGY_ON + ", " + SIDEWAYS_56 + "}")
    station = make_assembly(sc, SCENARIOS, "hip_push.yaml")
    simulator = Simulator(station.diagram)
    simulator.Initialize()
    plant = station.plant
    plant_context = plant.GetMyContextFromRoot(simulator.get_context())
    torso, base = plant.GetBodyByName("torso"), plant.GetBodyByName("pelvis")
    R0 = torso.EvalPoseInWorld(plant_context).rotation()
    peak, z0 = 0.0, plant.CalcCenterOfMassPositionInWorld(plant_context)[2]
    for t in np.arange(0.5, 3.0, 0.005):
        simulator.AdvanceTo(t)
        R = torso.EvalPoseInWorld(plant_context).rotation()
        peak = max(peak, R.multiply(R0.transpose()).ToAngleAxis().angle())
    assert 0.25 < peak < 0.31
    # standing: base upright again, the CoM at its height
    tilt = np.arccos(base.EvalPoseInWorld(plant_context).rotation().matrix()[2, 2])
    assert tilt < 0.05
    assert plant.CalcCenterOfMassPositionInWorld(plant_context)[2] > 0.97 * z0


def test_lean_bound_is_what_the_pendulum_with_a_flywheel_gains():
    """scripts/lean_bound.py: with the CoP at the edge d, a lean theta(t) of
    inertia I (L = I thetadot) lets the linear inverted pendulum be stopped
    from a push m (omega d + dP) with dP = (I omega^4 / g) int e^(-omega t)
    theta dt. Checked by integrating xddot = omega^2 (x - d) - Ldot / (m h)
    for a smooth lean, and the ramp's closed form against quadrature."""
    m, g, h, d, inertia, theta_max, T = 93.7, 9.81, 0.88, 0.11, 2.7, 0.3, 0.2
    omega = np.sqrt(g / h)
    t = np.linspace(0.0, 2.5, 25001)
    dt = t[1] - t[0]
    theta = np.where(t < T, 0.5 * theta_max * (1.0 - np.cos(np.pi * t / T)), theta_max)
    L_dot = inertia * np.gradient(np.gradient(theta, dt), dt)

    def xi_end(v0: float) -> float:
        x, v = 0.0, v0  # semi-implicit Euler, fine enough at 0.1 ms
        for a_lean in L_dot[t < T + 0.01] / (m * h):
            v += (omega ** 2 * (x - d) - a_lean) * dt
            x += v * dt
        return x + v / omega - d  # < 0: stopped within the support

    # xi_end is affine in v0: the push that just stops
    a, b = xi_end(0.0), xi_end(1.0)
    dP = m * (-a / (b - a) - omega * d)
    expected = inertia * omega ** 4 / g * np.sum(np.exp(-omega * t) * theta) * dt
    assert dP == pytest.approx(expected, rel=0.01)
    assert 0.0 < dP < inertia * omega ** 3 * theta_max / g  # below the lean taken at once
    # the ramp at a rate theta_max / T, then held
    ramp = np.minimum(t / T, 1.0) * theta_max
    quad = omega * np.sum(np.exp(-omega * t) * ramp) * dt / theta_max
    assert ramp_factor(omega * T) == pytest.approx(quad, rel=1e-3)
    assert ramp_factor(0.0) == 1.0
