"""The command line: outputs, and one-line errors with exit status 2."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest

from hyon.cli import main
from tests.conftest import ROOT, SCENARIOS

STAND = str(SCENARIOS / "stand.yaml")


def run_cli(capsys, *argv):
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def write(tmp_path, text, name="s.yaml"):
    path = tmp_path / name
    path.write_text(f"base_scenario: {STAND}\n" + text)
    return str(path)


BAD_CASES = [
    # (scenario text layered over stand.yaml, words the error must contain)
    ("durration: 2", ["durration", "valid keys", "duration"]),
    ("robot: {floating_bas: pelvis}", ["robot.floating_bas", "floating_base"]),
    ("duration: abc", ["duration", "number"]),
    ("duration: 0", ["duration", "positive"]),
    ("duration: -3", ["duration", "positive"]),
    ("duration: .nan", ["duration", "positive"]),
    ("robot: {floating_base: torso_x}", ["robot.floating_base", "torso_x", "pelvis"]),
    ("robot: {initial_posture: {l_knees: 0.3}}", ["l_knees", "l_knee"]),
    ("pushes: [{body: hand, force: [0, 1, 0], duration: 1}]", ["pushes[0].body", "hand",
                                                               "l_hand"]),
    ("robot: {model: missing.urdf}", ["robot.model", "missing.urdf"]),
    ("controller: {allocation: qp}", ["controller.allocation", "qp", "pseudo_inverse"]),
    ("pushes: [{body: pelvis, force: [0, 1], duration: 1}]", ["pushes[0].force"]),
    ("robot: {joint_groups: {legs: {joints: [l_kne]}}}", ["joint_groups.legs", "l_kne"]),
    ("duration: [1, 2", ["invalid YAML", "line"]),
]


@pytest.mark.parametrize("text,words", BAD_CASES)
def test_bad_scenario_gives_one_line_error(tmp_path, capsys, text, words):
    path = write(tmp_path, text)
    code, out, err = run_cli(capsys, "run", path, "--quiet")
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("hyon: error: ")
    assert "Traceback" not in err
    for word in words:
        assert word in lines[0], (word, lines[0])
    assert path in lines[0] or "base_scenario" in lines[0]


def test_bad_scenario_text_names_the_option(capsys):
    code, _, err = run_cli(capsys, "run", STAND, "--scenario-text", "{robot: {kp: 3}}")
    assert code == 2
    assert "--scenario-text" in err and "robot.kp" in err


def test_missing_scenario_file(capsys):
    code, _, err = run_cli(capsys, "run", "no/such.yaml")
    assert code == 2 and "no/such.yaml" in err and "no such" in err


def test_existing_report_survives_a_failed_run(tmp_path, capsys):
    report = tmp_path / "r.json"
    report.write_text('{"kept": true}\n')
    code, _, _ = run_cli(capsys, "run", write(tmp_path, "duration: -1"), "--report",
                         str(report))
    assert code == 2
    assert json.loads(report.read_text()) == {"kept": True}


def test_run_writes_report_and_graphviz(tmp_path, capsys):
    report, dot = tmp_path / "r.json", tmp_path / "d.dot"
    code, out, _ = run_cli(capsys, "run", STAND, "--scenario-text", "{duration: 0.2}",
                           "--report", str(report), "--graphviz", str(dot), "--quiet")
    assert code == 0
    data = json.loads(report.read_text())
    for key in ("fell", "sim_time_s", "wall_time_s", "max_com_horizontal_error_m",
                "final_com_horizontal_error_m"):
        assert key in data
    assert set(data["foot_force_z"]) == {"left_foot", "right_foot"}
    for foot in data["foot_force_z"].values():
        assert set(foot) >= {"rms_error_N", "mean_measured_N", "mean_desired_N"}
    text = dot.read_text()
    for stage in ("kinematics", "balancer", "cop_clamp", "allocator", "torque_mapping",
                  "torque_servo", "pushes"):
        assert stage in text
    assert "stood: 0.20 s, no fall" in out and f"wrote {report}" in out
    shown = re.search(r"largest lift above the ground \(lowest point / highest point\): "
                      r"left_foot (\S+) / (\S+) mm, right_foot", out)
    left = data["contact_bodies"]["left_foot"]
    assert shown and float(shown[1]) == pytest.approx(1e3 * left["max_lift_m"], abs=0.05)
    assert float(shown[2]) == pytest.approx(1e3 * left["max_point_lift_m"], abs=0.05)


def test_subprocess_bad_input_has_no_traceback(tmp_path):
    path = write(tmp_path, "robot: {contacts: [{body: l_fot, points: [{p_BS: [0, 0, 0]}]}]}")
    proc = subprocess.run([sys.executable, "-m", "hyon", "run", path], capture_output=True,
                          text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert "robot.contacts[0].body" in proc.stderr and "l_foot" in proc.stderr
