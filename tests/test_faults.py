"""Faults and model mismatch: no NaN or inf leaves a stage, and balance holds
with each fault of the scenario options, one at a time."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hyon.sim.run import run
from tests.conftest import SCENARIOS, scenario

NAN = math.nan


def standing_inputs(station, stage: str) -> dict[str, np.ndarray]:
    """Finite inputs of a stage, taken from the standing diagram."""
    system = station.stage(stage)
    ctx = system.GetMyContextFromRoot(station.diagram.CreateDefaultContext())
    return {system.get_input_port(i).get_name():
            np.array(system.get_input_port(i).Eval(ctx), dtype=float)
            for i in range(system.num_input_ports())}


@pytest.mark.parametrize("stage", ["balancer", "cop_clamp", "allocator", "torque_mapping"])
def test_stage_fed_non_finite_input_outputs_finite_and_flags(stand_station, stage):
    system = stand_station.stage(stage)
    inputs = standing_inputs(stand_station, stage)
    for poisoned in inputs:
        ctx = system.CreateDefaultContext()
        for name, value in inputs.items():
            value = value.copy()
            if name == poisoned:
                value.flat[0] = NAN if value.size % 2 else math.inf
            system.GetInputPort(name).FixValue(ctx, value)
        for j in range(system.num_output_ports()):
            port = system.get_output_port(j)
            assert np.all(np.isfinite(port.Eval(ctx))), (stage, poisoned, port.get_name())
        assert system.GetOutputPort("fault").Eval(ctx)[0] == 1.0, (stage, poisoned)
    # and with finite inputs, no fault
    ctx = system.CreateDefaultContext()
    for name, value in inputs.items():
        system.GetInputPort(name).FixValue(ctx, value)
    assert system.GetOutputPort("fault").Eval(ctx)[0] == 0.0


def test_kinematics_fed_non_finite_state_outputs_zeros_and_flags(stand_station):
    kin = stand_station.stage("kinematics")
    ctx = kin.CreateDefaultContext()
    x = stand_station.plant.GetPositionsAndVelocities(
        stand_station.plant.CreateDefaultContext()).copy()
    x[-1] = NAN
    kin.get_state_input_port().FixValue(ctx, x)
    for j in range(kin.num_output_ports()):
        assert np.all(np.isfinite(kin.get_output_port(j).Eval(ctx)))
    assert kin.get_fault_output_port().Eval(ctx)[0] == 1.0


FAULTS = {
    "mass +20%": "{controller: {model_error: {mass_scale: 1.2}}}",
    "mass -20%": "{controller: {model_error: {mass_scale: 0.8}}}",
    "2 ms extra delay": "{controller: {torque_servo: {delay_ticks: 3}}}",
    "joint noise": "{controller: {state_noise: {position: 1.0e-3, velocity: 1.0e-2}}}",
    "mu = 0.5": "{ground: {friction: 0.5}}",
    "bandwidth halved": "{controller: {torque_servo: {bandwidth_hz: 25.0}}}",
}


@pytest.mark.parametrize("fault", FAULTS)
def test_hip_push_is_recovered_under_fault(fault):
    """Shortened hip push (1 s standing, the push, 1.5 s after it). Measured
    over 4 s, the CoM was back within 1 cm by 0.16 s after the push in every
    fault and within 1.8 mm from 1 s after it on: 3 s ends well settled."""
    text = FAULTS[fault]
    sc = scenario("hip_push.yaml", text)
    sc.duration = 3.0
    report = run(scenario=sc, base_dir=SCENARIOS, where=fault, progress=False).report
    assert not report["fell"], fault
    assert report["final_com_horizontal_error_m"] < 0.01, fault
    assert not any(report["faults"]["stage_fault_samples"].values()), fault


def test_a_foot_losing_its_contact_unannounced():
    """scenarios/trapdoor.yaml: the platform under the left foot drops 2 cm at
    t = 2 s. The contact is lost, the leg yields down to the floor (no contact
    sensing), and balance holds. 4 s of the scenario's 6: over all 6, the sole
    was down and the foot carried its share again by 2.07 s, and in each last
    second from 3.5 s to 6 s the sole's height, the foot's force and the CoM
    error (4.7 to 5.0 mm) stayed as they are at 4 s."""
    result = run(scenario=scenario("trapdoor.yaml", "{duration: 4.0}"), base_dir=SCENARIOS,
                 where="trapdoor", progress=False)
    log, report = result.log, result.report
    assert not report["fell"]
    weight = report["mass_kg"] * 9.81
    measured = log["fz_measured.left_foot"]
    before = (log.t > 1.5) & (log.t < 2.0)
    assert np.all(measured[before] > 0.4 * weight)
    just_after = (log.t > 2.0) & (log.t < 2.05)
    assert measured[just_after].min() < 0.1 * weight  # the contact is lost
    sole = [log[f"point_z.left_foot.{c}"] for c in ("front_outer", "back_inner")]
    assert all(z[before].mean() > 0.02 for z in sole)  # on the platform
    end = log.t > log.t[-1] - 1.0
    assert all(z[end].max() < 0.008 for z in sole)  # down on the floor
    assert np.all(measured[end] > 0.4 * weight)  # carrying its share again
    assert report["final_com_horizontal_error_m"] < 0.01
