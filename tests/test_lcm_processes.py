"""``hyon control`` and ``hyon sim --lockstep`` as two processes over UDP
multicast on the loopback (a port of this test run's own), with the push of
hip_push.yaml moved into the first half second: the robot stands, the
controller answers every tick, nothing fails, and the report is the one of
the same split run in one process over memq://, to the tolerances of
scripts/compare_runs.py."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys

import pytest
from pydrake.lcm import DrakeLcm

from hyon.hardware.controller_side import ControllerLoop, make_controller_process
from hyon.hardware.links import LinkOptions
from hyon.hardware.sim_run import run_station
from hyon.scenario.loading import read_scenario
from tests.conftest import ROOT, SCENARIOS

# hip_push's push (60 N at the pelvis for 0.5 s from 1 s) in 0.5 s: 0.3 s from 0.1 s
SCENARIO = ("{duration: 0.5, controller: {imu: {body: pelvis}}, pushes: [{body: pelvis, "
            "p_BQ: [0.0, 0.0, 0.0], force: [0.0, 60.0, 0.0], start: 0.1, duration: 0.3}]}")
TIMEOUT_S = 5.0  # in lockstep the longest wait for a tick: a loaded machine never skips one


def udpm_url() -> str:
    """A multicast URL on a port no other test run uses at the same time."""
    return f"udpm://239.255.76.67:{20000 + os.getpid() % 20000}?ttl=0"


def compare_reports():
    spec = importlib.util.spec_from_file_location("compare_runs",
                                                  ROOT / "scripts" / "compare_runs.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.compare_reports


def one_process_over_memq() -> dict:
    loaded = read_scenario(SCENARIOS / "hip_push.yaml", SCENARIO)
    options = LinkOptions(url="memq://", lockstep=True, timeout=TIMEOUT_S, wait=30.0)
    lcm = DrakeLcm("memq://")
    process = make_controller_process(loaded.scenario, SCENARIOS, loaded.where, lcm, options)
    loop = ControllerLoop(process, lcm, options)
    return run_station(scenario=loaded.scenario, base_dir=SCENARIOS, where=loaded.where,
                       lcm=lcm, options=options, progress=False, idle=loop.poll).report


def test_two_processes_in_lockstep_over_udpm_are_the_split_run_in_one_process(tmp_path):
    url = udpm_url()
    try:
        DrakeLcm(url)
    except RuntimeError as e:
        pytest.skip(f"UDP multicast cannot open here ({url}): {e}")
    hip_push = str(SCENARIOS / "hip_push.yaml")
    common = ["--scenario-text", SCENARIO, "--lcm", url, "--quiet", "--timeout",
              str(TIMEOUT_S), "--wait", "30"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    controller = subprocess.Popen(
        [sys.executable, "-m", "hyon", "control", hip_push, *common],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path)
    try:
        report = tmp_path / "report.json"
        sim = subprocess.run(
            [sys.executable, "-m", "hyon", "sim", hip_push, *common, "--lockstep",
             "--report", str(report)], capture_output=True, text=True, env=env, cwd=tmp_path,
            timeout=120)
        out, err = controller.communicate(timeout=60)
    finally:
        controller.kill()
    assert sim.returncode == 0, sim.stderr
    assert controller.returncode == 0, err
    assert "Traceback" not in sim.stderr + err
    two = json.loads(report.read_text())
    assert not two["fell"] and two["sim_time_s"] == pytest.approx(0.5)
    assert two["lcm"]["command_fault_steps"] == 0 and two["lcm"]["ticks_not_waited_for"] == 0
    assert two["faults"]["stage_fault_samples"]["state_estimator"] == 0
    assert "answered 502 ticks up to t = 0.500 s, 0 on the fault command; each answer" in err
    one = one_process_over_memq()
    assert one["lcm"].pop("url") == "memq://" and two["lcm"].pop("url") == url
    assert one["max_com_horizontal_error_m"] > 2e-3  # the push is in it
    assert compare_reports()(one, two) == []
