"""The paper's experiments (section 3), shortened for CI: logs, Fig. 6, reports.

Each run keeps its scenario's forces and shifts the pushes earlier, so the
behaviours the paper reports are asserted on a few simulated seconds.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from hyon.cli import main
from hyon.measure.logs import RunLog, read_log
from hyon.measure.metrics import (
    ExperimentStats,
    PullRequests,
    Settling,
    experiment_report,
    settling_time,
    support_height,
)
from hyon.measure.plots import PANEL_TITLES, fig6
from hyon.measure.report import BalanceStats
from hyon.sim.run import run
from tests.conftest import SCENARIOS, scenario

GRAVITY = 9.81


def shortened(name: str, duration: float, starts: list[float]):
    """The shipped scenario ``name``, ``duration`` long, pushes starting at ``starts``."""
    s = scenario(name)
    s.duration = duration
    assert len(s.pushes) == len(starts)
    for push, start in zip(s.pushes, starts, strict=True):
        push.start = start
    return run(scenario=s, base_dir=SCENARIOS, where=name, progress=False)


@pytest.fixture(scope="module")
def session():
    """paper_session.yaml's hip and torso pushes, 1.3 s apart instead of 17.5 s."""
    return shortened("paper_session.yaml", 3.0, [0.6, 1.9])


def test_paper_session_tracks_forces_and_cop_through_both_pushes(session):
    report = session.report
    assert not report["fell"]
    assert [p["body"] for p in report["pushes"]] == ["pelvis", "torso"]
    weight = report["mass_kg"] * GRAVITY
    for label, foot in report["foot_force_z"].items():
        assert foot["rms_error_N"] < 0.05 * weight, label
        assert report["foot_force_rms_error_of_weight"][label] < 0.05
    assert report["cop_tracking_rms_error_m"] < 0.01
    for push in report["pushes"]:
        assert push["applied"]
        assert push["peak_com_deviation_m"] > 0.005  # the push moved the robot
        assert push["peak_displacement_m"] > push["peak_com_deviation_m"]  # and it yielded
        assert push["settling_time_s"] is not None


def test_fig6_has_the_four_panels(session):
    fig = fig6(session.log)
    axes = fig.axes
    assert [ax.get_title(loc="left") for ax in axes] == list(PANEL_TITLES)
    labels = [[line.get_label() for line in ax.get_lines()] for ax in axes]
    assert any(lbl.startswith("y_P (actual") for lbl in labels[0])
    assert "y_P,des" in labels[0] and "y_C (CoM)" in labels[0]
    assert "base roll" in labels[1] and "torso_flexion" in labels[1]
    assert [lbl.split("\n")[0] for lbl in labels[2]] == ["l_hip_adduction", "r_hip_adduction"]
    assert {"left_foot measured", "left_foot desired", "right_foot measured",
            "right_foot desired"} <= set(labels[3])
    assert len(axes[0].patches) == 2  # both pushes marked


def test_log_columns_come_from_the_physics(session):
    log = session.log
    for name in ("com_y", "cop_y", "desired_cop_y", "base_roll", "base_pitch",
                 "fz_measured.left_foot", "fz_desired.right_foot", "q.l_knee",
                 "tau.torso_flexion", "push0.force_y", "push1.point_z"):
        assert name in log.columns, name
        assert log[name].shape == log.t.shape
    # Measured vertical forces add up to the weight while standing still.
    quiet = (log.t > 0.4) & (log.t < 0.6)
    total = log["fz_measured.left_foot"][quiet] + log["fz_measured.right_foot"][quiet]
    assert total.mean() == pytest.approx(session.report["mass_kg"] * GRAVITY, rel=0.01)
    # The push columns hold the force only while it acts.
    active = (log.t >= 0.6) & (log.t < 1.1)
    assert np.all(log["push0.force_y"][active] == 60.0)
    assert np.all(log["push0.force_y"][~active] == 0.0)


def test_arm_yields_to_a_hand_push_while_the_com_stays():
    report = shortened("arm_compliance.yaml", 1.6, [0.5]).report
    push = report["pushes"][0]
    assert push["force_N"] == [20.0, 0.0, 0.0] and push["end_s"] - push["start_s"] == 1.0
    assert not report["fell"]
    assert push["peak_displacement_m"] >= 0.05
    assert push["peak_com_deviation_m"] <= 0.01


def test_knee_follows_a_push_in_the_upright_posture():
    result = shortened("knee_push.yaml", 1.6, [0.5])
    push = result.report["pushes"][0]
    assert push["force_N"] == [20.0, 0.0, 0.0] and push["end_s"] - push["start_s"] == 1.0
    assert not result.report["fell"]
    assert push["peak_displacement_m"] >= 0.02
    assert result.log["q.l_knee"].max() - result.log["q.l_knee"][0] > 0.05  # [rad]


