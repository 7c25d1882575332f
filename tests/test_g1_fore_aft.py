"""The G1 stops 11.5 N s forward and backward at the pelvis with its ankles
alone, both feet down, under the ideal and the 50 Hz servo: g1.yaml with its
fore-aft balancer gains (controller.balancer.kp_scale and kd_scale,
docs/actuators.md), and
the crouched g1_crouch.yaml (knees bent 1.2 rad, its CoM 0.617 m above the
soles). The ankle-strategy bound m omega d is 10.6 N s for g1.yaml's stance,
11.3 N s crouched; with the paper's scalar kd = 10 and the 0.01 m CoP margin
g1.yaml recovered 10.75 N s either way."""

from __future__ import annotations

import pytest

from hyon.sim.run import run
from tests.conftest import NEEDS_ROBOTS, SCENARIOS, scenario


@NEEDS_ROBOTS
@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["forward", "backward"])
@pytest.mark.parametrize("name, bandwidth", [("g1.yaml", ".inf"), ("g1.yaml", "50.0"),
                                             ("g1_crouch.yaml", ".inf")],
                         ids=["g1_ideal", "g1_50_hz", "crouch_ideal"])
def test_g1_stops_11_5_ns_fore_and_aft_with_both_feet_down(name, bandwidth, sign):
    # 0.1 s at 0.5 s, 3 s: the measure of scripts/largest_push.py
    s = scenario(f"robots/{name}", "{duration: 3.0, controller: {torque_servo: "
                 f"{{bandwidth_hz: {bandwidth}}}}}, pushes: [{{body: pelvis, p_BQ: [0, 0, 0], "
                 f"force: [{sign * 115.0}, 0, 0], start: 0.5, duration: 0.1}}]}}")
    report = run(scenario=s, base_dir=SCENARIOS / "robots", where=name, progress=False).report
    assert not report["fell"]
    for foot, body in report["contact_bodies"].items():
        assert body["max_lift_m"] <= 0.02, foot
