"""The crouched G1 (scenarios/robots/g1_crouch.yaml: knees bent 1.2 rad, its
CoM 0.617 m above the soles) stops 11.5 N s forward and backward at the pelvis
with its ankles alone, both feet down; g1.yaml, with the 0.3 rad starter bend,
falls at both (the ankle-strategy bound m omega d is 10.6 N s there, 11.3 N s
crouched)."""

from __future__ import annotations

import pytest

from hyon.sim.run import run
from tests.conftest import NEEDS_ROBOTS, SCENARIOS, scenario


@NEEDS_ROBOTS
@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["forward", "backward"])
def test_crouched_g1_stops_11_5_ns_fore_and_aft_with_both_feet_down(sign):
    # 0.1 s at 0.5 s, 3 s, ideal servo: the measure of scripts/largest_push.py
    s = scenario("robots/g1_crouch.yaml", "{duration: 3.0, controller: {torque_servo: "
                 "{bandwidth_hz: .inf}}, pushes: [{body: pelvis, p_BQ: [0, 0, 0], force: "
                 f"[{sign * 115.0}, 0, 0], start: 0.5, duration: 0.1}}]}}")
    report = run(scenario=s, base_dir=SCENARIOS / "robots", where="g1_crouch.yaml",
                 progress=False).report
    assert not report["fell"]
    for foot, body in report["contact_bodies"].items():
        assert body["max_lift_m"] <= 0.02, foot
