"""The report's measurements, rebuilt from the logs, equal the plant's own."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.math import RollPitchYaw

from hyon.measure.logs import DecimatedLog, LogWriter, RunLog, collect_log, read_log, write_log
from hyon.measure.monitor import MeasuredChunk, Measurements, MonitorLayout
from hyon.measure.recorder import RunRecorder
from hyon.measure.report import FallWatch, fall_time
from hyon.sim.run import make_simulation, run
from tests.conftest import SCENARIOS, scenario

PUSHED = ("{duration: 0.2, pushes: [{body: pelvis, p_BQ: [0.05, 0.02, 0.1], "
          "force: [0.0, 60.0, 0.0], start: 0.05, duration: 1.0}]}")


def test_rebuilt_measurements_equal_the_plant_at_the_last_sample():
    sc = scenario("hip_push.yaml", PUSHED)
    station, simulator = make_simulation(sc, SCENARIOS, "hip_push.yaml", initialize=False)
    simulator.AdvanceTo(0.1)
    measurements = Measurements(station)
    first = measurements.update(simulator.get_context())
    simulator.AdvanceTo(sc.duration)  # the last sample is the context's state
    root = simulator.get_context()
    chunk = measurements.update(root)
    assert chunk.t[0] > first.t[-1] and first.t.size + chunk.t.size == measurements.num_samples
    assert measurements.num_samples == round(sc.duration / sc.report.sample_period) + 1
    assert chunk.t[-1] == root.get_time()

    plant, robot = station.plant, station.robot
    ctx = plant.GetMyContextFromRoot(root)
    L, S = measurements.layout, measurements.signal_layout
    m, s = chunk.monitor[:, -1], chunk.signals[:, -1]
    W = plant.world_frame()
    np.testing.assert_array_equal(
        m[L.com], plant.CalcCenterOfMassPositionInWorld(ctx, [robot.instance]))
    X_WB = plant.EvalBodyPoseInWorld(ctx, plant.GetBodyByName(sc.robot.floating_base))
    np.testing.assert_array_equal(m[L.base_rpy], RollPitchYaw(X_WB.rotation()).vector())
    p_WS = np.hstack([plant.CalcPointsPositions(
        ctx, plant.GetBodyByName(c.body).body_frame(), c.p_BS.T, W) for c in robot.contact_sets])
    np.testing.assert_array_equal(s[S.contact_points], p_WS.T.ravel())
    np.testing.assert_allclose(m[L.support_center], p_WS[:2].mean(axis=1), rtol=0, atol=1e-15)
    push = sc.pushes[0]
    np.testing.assert_array_equal(s[S.push_points], plant.CalcPointsPositions(
        ctx, plant.GetBodyByName(push.body).body_frame(), np.array(push.p_BQ), W).ravel())
    np.testing.assert_array_equal(m[L.push], push.force)
    q = plant.GetPositions(ctx)
    np.testing.assert_array_equal(s[S.q], [q[plant.GetJointByName(n).position_start()]
                                           for n in robot.joint_names])
    tilt = [np.arccos(plant.EvalBodyPoseInWorld(ctx, plant.GetBodyByName(c.body))
                      .rotation().matrix()[2, 2]) for c in robot.contact_sets]
    np.testing.assert_allclose(s[S.foot_tilt], tilt, rtol=0, atol=1e-15)

    # The measured ground reaction, straight from the plant's contact results.
    results = plant.get_contact_results_output_port().Eval(ctx)
    feet = {int(plant.GetBodyByName(c.body).index()): i for i, c in enumerate(robot.contact_sets)}
    fz, moment = np.zeros(len(feet)), np.zeros(2)
    for i in range(results.num_point_pair_contacts()):
        info = results.point_pair_contact_info(i)
        foot, sign = ((feet[int(info.bodyB_index())], 1.0) if int(info.bodyB_index()) in feet
                      else (feet[int(info.bodyA_index())], -1.0))
        fz[foot] += sign * info.contact_force()[2]
        moment += sign * info.contact_force()[2] * info.contact_point()[:2]
    assert fz.min() > 100.0  # both feet carry the robot
    np.testing.assert_allclose(m[L.measured_fz], fz, rtol=1e-14)
    np.testing.assert_allclose(m[L.cop], moment / fz.sum(), rtol=0, atol=1e-15)

    # The controller's held signals and the delivered torque, as logged.
    held = station.telemetry["contact_forces"]
    f_S = held.Eval(held.get_system().GetMyContextFromRoot(root))
    np.testing.assert_array_equal(s[S.desired_point_fz], -f_S[2::3])
    servo = station.stage("torque_servo")
    np.testing.assert_array_equal(
        s[S.tau], servo.get_torque_output_port().Eval(servo.GetMyContextFromRoot(root)))

    log = collect_log(station, root, sc)  # every sample, rebuilt again at once
    assert log.t.size == measurements.num_samples
    np.testing.assert_array_equal(log["com_z"], np.concatenate(
        [first.monitor[L.com.start + 2], chunk.monitor[L.com.start + 2]]))
    np.testing.assert_array_equal(log[f"point_fz_desired.{log.meta['points'][0]}"][-1],
                                  s[S.desired_point_fz.start])


def test_fall_time_looks_from_start_on_against_the_first_height():
    L = MonitorLayout(num_feet=2, num_pushes=0)
    t = np.arange(6) * 0.1
    data = np.zeros((L.size, t.size))
    data[L.com.start + 2] = [1.0, 1.0, 0.4, 1.0, 0.5, 0.5]
    assert fall_time(t, data, L, 0.6, 0.5) == (0.2, "CoM height")
    assert fall_time(t, data, L, 0.6, 0.5, start=3) == (0.4, "CoM height")
    data[L.base_rpy.start + 1, 5] = 0.6
    data[L.com.start + 2, 4] = 1.0
    assert fall_time(t, data, L, 0.6, 0.5, start=3) == (0.5, "CoM height")
    assert fall_time(t, data, L, 0.4, 0.5, start=3) == (0.5, "base tilt")
    assert fall_time(t, data, L, 0.6, 0.5, start=6) == (None, "")


def test_fall_watch_fed_chunk_by_chunk_finds_the_first_fall_against_the_first_height():
    L = MonitorLayout(num_feet=2, num_pushes=0)
    t = np.arange(6) * 0.1
    data = np.zeros((L.size, t.size))
    data[L.com.start + 2] = [1.0, 1.0, 0.9, 1.0, 0.5, 0.4]
    watch = FallWatch(L, 0.6, 0.5)
    for part in (slice(0, 3), slice(3, 4), slice(4, 6)):
        watch.add(MeasuredChunk(t[part], data[:, part], np.zeros((0, t[part].size))))
    assert (watch.when, watch.why) == (0.4, "CoM height")


PUSHED_SHORT = ("{duration: 1.2, pushes: [{body: pelvis, p_BQ: [0.0, 0.0, 0.1], "
                "force: [0.0, 60.0, 0.0], start: 0.3, duration: 0.3}]}")


def test_recorder_clears_the_logs_after_each_chunk_and_keeps_every_sample():
    sc = scenario("hip_push.yaml", PUSHED_SHORT)
    station, simulator = make_simulation(sc, SCENARIOS, "hip_push.yaml", initialize=False)
    recorder = RunRecorder(station, sc)
    root = simulator.get_mutable_context()
    sinks = [station.measurement_logs.log]
    for t in (0.25, 0.5):
        simulator.AdvanceTo(t)
        assert all(sink.FindLog(root).num_samples() > 100 for sink in sinks)
        recorder.update(root)
        assert all(sink.FindLog(root).num_samples() == 0 for sink in sinks)
    recorder.finish(root)
    log = recorder.log()
    period = sc.report.sample_period
    assert log.t.size == round(0.5 / period) + 1 and log.t[0] == 0.0
    np.testing.assert_allclose(np.diff(log.t), period, rtol=1e-9)
    alloc = recorder.sections()["allocation"]
    assert sum(alloc[k] for k in ("closed_form_samples", "constrained_samples",
                                  "clamped_cop_samples")) == log.t.size


def numbers(x, path=""):
    """The report's numeric leaves by path (the wall-clock ones left out)."""
    if isinstance(x, dict):
        return {k: v for key, value in x.items() if key not in ("wall_time_s", "realtime_factor")
                for k, v in numbers(value, f"{path}.{key}").items()}
    if isinstance(x, list):
        return {k: v for i, value in enumerate(x)
                for k, v in numbers(value, f"{path}[{i}]").items()}
    return {path: x}