def test_uneven_ground_foot_ends_flat_on_the_step():
    report = run(scenario=scenario("uneven_ground.yaml", "{duration: 1.5}"),
                 base_dir=SCENARIOS, where="uneven_ground.yaml", progress=False).report
    assert not report["fell"]
    left, right = report["contact_bodies"]["left_foot"], report["contact_bodies"]["right_foot"]
    assert left["flat_on_height_m"] == pytest.approx(0.02)
    assert right["flat_on_height_m"] == pytest.approx(0.0)
    assert left["final_point_support_heights_m"]["back_inner"] is None  # it hangs
    assert left["final_point_gaps_m"]["back_inner"] > 0.01
    # Both feet stay down (their lowest point), while the left one's back
    # inner point hangs over the step's edge.
    assert max(left["max_lift_m"], right["max_lift_m"]) < 0.002
    assert left["max_point_lift_m"] >= left["final_point_gaps_m"]["back_inner"]


def test_cli_writes_log_csv_and_plot(tmp_path, capsys):
    npz, table, png, report = (tmp_path / n for n in ("l.npz", "l.csv", "f.png", "r.json"))
    code = main(["run", str(SCENARIOS / "paper_session.yaml"), "--scenario-text",
                 "{duration: 0.2}", "--quiet", "--log", str(npz), "--log", str(table),
                 "--plot", str(png), "--report", str(report)])
    assert code == 0
    log = read_log(npz)
    assert log.meta["feet"] == ["left_foot", "right_foot"]
    assert [p["start"] for p in log.pushes] == [18.5, 36.0]
    assert log.t[-1] == pytest.approx(0.2)
    with table.open() as f:
        rows = list(csv.reader(f))
    assert rows[0][0] == "t" and set(log.columns) == set(rows[0][1:])
    assert len(rows) == 1 + log.t.size
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    data = json.loads(report.read_text())
    for key in ("cop_tracking_rms_error_m", "pushes", "foot_force_z", "contact_bodies"):
        assert key in data
    assert [p["applied"] for p in data["pushes"]] == [False, False]


