"""``hyon control`` and ``hyon sim --lockstep`` as two processes over UDP
multicast on the loopback (a port of this test run's own): the robot
stands, the controller answers every tick, nothing fails."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from pydrake.lcm import DrakeLcm

from tests.conftest import ROOT, SCENARIOS

SCENARIO = "{duration: 0.3, controller: {imu: {body: pelvis}}}"


def udpm_url() -> str:
    """A multicast URL on a port no other test run uses at the same time."""
    return f"udpm://239.255.76.67:{20000 + os.getpid() % 20000}?ttl=0"


def test_two_processes_in_lockstep_over_udpm(tmp_path):
    url = udpm_url()
    try:
        DrakeLcm(url)
    except RuntimeError as e:
        pytest.skip(f"UDP multicast cannot open here ({url}): {e}")
    hip_push = str(SCENARIOS / "hip_push.yaml")
    common = ["--scenario-text", SCENARIO, "--lcm", url, "--quiet"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    controller = subprocess.Popen(
        [sys.executable, "-m", "hyon", "control", hip_push, *common, "--wait", "30"],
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
    r = json.loads(report.read_text())
    assert not r["fell"] and r["sim_time_s"] == pytest.approx(0.3)
    assert r["lcm"]["command_fault_steps"] == 0 and r["lcm"]["ticks_not_waited_for"] == 0
    assert r["faults"]["stage_fault_samples"]["state_estimator"] == 0
    assert "answered 302 ticks up to t = 0.300 s, 0 on the fault command" in err