def test_log_files_and_report_are_the_same_whether_chunks_were_dropped_or_not(tmp_path):
    results, files = {}, {}
    for drop in (True, False):
        files[drop] = [tmp_path / f"{drop}.npz", tmp_path / f"{drop}.csv"]
        results[drop] = run(scenario=scenario("hip_push.yaml", PUSHED_SHORT),
                            base_dir=SCENARIOS, where="hip_push.yaml", progress=False,
                            log_paths=files[drop], drop_chunks=drop)
    dropped, kept = read_log(files[True][0]), read_log(files[False][0])
    assert list(dropped.columns) == list(kept.columns) and dropped.meta == kept.meta
    assert dropped.t.size == round(1.2 / 0.002) + 1
    for name, column in kept.columns.items():  # m, N, rad, N m: 1e-9 relative, 1e-9 absolute
        np.testing.assert_allclose(dropped[name], column, rtol=1e-9, atol=1e-9, err_msg=name)
    np.testing.assert_allclose(dropped.t, kept.t, rtol=0, atol=1e-12)
    headers = [files[drop][1].open().readline().strip().split(",") for drop in (True, False)]
    assert headers[0] == headers[1] == ["t", *kept.columns]
    tables = [np.loadtxt(files[drop][1], delimiter=",", skiprows=1) for drop in (True, False)]
    assert tables[0].shape == (dropped.t.size, 1 + len(kept.columns))
    np.testing.assert_allclose(tables[0], tables[1], rtol=1e-9, atol=1e-9)
    for name, column in kept.columns.items():  # the in-memory log too
        np.testing.assert_allclose(results[True].log[name], column, rtol=1e-9, atol=1e-9)
    a, b = numbers(results[True].report), numbers(results[False].report)
    assert a.keys() == b.keys()
    assert results[True].report["pushes"][0]["settling_time_s"] is not None
    for key, value in b.items():
        if isinstance(value, float):
            assert a[key] == pytest.approx(value, rel=1e-9, abs=1e-9), key
        else:
            assert a[key] == value, key


