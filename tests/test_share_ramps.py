"""Support phases that add or drop a face contact with a load share ramp its
share (systems/contacts/share_ramps.py): the law, its system's timing, and
lean_on_table.yaml with the hand added at 1.0 s and dropped at 2.5 s."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ZeroOrderHold

from systems.contacts.share_ramps import (
    ShareRamps,
    ShareSchedule,
    held_active_contacts,
    ramped_shares,
    share_levels,
)
from tests.conftest import SCENARIOS, noting_stops, scenario

SHARE = 0.2
PERIOD = 1e-3  # lean_on_table.yaml's control tick


def schedule(*phases: tuple[float, float, float], share: float = SHARE) -> ShareSchedule:
    """Phases (start, ramp, the contact listed 0/1) of one share."""
    starts, ramps, active = zip(*phases, strict=True)
    return ShareSchedule(np.array(starts), np.array(ramps), np.array(active)[:, None],
                         np.array([share]))


ON_OFF = schedule((0.0, 0.0, 0), (1.0, 0.5, 1), (2.5, 0.5, 0))


def test_a_phase_that_adds_the_contact_ramps_its_share_in():
    for t, level in [(0.0, 0.0), (0.99, 0.0), (1.0, 0.0), (1.1, 0.2), (1.25, 0.5),
                     (1.5, 1.0), (2.0, 1.0)]:
        share, held = ramped_shares(t, ON_OFF)
        assert share[0] == pytest.approx(SHARE * level, abs=1e-15), t
        # active from the phase's start, the share still 0 there
        assert held[0] == (1.0 if t >= 1.0 else 0.0), t
    assert ramped_shares(1.5, ON_OFF)[0][0] == SHARE  # exactly, at the ramp's end


def test_a_phase_that_drops_the_contact_holds_it_through_the_ramp_out():
    for t, level in [(2.5, 1.0), (2.6, 0.8), (2.75, 0.5), (2.999, 0.002), (3.0, 0.0),
                     (4.0, 0.0)]:
        share, held = ramped_shares(t, ON_OFF)
        assert share[0] == pytest.approx(SHARE * level, abs=1e-15), t
        assert held[0] == (1.0 if t < 3.0 else 0.0), t  # inactive at the ramp's end
    assert ramped_shares(3.0, ON_OFF)[0][0] == 0.0


def test_a_zero_ramp_is_a_step():
    steps = schedule((0.0, 0.0, 0), (1.0, 0.0, 1), (2.5, 0.0, 0))
    for t, on in [(0.999, 0), (1.0, 1), (2.0, 1), (2.4999, 1), (2.5, 0), (3.0, 0)]:
        share, held = ramped_shares(t, steps)
        assert share[0] == SHARE * on and held[0] == on, t


def test_several_phases_carry_on_from_the_level_reached():
    # a ramp out cut short by a phase of ramp 0 (a step to its level), a ramp
    # in cut short by a ramp out, and that one's end before the next ramp in
    several = schedule((0.0, 0.0, 1), (1.0, 1.0, 0), (1.5, 0.0, 0), (2.0, 1.0, 1),
                       (2.4, 0.2, 0), (3.0, 0.5, 1))
    for t, level in [(0.5, 1.0), (1.25, 0.75), (1.6, 0.0),  # ramp 0: a step to 0
                     (1.9, 0.0), (2.2, 0.2), (2.4, 0.4),  # from 0, over 1 s
                     (2.5, 0.2), (2.6, 0.0), (2.9, 0.0),  # out from 0.4 over 0.2 s
                     (3.25, 0.5), (3.6, 1.0)]:
        assert share_levels(t, several)[0] == pytest.approx(level, abs=1e-12), t
    # continuous at each start with a ramp
    for t in (1.0, 2.0, 2.4, 3.0):
        assert share_levels(t - 1e-9, several)[0] == pytest.approx(
            share_levels(t, several)[0], abs=1e-8), t
    # two shares, each its own contact's
    two = ShareSchedule(np.array([0.0, 1.0]), np.array([0.0, 0.5]),
                        np.array([[1, 0], [0, 1]]), np.array([0.2, 0.1]))
    share, held = ramped_shares(1.25, two)
    assert share == pytest.approx([0.1, 0.05]) and held.tolist() == [1.0, 1.0]
    active = held_active_contacts(np.array([1.0, 1.0, 0.0, 0.0, 1.0, 1.0]), held,
                                  [(2, 3), (4, 5)])
    assert active.tolist() == [1.0] * 6


def test_the_system_sets_each_tick_before_it():
    """The outputs read at a tick are the law's at that tick, by a publish
    (or after AdvanceTo) and by a discrete update there (a ZeroOrderHold at
    the tick); the phases' changes take effect half a tick before their
    first tick, the ramp's steps at the tick before theirs, so the simulator
    stops at the ticks and at those half ticks alone."""
    alpha = 6  # two feet points, the hand's four
    phases = schedule((0.0, 0.0, 0), (0.01, 0.005, 1), (0.02, 0.005, 0))
    builder = DiagramBuilder()
    ramps = builder.AddSystem(ShareRamps(alpha, [(2, 3, 4, 5)], phases, PERIOD))
    hold = builder.AddSystem(ZeroOrderHold(PERIOD, 1))
    builder.Connect(ramps.get_load_share_output_port(), hold.get_input_port())
    simulator = Simulator(builder.Build())
    context = simulator.get_mutable_context()
    ramps_context = ramps.GetMyContextFromRoot(context)
    hold_context = hold.GetMyContextFromRoot(context)
    ramps.get_support_active_contacts_input_port().FixValue(
        ramps_context, [1.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    stops = noting_stops(simulator)
    simulator.Initialize()
    for k in range(31):
        t_k = k * PERIOD
        simulator.AdvanceTo(t_k)
        share, held = ramped_shares(t_k, phases)
        assert ramps.get_load_share_output_port().Eval(ramps_context)[0] == share[0], k
        active = ramps.get_active_contacts_output_port().Eval(ramps_context)
        assert active.tolist() == [1.0, 1.0] + [held[0]] * 4, k
        if k > 0:  # what the hold sampled at the tick before
            previous, _ = ramped_shares((k - 1) * PERIOD, phases)
            assert hold_context.get_discrete_state(0).value()[0] == previous[0], k
    assert simulator.get_context().get_time() == pytest.approx(0.03)
    off_ticks = [t for t in stops if abs(t / PERIOD - round(t / PERIOD)) > 1e-6]
    assert off_ticks == pytest.approx([0.0095, 0.0195])


# The per-tick change a ramp allows a foot's desired vertical force: the
# hand's own per tick is 183.8 N / 500 ticks = 0.37 N; measured 0.84 N at
# most, 0.29 N standing before any phase, against 209 N for the step. 1.5 N
# is 0.7 % of that step.
FOOT_STEP_BOUND = 1.5  # [N per tick]


def lean_with_phases(ramp: float, duration: float):
    """lean_on_table.yaml with the hand's contact off, added at 1.0 s and
    dropped at 2.5 s, each over ``ramp``; every tick logged."""
    text = (f"{{duration: {duration}, report: {{sample_period: {PERIOD}}}, controller: "
            "{support_schedule: [{start: 0.0, active_contacts: [left_foot, right_foot]}, "
            f"{{start: 1.0, active_contacts: [left_foot, right_foot, right_hand], ramp: {ramp}}},"
            f" {{start: 2.5, active_contacts: [left_foot, right_foot], ramp: {ramp}}}]}}}}")
    from hyon.sim.run import run
    return run(scenario=scenario("lean_on_table.yaml", text), base_dir=SCENARIOS,
               where="lean_on_table.yaml", progress=False, drop_chunks=False)


@pytest.fixture(scope="module")
def ramped():
    return lean_with_phases(0.5, 3.5)


def largest_foot_steps(log, t0: float, t1: float) -> dict[str, float]:
    """Each foot's largest change of desired vertical force from one logged
    tick to the next, over (t0, t1)."""
    t = log.t
    window = (t[1:] > t0) & (t[1:] < t1)
    return {foot: float(np.abs(np.diff(log[f"fz_desired.{foot}"]))[window].max())
            for foot in ("left_foot", "right_foot")}


def test_the_feet_take_the_hands_share_without_a_step(ramped):
    report, log = ramped.report, ramped.log
    assert not report["fell"]
    # The bow's CoM starts 0.835 m up; held at the balancer's target, 84.1 mm
    # in front of the feet's centre (measured 84.6 mm at 3.5 s).
    assert report["min_com_height_m"] > 0.8
    offset = scenario("lean_on_table.yaml").controller.balancer.target_offset[0]
    assert abs(report["final_com_horizontal_error_m"] - offset) < 0.005
    assert all(n == 0 for n in report["faults"]["stage_fault_samples"].values())
    assert np.all(np.diff(log.t) == pytest.approx(PERIOD))
    for t0, t1 in ((0.9, 1.7), (2.4, 3.2)):  # each phase change and its ramp
        steps = largest_foot_steps(log, t0, t1)
        assert max(steps.values()) < FOOT_STEP_BOUND, (t0, steps)
    stepped = largest_foot_steps(lean_with_phases(0.0, 1.1).log, 0.9, 1.1)
    assert stepped["right_foot"] > 100.0 * FOOT_STEP_BOUND, stepped


def test_the_hands_desired_force_follows_the_ramp(ramped):
    report, log = ramped.report, ramped.log
    full = SHARE * report["mass_kg"] * 9.81
    # a sample holds the last tick's telemetry, the tick a period before it
    share, held = np.array([ramped_shares(t - PERIOD, ON_OFF) for t in log.t]).transpose(1, 0, 2)
    desired = log["fz_desired.right_hand"]
    assert np.abs(desired - share[:, 0] / SHARE * full).max() < 1e-6 * full
    assert np.all(desired[held[:, 0] == 0.0] == 0.0)  # inactive: no force
    # the face pushes back what the hand is given, a few newtons off
    measured = log["fz_measured.right_hand"]
    on = (log.t > 1.6) & (log.t < 2.5)
    assert abs(measured[on].mean() / full - 1.0) < 0.05


def test_the_reach_and_ramping_phases_are_refused_together(tmp_path, capsys):
    from hyon.cli import main
    phases = ("{controller: {support_schedule: [{start: 0.0, active_contacts: "
              "[left_foot, right_foot]}, {start: 1.0, ramp: 0.5}]}}")
    code = main(["run", str(SCENARIOS / "reach_to_table.yaml"), "--quiet", "--report",
                 str(tmp_path / "r.json"), "--scenario-text", phases])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert "key 'controller.reach.enabled': the reach ramps its contact's share" in err[0]
