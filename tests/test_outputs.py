"""Output paths: checked before the run, written atomically, nothing at the
path destroyed; and the terminal's progress lines, --version, the summary."""

from __future__ import annotations

import errno
import importlib.metadata
import io
import json
import os
import stat
from pathlib import Path

import numpy as np
import pytest

import hyon.outputs
import hyon.progress
import hyon.sim.run
from hyon.cli import main
from hyon.measure import plots
from hyon.measure.report import outcome_line
from hyon.outputs import check_output, write_output
from hyon.progress import Progress
from hyon.scenario.errors import ScenarioError
from hyon.scenario.loading import load_scenario, read_scenario
from tests.conftest import SCENARIOS

STAND = str(SCENARIOS / "stand.yaml")
SHORT = "{duration: 0.05}"


def run_cli(capsys, *argv):
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.fixture
def no_simulation(monkeypatch):
    """Fails the test if anything is built or simulated."""
    def refuse(*args, **kwargs):
        raise AssertionError("the run started although an output was refused")
    monkeypatch.setattr(hyon.sim.run, "run", refuse)
    monkeypatch.setattr("hyon.sim.build.make_assembly", refuse)
    monkeypatch.setattr("hyon.cli.viewer_for", refuse)


def assert_one_line_error(code, err, *words):
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hyon: error: "), err
    for word in words:
        assert word in lines[0], (word, lines[0])


def test_a_device_node_is_refused_and_unchanged(capsys, no_simulation):
    before = os.stat("/dev/null")
    code, _, err = run_cli(capsys, "run", STAND, "--quiet", "--scenario-text", SHORT,
                           "--report", "/dev/null")
    assert_one_line_error(code, err, "--report /dev/null", "device")
    after = os.stat("/dev/null")
    assert stat.S_ISCHR(after.st_mode) and after.st_rdev == before.st_rdev


def test_a_fifo_is_refused_and_unchanged(tmp_path, capsys, no_simulation):
    fifo = tmp_path / "r.json"
    os.mkfifo(fifo)
    code, _, err = run_cli(capsys, "run", STAND, "--quiet", "--scenario-text", SHORT,
                           "--report", str(fifo))
    assert_one_line_error(code, err, "FIFO")
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json"]


def test_a_symlink_stays_a_link_and_its_target_holds_the_report(tmp_path, capsys):
    target = tmp_path / "kept" / "report.json"
    target.parent.mkdir()
    target.write_text("old\n")
    link = tmp_path / "r.json"
    link.symlink_to(target)
    code, out, _ = run_cli(capsys, "run", STAND, "--quiet", "--scenario-text", SHORT,
                           "--report", str(link))
    assert code == 0 and f"wrote {link}" in out
    assert link.is_symlink() and Path(os.readlink(link)) == target
    assert json.loads(target.read_text())["sim_time_s"] == pytest.approx(0.05)
    leftovers = [p.name for p in target.parent.iterdir()] + [p.name for p in tmp_path.iterdir()]
    assert not [n for n in leftovers if n.endswith(".tmp")]


def test_a_symlink_to_a_fifo_is_refused(tmp_path, capsys, no_simulation):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    link = tmp_path / "r.json"
    link.symlink_to(fifo)
    code, _, err = run_cli(capsys, "run", STAND, "--quiet", "--scenario-text", SHORT,
                           "--report", str(link))
    assert_one_line_error(code, err, "FIFO")
    assert link.is_symlink() and stat.S_ISFIFO(os.stat(link).st_mode)


def unwritable_log_paths(tmp_path) -> list[tuple[str, str]]:
    """Log paths no user can write, root included: (path, words of the error)."""
    (tmp_path / "file").write_text("a regular file\n")
    cases = [(str(tmp_path / "no" / "such" / "log.npz"), "does not exist"),
             (str(tmp_path / "file" / "log.npz"), "is not a folder")]
    if Path("/sys").is_dir():  # sysfs takes no new files, whoever asks
        cases.append(("/sys/log.npz", "cannot write in /sys"))
    return cases