def synthetic_log(n: int, seed: int = 1) -> RunLog:
    rng = np.random.default_rng(seed)
    t = 0.002 * np.arange(n)
    wave = np.sin(t) + 0.1 * rng.standard_normal(n)
    gappy = wave.copy()
    gappy[rng.random(n) < 0.3] = np.nan  # like the CoP when nothing touches
    gappy[100:400] = np.nan
    return RunLog(t, {"wave": wave, "gappy": gappy, "spike": np.where(t == t[n // 3], 9.0, 0.0)},
                  {"feet": []})


def chunks_of(log: RunLog, seed: int = 2):
    rng = np.random.default_rng(seed)
    cuts = np.unique(np.concatenate([[0, log.t.size], rng.integers(0, log.t.size, 40)]))
    return [RunLog(log.t[a:b], {n: v[a:b] for n, v in log.columns.items()}, log.meta)
            for a, b in zip(cuts[:-1], cuts[1:], strict=True)]


def test_decimated_log_keeps_every_sample_within_its_budget():
    log = synthetic_log(3000)
    kept = DecimatedLog(max_samples=3000)
    for chunk in chunks_of(log):
        kept.add(chunk)
    out = kept.log()
    np.testing.assert_array_equal(out.t, log.t)
    for name, column in log.columns.items():
        np.testing.assert_array_equal(out[name], column)


def test_decimated_log_of_a_long_run_is_bounded_and_keeps_the_envelope():
    log = synthetic_log(20000)
    kept = DecimatedLog(max_samples=1000)
    for chunk in chunks_of(log):
        kept.add(chunk)
    out = kept.log()
    assert kept.stride > 1 and out.t.size <= 1000 + kept.stride
    assert out.t[0] == log.t[0] and out.t[-1] == log.t[-1] and np.all(np.diff(out.t) >= 0)
    for name, column in log.columns.items():
        assert out[name][0] == column[0] or np.isnan(column[0])
        assert np.nanmin(out[name]) == np.nanmin(column)
        assert np.nanmax(out[name]) == np.nanmax(column)
    # Each kept value is one of the samples near its time.
    for k in range(1, out.t.size, 37):
        near = np.abs(log.t - out.t[k]) <= kept.stride * 0.002
        assert np.nanmin(log["wave"][near]) <= out["wave"][k] <= np.nanmax(log["wave"][near])
    assert np.isnan(out["gappy"][(out.t > 0.3) & (out.t < 0.7)]).any()  # a gap stays a gap


def test_log_writer_streams_chunks_into_the_same_files_as_a_whole_log(tmp_path):
    log = synthetic_log(2500)
    for suffix in (".npz", ".csv"):
        whole, streamed = tmp_path / f"whole{suffix}", tmp_path / f"streamed{suffix}"
        write_log(whole, log)
        streamed.write_text("an earlier log")
        writer = LogWriter(streamed, log.meta)
        for chunk in chunks_of(log):
            writer.write(chunk)
        assert streamed.read_text() == "an earlier log"  # replaced only when complete
        writer.close()
        assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []
        if suffix == ".csv":
            assert streamed.read_bytes() == whole.read_bytes()
            assert streamed.read_text().splitlines()[0] == "t,wave,gappy,spike"
        else:
            a, b = read_log(streamed), read_log(whole)
            np.testing.assert_array_equal(a.t, log.t)
            assert list(a.columns) == list(b.columns) == list(log.columns)
            for name in log.columns:
                np.testing.assert_array_equal(a[name], log[name])
    aborted = LogWriter(tmp_path / "whole.npz", log.meta)
    aborted.write(log)
    aborted.abort()
    assert read_log(tmp_path / "whole.npz").t.size == log.t.size
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_log_has_the_desired_moment_and_the_cmp():
    """Without the trunk term the moment columns are zero and the CMP of the
    desired forces is the desired CoP (D.6), the push's lean included; with it
    the held moment is logged and the CMP leaves the CoP."""
    sc = scenario("hip_push.yaml", PUSHED)
    station, simulator = make_simulation(sc, SCENARIOS, "hip_push.yaml")
    simulator.AdvanceTo(sc.duration)
    log = collect_log(station, simulator.get_context(), sc)
    for a in "xyz":
        np.testing.assert_array_equal(log[f"desired_moment_{a}"], 0.0)
    lean = np.abs(log["desired_cop_y"] - log["support_center_y"]).max()
    assert lean > 1e-3  # the push moves the CoP
    for a in "xy":
        np.testing.assert_allclose(log[f"cmp_{a}"], log[f"desired_cop_{a}"], rtol=0, atol=1e-6)

    trunk = PUSHED[:-1] + ", controller: {trunk: {enabled: true, body: torso}}}"
    sc = scenario("hip_push.yaml", trunk)
    station, simulator = make_simulation(sc, SCENARIOS, "hip_push.yaml")
    simulator.AdvanceTo(sc.duration)
    root = simulator.get_context()
    log = collect_log(station, root, sc)
    held = station.telemetry["desired_moment"]
    N = held.Eval(held.get_system().GetMyContextFromRoot(root))
    assert np.linalg.norm(N) > 0.1
    np.testing.assert_array_equal([log[f"desired_moment_{a}"][-1] for a in "xyz"], N)
    gap = np.hypot(log["cmp_x"] - log["desired_cop_x"], log["cmp_y"] - log["desired_cop_y"])
    assert gap.max() > 1e-4