@pytest.mark.parametrize("text,words", [
    ("plot: {axis: z}", ["plot.axis", "'z'", "x, y"]),
    ("plot: {base_angle: tilt}", ["plot.base_angle", "pitch, roll, yaw"]),
    ("plot: {hip_joints: [l_hip_abduction]}", ["plot.hip_joints", "l_hip_abduction",
                                                "l_hip_adduction"]),
    ("ground: {steps: [{center: [0, 0, 0.01], size: [0.1, 0, 0.02]}]}",
     ["ground.steps[0].size", "positive"]),
    ("report: {settle_tolerance: 0}", ["report.settle_tolerance"]),
])
def test_bad_experiment_settings_give_one_line_errors(tmp_path, capsys, text, words):
    path = tmp_path / "s.yaml"
    path.write_text(f"base_scenario: {SCENARIOS / 'stand.yaml'}\n{text}\n")
    code = main(["run", str(path), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and str(path) in err
    for word in words:
        assert word in err, (word, err)


def test_bad_log_suffix(capsys):
    code = main(["run", str(SCENARIOS / "stand.yaml"), "--log", "signals.txt"])
    err = capsys.readouterr().err
    assert code == 2 and "--log signals.txt" in err and ".csv, .npz" in err


def test_settling_time():
    t = np.linspace(0.0, 2.0, 201)
    error = np.where(t < 1.2, 0.02, 0.001)
    assert settling_time(t, error, 1.0, 0.005) == pytest.approx(0.2)
    assert settling_time(t, np.full_like(t, 0.001), 1.0, 0.005) == 0.0
    assert settling_time(t, np.full_like(t, 0.02), 1.0, 0.005) is None


def test_settling_time_fed_in_chunks_equals_the_whole_series():
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 2.0, 401)
    for error in (np.where(t < 1.2, 0.02, 0.001), np.where(t < 1.99, 0.02, 0.001),
                  np.full_like(t, 0.001), np.full_like(t, 0.02),
                  0.006 + 0.004 * np.sin(40.0 * t) * np.exp(-t)):
        whole = settling_time(t, error, 1.0, 0.005)
        for _ in range(20):
            cuts = np.unique(np.concatenate([[0, t.size], rng.integers(0, t.size, 6)]))
            settling = Settling(1.0, 0.005)
            for a, b in zip(cuts[:-1], cuts[1:], strict=True):
                settling.add(t[a:b], error[a:b])
            assert settling.result() == whole


def in_chunks(log: RunLog, cuts) -> list[RunLog]:
    cuts = [0, *cuts, log.t.size]
    return [RunLog(log.t[a:b], {n: v[a:b] for n, v in log.columns.items()}, log.meta)
            for a, b in zip(cuts[:-1], cuts[1:], strict=True)]


def same_numbers(a, b, path=""):
    """Equal structure; floats equal to rounding (sums added chunk by chunk)."""
    if isinstance(b, dict):
        assert list(a) == list(b), path
        for k in b:
            same_numbers(a[k], b[k], f"{path}.{k}")
    elif isinstance(b, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            same_numbers(x, y, f"{path}[{i}]")
    elif isinstance(b, float):
        assert a == pytest.approx(b, rel=1e-12, abs=1e-15), path
    else:
        assert a == b, path


@pytest.mark.parametrize("cuts", [[], [1], [250, 251, 300, 949, 950, 1400],
                                  list(range(7, 1500, 97))])
def test_report_statistics_fed_in_chunks_equal_the_whole_log(session, cuts):
    log = session.log
    stats = ExperimentStats(log.meta)
    balance = BalanceStats(log.feet, log.meta["settle_time"])
    for chunk in in_chunks(log, cuts):
        stats.add(chunk)
        balance.add(chunk)
    same_numbers(stats.result(), experiment_report(log))
    whole = BalanceStats(log.feet, log.meta["settle_time"])
    whole.add(log)
    same_numbers(balance.result(), whole.result())
    for key, value in {**whole.result(), **experiment_report(log)}.items():
        same_numbers(session.report[key], value, key)  # and the run's own report


def test_statistics_from_settle_time_fall_back_to_the_last_sample(session):
    short = session.log.sliced(0.3)  # ends before settle_time (0.5 s)
    report = experiment_report(short)
    balance = BalanceStats(short.feet, 0.5)
    balance.add(short)
    last = short.at(-1)
    err = last["fz_measured.left_foot"][0] - last["fz_desired.left_foot"][0]
    assert balance.result()["force_statistics_from_s"] == last.t[0]
    assert balance.result()["foot_force_z"]["left_foot"]["rms_error_N"] == pytest.approx(abs(err))
    assert report["foot_force_rms_error_of_weight"]["left_foot"] == pytest.approx(
        abs(err) / (short.meta["mass_kg"] * GRAVITY))


def test_support_height_is_the_highest_step_under_a_point():
    log = RunLog(np.zeros(1), {}, {"ground_steps": [
        {"center": [0.0, 0.0, 0.01], "size": [0.2, 0.2, 0.02]},
        {"center": [0.05, 0.0, 0.02], "size": [0.1, 0.1, 0.04]}]})
    assert support_height(log, 0.5, 0.0) == 0.0
    assert support_height(log, -0.05, 0.0) == pytest.approx(0.02)
    assert support_height(log, 0.05, 0.0) == pytest.approx(0.04)


def test_results_summary_from_a_report(session, tmp_path):
    from hyon.commands.results import EXPERIMENTS, write_summary
    from hyon.measure.metrics import plotted_ranges

    report = {**session.report, "allocation_method": "feasible",
              "plotted_ranges": plotted_ranges(session.log)}
    assert report["plotted_ranges"]["com_y [mm]"][1] > 5.0
    assert set(report["plotted_ranges"]) >= {"cop_y [mm]", "base_roll [deg]",
                                              "q.l_hip_adduction [deg]",
                                              "fz_measured.left_foot [N]"}
    write_summary(tmp_path, {"paper_session": report})
    lines = (tmp_path / "summary.md").read_text().splitlines()
    row = next(line for line in lines if line.startswith("| paper_session "))
    assert EXPERIMENTS[0].paper in row and "pelvis: CoM" in row and "torso: CoM" in row
    assert f"{1e3 * report['cop_tracking_rms_error_m']:.1f}" in row


def test_results_unknown_experiment(capsys):
    code = main(["results", "--only", "fig9"])
    err = capsys.readouterr().err
    assert code == 2 and "--only fig9" in err and "paper_session" in err


def test_a_zero_force_off_by_rounding_is_not_a_pull():
    """A point at its pyramid's apex comes out of the allocation 1e-13 N
    either side of zero: no pull; a real pull is counted with its size."""
    t = np.array([0.0, 0.1, 0.2, 0.3])
    columns = {"point_fz_desired.a": np.array([100.0, -1e-13, 0.0, -2.5]),
               "point_fz_desired.b": np.array([200.0, 50.0, -3e-13, 80.0])}
    pulls = PullRequests(["a", "b"], 0.0)
    pulls.add(RunLog(t, columns))
    assert pulls.result()["commanded_pulls"] == {"pull_sample_fraction": 0.25,
                                                 "max_pull_N": 2.5}