def test_an_unwritable_log_is_refused_before_the_run(tmp_path, capsys, no_simulation):
    for path, words in unwritable_log_paths(tmp_path):
        code, _, err = run_cli(capsys, "run", STAND, "--quiet", "--scenario-text", SHORT,
                               "--report", str(tmp_path / "r.json"), "--log", path)
        assert_one_line_error(code, err, f"--log {path}", words)
        assert not (tmp_path / "r.json").exists()


def test_every_input_of_the_run_is_refused_as_an_output(tmp_path, capsys, no_simulation):
    base = tmp_path / "base.yaml"
    base.write_text(f"base_scenario: {STAND}\nduration: 0.05\n")
    top = tmp_path / "top.yaml"
    top.write_text("base_scenario: base.yaml\n")
    model = load_scenario(top).robot.model
    link = tmp_path / "link.json"
    link.symlink_to(top)
    texts = {p: p.read_bytes() for p in (base, top, Path(model), Path(STAND))}
    for option, path in (("--report", top), ("--report", base), ("--log", STAND),
                         ("--graphviz", model), ("--report", link)):
        code, _, err = run_cli(capsys, "run", str(top), "--quiet", option, str(path))
        assert_one_line_error(code, err, f"{option} {path}", "is an input of this run")
    assert {p: p.read_bytes() for p in texts} == texts
    assert link.is_symlink()


def test_the_scenario_file_as_report_is_refused_and_unchanged(tmp_path, capsys,
                                                               no_simulation):
    scenario = tmp_path / "s.json"  # JSON is YAML: a scenario file may be named so
    scenario.write_text(json.dumps({"base_scenario": STAND, "duration": 0.05}))
    before = scenario.read_text()
    code, _, err = run_cli(capsys, "run", str(scenario), "--quiet", "--report", str(scenario))
    assert_one_line_error(code, err, "is an input of this run")
    assert scenario.read_text() == before


@pytest.mark.parametrize("option,path,words", [
    ("--plot", "p.xyz", ["--plot", "p.xyz", ".png", ".svg"]),
    ("--plot", "p.txt", [".txt", ".pdf"]),
    ("--log", "l.json", [".npz", ".csv"]),
    ("--graphviz", "d.svg", [".dot"]),
    ("--report", "r", ["no suffix", ".json"]),
    ("--html", "h.png", [".html"]),
    ("--report", "r.json/", ["names a folder"]),
    ("--log", "-", ["standard output"]),
])
def test_a_format_the_writer_cannot_produce_is_refused(tmp_path, capsys, no_simulation,
                                                        option, path, words):
    code, _, err = run_cli(capsys, "run", STAND, "--quiet", "--scenario-text", SHORT, option,
                           path if path == "-" else f"{tmp_path}/{path}")
    assert_one_line_error(code, err, *words)
    assert list(tmp_path.iterdir()) == []


def test_a_folder_and_a_repeated_output_are_refused(tmp_path, capsys, no_simulation):
    code, _, err = run_cli(capsys, "run", STAND, "--quiet", "--report", str(tmp_path))
    assert_one_line_error(code, err, "is a folder")
    log = str(tmp_path / "l.npz")
    code, _, err = run_cli(capsys, "run", STAND, "--quiet", "--log", log, "--log", log)
    assert_one_line_error(code, err, "each output needs its own file")


def test_dash_writes_the_report_to_stdout(capsys):
    code, out, err = run_cli(capsys, "run", STAND, "--quiet", "--scenario-text", SHORT,
                             "--report", "-")
    assert code == 0
    report = json.loads(out)  # nothing else on stdout: the summary went to stderr
    assert report["fell"] is False and report["sim_time_s"] == pytest.approx(0.05)
    assert "stood: 0.05 s, no fall" in err


