"""systems/contacts/region_clamp.py: the CoP clamp over the static support
region of feet and a hand on a table top 0.43 m in front of the feet (the table of
reach_to_table.yaml)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.analysis import Simulator

from systems import support_polygon as sp
from systems.allocation.wrench.whole_wrench import LoadShare, Pyramids
from systems.contacts.region_clamp import RegionCopClamp, support_polygon_of
from systems.contacts.support_region import static_support_region
from systems.cop_clamp import CopClamp, desired_gaf_and_cop

MASS, GRAVITY, MARGIN, PERIOD = 93.7, np.array([0.0, 0.0, -9.81]), 0.01, 0.001
FEET = np.array([[x, y, 0.005] for y in (0.15, 0.05, -0.15, -0.05) for x in (0.117, -0.103)])
HAND = np.array([[x, y, 0.8306] for x in (0.397, 0.477) for y in (-0.215, -0.185)])
P_WS = np.vstack([FEET, HAND])
GROUND = np.array([True] * 8 + [False] * 4)
AXES = np.eye(3)[[2, 0, 1]]  # n = +z, t1 = x, t2 = y: feet and a level top alike
PYRAMIDS = Pyramids(*(np.tile(a, (12, 1)) for a in AXES), np.full(12, 0.8))
SHARES = (LoadShare(tuple(range(8, 12)), 0.2),)


def _stage(dynamic: bool = False, period: float | None = PERIOD) -> RegionCopClamp:
    return RegionCopClamp(MASS, GRAVITY, 12, MARGIN, GROUND, PYRAMIDS, SHARES, period,
                          dynamic_shares=dynamic)


def _fix(stage, context, f_u, p_WC, p_WS, active) -> None:
    for port, value in (("user_force", f_u), ("com_position", p_WC),
                        ("contact_positions", p_WS.reshape(-1)), ("active_contacts", active)):
        stage.GetInputPort(port).FixValue(context, value)


def test_the_hand_off_is_the_feet_clamp_bit_for_bit():
    rng = np.random.default_rng(3)
    stage, feet_stage = _stage(), CopClamp(MASS, GRAVITY, 12, MARGIN, ground=GROUND)
    active = GROUND.astype(float)
    for _ in range(20):
        f_u = np.r_[rng.normal(0.0, 150.0, 2), 0.0]
        p_WC = np.r_[rng.uniform(-0.15, 0.15, 2), 0.9]
        outputs = []
        for s in (stage, feet_stage):
            context = s.CreateDefaultContext()
            _fix(s, context, f_u, p_WC, P_WS, active)
            outputs.append([s.GetOutputPort(n).Eval(context)
                            for n in ("desired_gaf", "desired_cop", "fault")])
        for a, b in zip(*outputs, strict=True):
            np.testing.assert_array_equal(a, b)


def test_the_cop_is_held_in_the_region_past_the_toes():
    """CoM 5 cm past the toes, the hand carrying 20 %: the feet's clamp drops
    the horizontal force (the CoM is outside their polygon); over the region
    it is kept whole and the CoP follows D.6."""
    region, _ = static_support_region(P_WS, *PYRAMIDS[:3], PYRAMIDS.mu, 1.0, shares=SHARES)
    polygon = support_polygon_of(P_WS, np.ones(12), GROUND, PYRAMIDS, SHARES, [0.2], 0.01)
    assert polygon.from_region
    np.testing.assert_allclose(np.array(polygon.polygon), region, atol=1e-12)
    p_WC, f_u = np.array([0.167, 0.0, 0.86]), np.array([20.0, 0.0, 0.0])
    stage = _stage()
    context = stage.CreateDefaultContext()
    _fix(stage, context, f_u, p_WC, P_WS, np.ones(12))
    f_P = stage.GetOutputPort("desired_gaf").Eval(context)
    r_P = stage.GetOutputPort("desired_cop").Eval(context)
    np.testing.assert_allclose(f_P, f_u + MASS * GRAVITY, rtol=1e-15)
    h = p_WC[2] - 0.005
    np.testing.assert_allclose(r_P, [p_WC[0] - h * f_P[0] / f_P[2], 0.0, 0.005], atol=1e-15)
    assert sp.contains(list(polygon.polygon), r_P[:2])
    f_feet, _, s = desired_gaf_and_cop(f_u, p_WC, FEET, MASS, GRAVITY, MARGIN)
    assert s == 0.0 and f_feet[0] == 0.0


def test_the_region_is_computed_once_per_change_of_contacts_or_shares():
    stage = _stage(dynamic=True)
    context = stage.CreateDefaultContext()
    _fix(stage, context, np.zeros(3), np.array([0.05, 0.0, 0.86]), P_WS, np.ones(12))
    stage.GetInputPort("face_shares").FixValue(context, [0.2])
    simulator = Simulator(stage, context)
    simulator.AdvanceTo(0.0025)
    first = stage.support_polygon(context)
    assert len(first) >= 3
    # The contacts moved a little (they are in stance): the stored region holds.
    _fix(stage, context, np.zeros(3), np.array([0.05, 0.0, 0.86]), P_WS + 1e-4, np.ones(12))
    stage.GetInputPort("face_shares").FixValue(context, [0.2 + 1e-4])  # within the rounding
    simulator.AdvanceTo(0.005)
    assert stage.support_polygon(context) is first
    stage.GetInputPort("face_shares").FixValue(context, [0.1])
    simulator.AdvanceTo(0.0075)
    moved = stage.support_polygon(context)
    assert moved is not first and moved != first
    # No load on the hand: the feet's polygon.
    stage.GetInputPort("face_shares").FixValue(context, [0.0])
    simulator.AdvanceTo(0.01)
    feet = sp.convex_hull((FEET + 1e-4).tolist())
    assert list(stage.support_polygon(context)) == feet


def test_fixed_contacts_store_the_region_at_initialization_alone():
    """Without a period (the contacts and shares the same every tick) the
    region is stored by the initialization event, and the outputs over the
    ticks are the per-tick stage's bit for bit. Should the contacts change
    after all, the tick computes its own region: slower, still right."""
    rng = np.random.default_rng(5)
    stages = (_stage(), _stage(period=None))
    contexts = [s.CreateDefaultContext() for s in stages]
    simulators = []
    for stage, context in zip(stages, contexts, strict=True):
        _fix(stage, context, np.zeros(3), np.array([0.05, 0.0, 0.86]), P_WS, np.ones(12))
        simulators.append(Simulator(stage, context))
        simulators[-1].Initialize()
    assert stages[1].support_polygon(contexts[1]) == stages[0].support_polygon(contexts[0])
    stored = stages[1].support_polygon(contexts[1])
    assert len(stored) >= 3
    for k in range(1, 6):
        f_u, p_WC = np.r_[rng.normal(0.0, 60.0, 2), 0.0], np.r_[rng.normal(0.05, 0.02, 2), 0.86]
        outputs = []
        for stage, context, simulator in zip(stages, contexts, simulators, strict=True):
            _fix(stage, context, f_u, p_WC, P_WS, np.ones(12))
            simulator.AdvanceTo(k * PERIOD)
            outputs.append([stage.GetOutputPort(n).Eval(context)
                            for n in ("desired_gaf", "desired_cop", "fault")])
        for a, b in zip(*outputs, strict=True):
            np.testing.assert_array_equal(a, b)
    assert stages[1].support_polygon(contexts[1]) is stored  # no update since
    hand_off = GROUND.astype(float)
    _fix(stages[1], contexts[1], np.zeros(3), np.array([0.0, 0.0, 0.86]), P_WS, hand_off)
    assert list(stages[1].current_polygon(contexts[1])) == sp.convex_hull(FEET.tolist())


def test_a_non_finite_input_is_the_safe_output_and_the_fault():
    stage = _stage()
    context = stage.CreateDefaultContext()
    _fix(stage, context, np.array([np.nan, 0.0, 0.0]), np.array([0.0, 0.0, 0.86]), P_WS,
         np.ones(12))
    np.testing.assert_array_equal(stage.GetOutputPort("desired_gaf").Eval(context),
                                  MASS * GRAVITY)
    assert stage.GetOutputPort("fault").Eval(context)[0] == 1.0
