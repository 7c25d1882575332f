"""The shipped scenarios, end to end, asserted on the run report."""

from __future__ import annotations

import pytest

from hyon.sim.run import run
from tests.conftest import SCENARIOS, scenario

SHIPPED = sorted(p.name for p in SCENARIOS.glob("*.yaml") if not p.name.endswith(".sweep.yaml"))


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_scenario_runs_briefly(name):
    result = run(scenario=scenario(name, "{duration: 0.3}"), base_dir=SCENARIOS, where=name,
                 progress=False)
    report = result.report
    assert report["sim_time_s"] == pytest.approx(0.3)
    assert not report["fell"]
    for foot in report["foot_force_z"].values():
        assert foot["mean_measured_N"] > 0.0


def test_stand_ten_seconds_quietly():
    report = run(scenario=scenario("stand.yaml"), base_dir=SCENARIOS, where="stand.yaml",
                 progress=False).report
    assert report["sim_time_s"] == pytest.approx(10.0)
    assert not report["fell"]
    assert report["max_com_horizontal_error_m"] < 0.005
    weight = report["mass_kg"] * 9.81
    for foot in report["foot_force_z"].values():
        # after the first 0.5 s, measured within 1% of desired at every sample
        assert foot["max_relative_error"] < 0.01
        assert foot["mean_measured_N"] == pytest.approx(weight / 2, rel=0.01)


def test_hip_push_is_recovered():
    # 3 s of the scenario's 6: the push ends at 1.5 s, and over all 6 the CoM
    # was within 1 cm from 1.59 s on and within 1.1 mm from 2.5 s on.
    report = run(scenario=scenario("hip_push.yaml", "{duration: 3.0}"), base_dir=SCENARIOS,
                 where="hip_push.yaml", progress=False).report
    assert not report["fell"]
    assert report["max_com_horizontal_error_m"] > 0.005  # the push really moved the robot
    assert report["final_com_horizontal_error_m"] < 0.01