def test_an_empty_report_path_writes_nothing_and_says_nothing(tmp_path, capsys,
                                                              monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run_cli(capsys, "run", STAND, "--quiet", "--scenario-text", SHORT,
                             "--report", "")
    assert code == 0 and err == "" and "wrote" not in out
    assert list(tmp_path.iterdir()) == []


def test_a_failed_write_keeps_the_other_outputs(tmp_path, capsys, monkeypatch):
    report, log, plot = tmp_path / "r.json", tmp_path / "l.npz", tmp_path / "p.png"
    report.write_text('{"kept": true}\n')
    replace = os.replace

    def full_disk(src, dst):
        if Path(dst).name == "r.json":
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        replace(src, dst)
    monkeypatch.setattr(hyon.outputs.os, "replace", full_disk)
    code, out, err = run_cli(capsys, "run", STAND, "--quiet", "--scenario-text", SHORT,
                             "--report", str(report), "--log", str(log), "--plot", str(plot))
    assert_one_line_error(code, err, f"--report {report}", "No space left on device")
    assert json.loads(report.read_text()) == {"kept": True}
    assert log.stat().st_size > 0 and plot.read_bytes()[:4] == b"\x89PNG"
    assert f"wrote {plot}" in out and f"wrote {report}" not in out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["l.npz", "p.png", "r.json"]


def test_the_atomic_writer(tmp_path):
    path = tmp_path / "a.txt"
    path.write_text("old")
    path.chmod(0o640)

    def broken(f):
        f.write(b"half")
        raise OSError(errno.EIO, "Input/output error")
    with pytest.raises(ScenarioError, match="--x .*a.txt: cannot write: Input/output error"):
        write_output(path, broken, "--x")
    assert path.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["a.txt"]
    write_output(path, "new")
    assert path.read_text() == "new" and stat.S_IMODE(path.stat().st_mode) == 0o640
    dangling = tmp_path / "link.txt"
    dangling.symlink_to(tmp_path / "made.txt")
    write_output(dangling, b"bytes")
    assert dangling.is_symlink() and (tmp_path / "made.txt").read_bytes() == b"bytes"
    with pytest.raises(ScenarioError, match="device node"):
        write_output("/dev/null", "x")


def test_check_output_names_the_choices(tmp_path):
    assert check_output(None, "--x", ("json",)) is None
    assert check_output("", "--x", ("json",)) is None
    with pytest.raises(ScenarioError, match="the path is empty"):
        check_output("", "-o", ("svg",), allow_empty=False)
    out = check_output(str(tmp_path / "r.JSON"), "--report", ("json",))
    assert out.format == "json" and not out.stdout
    assert check_output("-", "--report", ("json",), stdout=True).stdout
    assert list(tmp_path.iterdir()) == []  # checking leaves nothing behind


def test_scenario_inputs_follow_the_base_chain(tmp_path):
    base = tmp_path / "base.yaml"
    base.write_text(f"base_scenario: {STAND}\n")
    top = tmp_path / "top.yaml"
    top.write_text("base_scenario: base.yaml\n")
    files = list(read_scenario(top).inputs)
    assert files[:3] == [top, base, Path(STAND)]
    assert files[3].suffix == ".urdf" and files[3].is_file()
    assert len(files) == 4


def chain_two_levels_up(tmp_path) -> tuple[Path, Path, Path]:
    """top.yaml in a/b/ over ../mid.yaml (a/) over ../base.json (the root):
    each base_scenario relative to its own file. And a decoy a/base.json,
    where ../base.json would land relative to top.yaml's folder. JSON is
    YAML, so a report may be named like the grandparent."""
    (tmp_path / "a" / "b").mkdir(parents=True)
    base = tmp_path / "base.json"
    base.write_text(json.dumps({"base_scenario": STAND, "duration": 0.25}))
    (tmp_path / "a" / "mid.yaml").write_text("base_scenario: ../base.json\n")
    decoy = tmp_path / "a" / "base.json"
    decoy.write_text(json.dumps({"base_scenario": STAND, "duration": 0.5}))
    top = tmp_path / "a" / "b" / "top.yaml"
    top.write_text("base_scenario: ../mid.yaml\n")
    return top, base, decoy


def test_a_base_scenario_two_levels_up_is_refused_as_an_output(tmp_path, capsys,
                                                                no_simulation):
    top, base, _ = chain_two_levels_up(tmp_path)
    before = base.read_bytes()
    for option in ("--report", "--graphviz", "--log"):
        code, _, err = run_cli(capsys, "run", str(top), "--quiet", option, str(base))
        assert_one_line_error(code, err, f"{option} {base}", "is an input of this run")
    code, _, err = run_cli(capsys, "diagram", str(top), "-o", str(base))
    assert_one_line_error(code, err, f"-o {base}", "is an input of this run")
    assert base.read_bytes() == before


def test_a_base_path_relative_to_its_own_file_is_the_one_loaded_and_protected(tmp_path):
    top, base, decoy = chain_two_levels_up(tmp_path)
    loaded = read_scenario(top)
    assert loaded.scenario.duration == 0.25  # the grandparent's, not the decoy's 0.5
    assert any(os.path.samefile(f, base) for f in loaded.inputs)
    assert not any(os.path.samefile(f, decoy) for f in loaded.inputs)
    with pytest.raises(ScenarioError, match="is an input of this run"):
        check_output(base, "--report", ("json",), loaded.inputs)
    assert check_output(decoy, "--report", ("json",), loaded.inputs).path == str(decoy)


def test_diagram_and_results_outputs_are_checked_first(tmp_path, capsys, no_simulation):
    code, _, err = run_cli(capsys, "diagram", STAND, "-o", "/dev/null")
    assert_one_line_error(code, err, "-o /dev/null", "device")
    code, _, err = run_cli(capsys, "diagram", STAND, "-o", STAND)
    assert_one_line_error(code, err, "is an input of this run")
    (tmp_path / "file").write_text("")
    code, _, err = run_cli(capsys, "results", "--out", str(tmp_path / "file"),
                           "--only", "hip_push")
    assert_one_line_error(code, err, "--out", "is not a folder")
    os.mkfifo(tmp_path / "hip_push.json")
    code, _, err = run_cli(capsys, "results", "--out", str(tmp_path), "--only", "hip_push")
    assert_one_line_error(code, err, "hip_push.json", "FIFO")


class Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_progress_off_a_terminal_is_a_plain_line_every_few_seconds(monkeypatch):
    clock = Clock()
    monkeypatch.setattr(hyon.progress.time, "perf_counter", clock)
    stream = io.StringIO()
    bar = Progress(12.0, stream=stream, every_s=5.0)
    assert not bar.terminal  # a StringIO is no terminal
    for second in range(13):
        clock.now = float(second)
        bar.update(second, f"{second} s")
    bar.close()
    text = stream.getvalue()
    assert "\r" not in text
    assert text.splitlines() == ["  0 s", "  5 s", "  10 s", "  12 s"]


def test_progress_on_a_terminal_redraws_one_line():
    stream = io.StringIO()
    with Progress(4.0, stream=stream, terminal=True) as bar:
        bar.update(1.0, "one")
        bar.update(4.0, "four")
    text = stream.getvalue()
    assert text.count("\r") == 2 and text.endswith("\n") and text.count("\n") == 1
    assert "[" + "#" * 30 + "] four" in text


def test_a_run_logged_to_a_file_gets_plain_progress_lines(capsys, monkeypatch):
    monkeypatch.setattr(hyon.sim.run, "PROGRESS_AFTER_S", 0.0)
    code, _, err = run_cli(capsys, "run", STAND, "--scenario-text", "{duration: 0.3}")
    assert code == 0 and "\r" not in err
    lines = [line for line in err.splitlines() if "s sim" in line]
    assert len(lines) == 2 and lines[-1].split()[0] == "0.30/0.30", err


def test_version(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"hyon {importlib.metadata.version('hyon')}"


def test_the_summary_is_written_for_people():
    assert outcome_line({"fell": False, "sim_time_s": 10.0}) == "stood: 10.00 s, no fall"
    assert (outcome_line({"fell": True, "fall_time_s": 0.7131, "fall_reason": "CoM height",
                          "sim_time_s": 0.72}) == "fell at 0.713 s (CoM too low)")


def synthetic_log(push_start: float = 1.0):
    """A log with two identical hip traces and one push, as a symmetric
    lateral push gives."""
    from hyon.measure.logs import RunLog

    t = np.linspace(0.0, 3.0, 301)
    bump = np.exp(-((t - 1.3) / 0.2) ** 2)
    cols = {"support_center_y": 0 * t, "cop_y": 0.08 * bump, "desired_cop_y": 0.07 * bump,
            "com_y": 0.01 * bump, "base_roll": 0.004 * bump, "q.torso": 0.06 * bump,
            "q.l_hip": -0.03 * bump, "q.r_hip": -0.03 * bump + 1e-5,
            "fz_measured.left": 460 + 250 * bump, "fz_desired.left": 460 + 260 * bump,
            "fz_measured.right": 460 - 250 * bump, "fz_desired.right": 460 - 260 * bump}
    meta = {"feet": ["left", "right"], "settle_time": 0.0,
            "plot": {"axis": "y", "base_angle": "roll", "torso_joints": ["torso"],
                     "hip_joints": ["l_hip", "r_hip"]},
            "pushes": [{"body": "pelvis", "force": [0.0, 60.0, 0.0], "start": push_start,
                        "duration": 0.5, "p_BQ": [0, 0, 0]}]}
    return RunLog(t, cols, meta)


def test_plot_shows_the_cmp_only_with_a_desired_moment():
    for moment, shown in ((0.0, False), (2.0, True)):
        log = synthetic_log()
        bump = log["cop_y"] / 0.08
        log.columns.update({"cmp_x": 0 * bump, "cmp_y": 0.06 * bump,
                            "desired_moment_x": moment * bump, "desired_moment_y": 0 * bump,
                            "desired_moment_z": 0 * bump})
        fig = plots.fig6(log)
        lines = {line.get_label(): line for line in fig.axes[0].get_lines()}
        assert ("y_CMP (desired)" in lines) == shown
        if shown:
            np.testing.assert_allclose(lines["y_CMP (desired)"].get_ydata(), 60.0 * bump)
        plots.plt.close(fig)


def test_plot_traces_on_top_of_each_other_both_show():
    fig = plots.fig6(synthetic_log())
    hips = fig.axes[2]
    first, second = hips.get_lines()
    assert first.get_linestyle() == "-" and second.get_linestyle() not in ("-", "None")
    labels = hips.get_legend_handles_labels()[1]
    assert labels[0] == "l_hip" and "r_hip" in labels[1] and "on l_hip" in labels[1]
    torso = fig.axes[1]  # base roll and torso differ: both solid
    assert [line.get_linestyle() for line in torso.get_lines()] == ["-", "-"]
    plots.plt.close(fig)


def test_plot_shades_each_swing_and_marks_its_touch_down():
    import matplotlib.colors

    log = synthetic_log()
    steps = [{"time_s": 1.1, "foot": "left_foot", "touchdown_time_s": 1.35},
             {"time_s": 2.0, "foot": "right_foot", "touchdown_time_s": None}]
    fig = plots.fig6(log, steps=steps)
    orange = matplotlib.colors.to_rgba(plots.STEP_COLOR)
    for ax in fig.axes:
        spans = [p for p in ax.patches
                 if matplotlib.colors.to_rgba(p.get_facecolor())[:3] == orange[:3]]
        extents = sorted(tuple(np.round(p.get_x() + np.array([0.0, p.get_width()]), 6))
                         for p in spans)
        # the second foot never landed: its swing runs to the end of the log
        assert extents == [(1.1, 1.35), (2.0, round(float(log.t[-1]), 6))]
        downs = [line for line in ax.get_lines() if line.get_linestyle() == "-."]
        assert [line.get_xdata()[0] for line in downs] == [1.35]
    labels = [t.get_text() for t in fig.axes[0].texts]
    assert "step 1: left_foot" in labels and "step 2: right_foot" in labels
    assert "swing" in fig.axes[0].get_legend_handles_labels()[1]
    plots.plt.close(fig)
    fig = plots.fig6(log)  # no steps: nothing orange
    assert not [p for ax in fig.axes for p in ax.patches
                if matplotlib.colors.to_rgba(p.get_facecolor())[:3] == orange[:3]]
    plots.plt.close(fig)


@pytest.mark.parametrize("start", [1.0, 0.05])
def test_plot_push_label_clear_of_its_marker_and_the_traces(start):
    import matplotlib.text

    log = synthetic_log(start)
    fig = plots.fig6(log, plots.run_title("hip_push.yaml", 3.0, log.pushes))
    renderer = fig.canvas.get_renderer()
    ax = fig.axes[0]
    label = next(a for a in ax.texts if isinstance(a, matplotlib.text.Annotation))
    assert label.get_text() == "pelvis 60 N"
    box = label.get_window_extent(renderer)
    marker = ax.get_lines()[-1]
    assert marker.get_marker() == "v"
    x, y = ax.get_xaxis_transform().transform((start, 1.0))
    radius = marker.get_markersize() / 72 * fig.dpi / 2
    assert box.x0 > x + radius or box.y0 > y + radius  # beside or above, not on it
    assert box.y0 >= ax.get_window_extent(renderer).y1  # above the traces
    assert not box.overlaps(ax.title.get_window_extent(renderer))
    assert fig.get_suptitle() == (f"hip_push.yaml, 3 s: push on pelvis (0, 60, 0) N "
                                        f"from {start:g} s to {start + 0.5:g} s")
    plots.plt.close(fig)


def test_plot_suffix_picks_the_format_and_the_path_is_printed(tmp_path, capsys):
    plot = tmp_path / "p.svg"
    code, out, _ = run_cli(capsys, "run", STAND, "--quiet", "--scenario-text", SHORT,
                           "--plot", str(plot))
    assert code == 0 and f"wrote {plot}" in out
    assert "<svg" in plot.read_text()


def test_an_output_folder_is_checked_with_the_files_it_will_hold(tmp_path):
    from hyon.outputs import check_output_folder

    nested = tmp_path / "a" / "b"
    assert check_output_folder(nested, "--out") == nested
    assert not (tmp_path / "a").exists()  # checking creates nothing
    with pytest.raises(ScenarioError, match="--out .*does not exist"):
        check_output_folder(nested, "--out", create=False)
    (tmp_path / "file").write_text("")
    with pytest.raises(ScenarioError, match="is not a folder"):
        check_output_folder(tmp_path / "file" / "sub", "--out")
    os.mkfifo(tmp_path / "results.csv")
    with pytest.raises(ScenarioError, match="results.csv: is a FIFO"):
        check_output_folder(tmp_path, "--out", files=["results.json", "results.csv"])
    spec = tmp_path / "results.json"
    spec.write_text("{}")
    with pytest.raises(ScenarioError, match="is an input of this run"):
        check_output_folder(tmp_path, "--out", inputs=[spec], files=["results.json"])


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write a read-only file")
def test_a_read_only_file_is_refused(tmp_path):
    path = tmp_path / "r.json"
    path.write_text("kept")
    path.chmod(0o444)
    with pytest.raises(ScenarioError, match="read-only"):
        check_output(path, "--report", ("json",))


def test_a_file_system_error_is_one_line(tmp_path, capsys):
    scenario = tmp_path / "s.yaml"
    scenario.write_text(f"base_scenario: {'a' * 300}.yaml\n")  # longer than a name can be
    code, _, err = run_cli(capsys, "run", str(scenario), "--quiet")
    assert_one_line_error(code, err, "File name too long")


def test_an_empty_log_path_writes_no_log_as_an_empty_report_path_does(tmp_path, capsys,
                                                                       monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run_cli(capsys, "run", STAND, "--quiet", "--scenario-text", SHORT,
                             "--log", "", "--report", "")
    assert code == 0, err
    assert "wrote" not in out and list(tmp_path.iterdir()) == []
