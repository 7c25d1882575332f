"""Sweeps: spec loading, grid expansion, bisection, resume, the process pool,
a local Dask cluster, and the push-recovery map's capture-point bound."""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import pytest
import yaml

import hyon.sim.run
from hyon import sweep as sw
from hyon.cli import main
from hyon.commands.recovery_map import MapRow, map_rows, markdown_table, plot_map, standing_geometry
from hyon.scenario.loading import load_scenario
from tests.conftest import SCENARIOS, scenario

STAND = SCENARIOS / "stand.yaml"
RECOVERY_MAP = SCENARIOS / "sweeps" / "recovery_map.sweep.yaml"


def write_spec(tmp_path: Path, text: str, name: str = "s.sweep.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def cli(capsys, *argv):
    code = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


GOOD = f"""
scenario: {STAND}
duration: 0.05
axes:
  - {{name: kd, key: controller.balancer.kd, values: [5, 20]}}
  - {{name: fy, linspace: {{start: 0, stop: 150, num: 4}}}}
  - {{name: kp, values: [40, 60]}}
derived:
  fy_half: fy / 2
template: |
  controller: {{balancer: {{kp: ${{kp}}}}}}
  pushes: [{{body: pelvis, force: [0, ${{fy}}, 0], start: 0.0, duration: 0.05}}]
"""

BAD_SPECS = [
    # (spec text, words the one-line error must contain)
    ("axis: []", ["unknown key 'axis'", "axes", "template"]),
    (f"scenario: {STAND}\naxes: [{{name: a}}]", ["axes[0]", "exactly one of", "values"]),
    (f"scenario: {STAND}\naxes: [{{name: a, values: [1]}}, {{name: a, values: [2]}}]",
     ["axes[1].name", "twice"]),
    (f"scenario: {STAND}\naxes: [{{name: a, values: [1]}}]\ntemplate: 'duration: ${{b}}'",
     ["template", "${b}", "valid names: a"]),
    (f"scenario: {STAND}\naxes: [{{name: a, values: [1]}}]\nderived: {{b: c + 1}}",
     ["derived.b", "unknown name 'c'", "a"]),
    (f"scenario: {STAND}\naxes: [{{name: a, values: [1]}}]\n"
     "derived: {b: \"__import__('os')\"}", ["derived.b", "functions"]),
    (f"scenario: {STAND}\nsearch: {{name: j, lo: 5, hi: 1, tolerance: 1}}", ["lo < hi"]),
    (f"scenario: {STAND}\naxes: [{{name: a, key: controller.balancer.kpp, values: [1]}}]",
     ["axes[0].key", "controller.balancer.kpp", "kd, kd_scale, kp, kp_scale"]),
    (f"scenario: {STAND}\naxes: [{{name: a, values: [-1]}}]\ntemplate: 'duration: ${{a}}'",
     ["run a=-1", "duration", "positive"]),
    (f"scenario: {STAND}\naxes: [{{name: a, values: [1]}}]\ntemplate: 'durration: ${{a}}'",
     ["run a=1", "unknown key 'durration'"]),
    ("scenario: nowhere.yaml", ["scenario", "no such file"]),
    ("axes: [1, 2", ["invalid YAML"]),
    (f"scenario: {STAND}\naxes: [{{name: a, values: [.nan]}}]", ["axes[0].values", "finite"]),
    (f"scenario: {STAND}\naxes: [{{name: a, linspace: {{start: 0, stop: 1, num: 99999999}}}}]",
     ["axes[0].linspace.num"]),
    (f"scenario: {STAND}\nseed: -3", ["seed"]),
    (f"scenario: {STAND}\naxes: [{{name: a, values: [1, 2]}}]\nderived: {{b: a + 1}}",
     ["axes[0]", "'a' changes nothing"]),
]


@pytest.mark.parametrize("text,words", BAD_SPECS)
def test_bad_spec_gives_one_line_error(tmp_path, capsys, text, words):
    path = write_spec(tmp_path, text)
    code, _, err = cli(capsys, "sweep", path, "--dry-run")
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hyon: error: "), err
    for word in words:
        assert word in lines[0], (word, lines[0])


def test_missing_spec(capsys):
    code, _, err = cli(capsys, "sweep", "no/such.sweep.yaml", "--dry-run")
    assert code == 2 and "no such sweep file" in err


def test_grid_expansion_keys_and_overrides(tmp_path):
    sweep = sw.load_sweep(write_spec(tmp_path, GOOD))
    points = sweep.grid()
    assert len(points) == 16
    assert points[0] == {"kd": 5.0, "fy": 0.0, "kp": 40.0}
    assert points[-1] == {"kd": 20.0, "fy": 150.0, "kp": 60.0}
    tasks = [sweep.task(p) for p in points]
    assert len({t.key for t in tasks}) == 16
    # stable: a fresh load of the same spec gives the same keys
    again = sw.load_sweep(write_spec(tmp_path, GOOD, "again.sweep.yaml"))
    assert [again.task(p).key for p in again.grid()] == [t.key for t in tasks]
    s = load_scenario(tasks[-1].scenario, tasks[-1].overrides)
    assert s.controller.balancer.kd == 20.0 and s.controller.balancer.kp == 60.0
    assert s.pushes[0].force == [0.0, 150.0, 0.0] and s.duration == 0.05
    assert yaml.safe_load(tasks[-1].overrides)["random_seed"] == 0


def test_generators_and_seed(tmp_path):
    text = f"""
scenario: {STAND}
seed: 7
axes:
  - {{name: a, arange: {{start: 0, stop: 1, step: 0.25}}}}
  - {{name: b, uniform: {{low: 5, high: 6, count: 3}}}}
template: 'controller: {{balancer: {{kp: ${{b}}, kd: ${{a}}}}}}'
"""
    one = sw.load_sweep(write_spec(tmp_path, text))
    assert one.axis_values[0] == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert all(5.0 <= b < 6.0 for b in one.axis_values[1])
    two = sw.load_sweep(write_spec(tmp_path, text, "b.sweep.yaml"))
    assert one.axis_values == two.axis_values
    other = sw.load_sweep(write_spec(tmp_path, text.replace("seed: 7", "seed: 8"), "c.yaml"))
    assert other.axis_values[1] != one.axis_values[1]


@pytest.mark.parametrize("value", [0.0, -3.0, 1.5e-07, 1e20, 123456.789, 2.0 ** -1074,
                                   float("inf"), "pseudo_inverse", "[0, 1, 0]"])
def test_values_become_yaml(value):
    text = sw.yaml_scalar(value)
    loaded = yaml.safe_load(text)
    if isinstance(value, str):
        assert text == value
    else:
        assert float(loaded) == value


def fake_run(threshold: float, calls: list, step_above: float | None = None):
    """A stand-in for simulations: falls iff the impulse exceeds ``threshold``;
    with ``step_above``, a report with stepping on: one step above it."""
    def run(*, scenario, **_):
        impulse = math.hypot(*scenario.pushes[0].force[:2]) * scenario.pushes[0].duration
        calls.append(impulse)
        report = {"fell": impulse > threshold, "wall_time_s": 0.0, "sim_time_s": 1.0,
                  "max_com_horizontal_error_m": impulse / 1000.0}
        if step_above is not None:
            report["steps"] = [{"time_s": 0.25}] if impulse > step_above else []
        return hyon.sim.run.RunResult(assembly=None, report=report)
    return run


SEARCH = f"""
scenario: {STAND}
duration: 1.0
axes: [{{name: direction_deg, values: [0, 90]}}]
search: {{name: impulse_Ns, lo: 0, hi: 64, tolerance: 0.5}}
derived:
  fx: impulse_Ns / 0.1 * cos(radians(direction_deg))
  fy: impulse_Ns / 0.1 * sin(radians(direction_deg))
template: |
  pushes: [{{body: pelvis, force: [${{fx}}, ${{fy}}, 0], start: 0.2, duration: 0.1}}]
"""


def test_bisection_finds_the_threshold_and_resumes(tmp_path, monkeypatch):
    calls: list = []
    monkeypatch.setattr(hyon.sim.run, "run", fake_run(37.3, calls))
    sweep = sw.load_sweep(write_spec(tmp_path, SEARCH))
    out = tmp_path / "out"
    outcome = sw.run_sweep(sweep, out, sw.SerialExecutor(), progress=False)
    assert outcome.ran == len(calls) == 2 * 8  # hi, then 7 halvings of 64 down to 0.5
    for row in outcome.table.searches:
        assert 37.3 - 0.5 <= row["largest_recovered"] <= 37.3 < row["smallest_fallen"]
        assert row["smallest_fallen"] - row["largest_recovered"] <= 0.5
    data = json.loads((out / "results.json").read_text())
    assert len(data["rows"]) == 16 and data["search"]["rows"] == outcome.table.searches
    assert (out / "results.csv").read_text().count("\n") == 17
    assert (out / "search.csv").read_text().splitlines()[0] == (
        "direction_deg,largest_recovered,smallest_fallen,probes,steps_at_largest")
    assert all(row["steps_at_largest"] is None for row in outcome.table.searches)  # no stepping
    assert all(row["steps"] is None for row in data["rows"])
    # A second run recomputes nothing and gives the same table.
    calls.clear()
    again = sw.run_sweep(sweep, out, sw.SerialExecutor(), progress=False)
    assert calls == [] and again.resumed == 16 and again.ran == 0
    assert json.loads((out / "results.json").read_text()) == data


def test_a_search_with_max_foot_lift_counts_a_lifted_foot_as_not_recovered(
        tmp_path, monkeypatch):
    """With ``search.max_foot_lift`` a run recovers only if every contact
    body's lowest point stayed within it of the ground: the robot here stands
    up to 37.3 N s but lifts a foot 1 mm per N s above 20 N s."""
    calls: list = []
    stand = fake_run(37.3, calls)

    def run(**kwargs):
        result = stand(**kwargs)
        lift = max(0.0, calls[-1] - 20.0) * 1e-3
        result.report["contact_bodies"] = {"left_foot": {"max_lift_m": 0.0},
                                           "right_foot": {"max_lift_m": lift}}
        return result

    monkeypatch.setattr(hyon.sim.run, "run", run)
    text = SEARCH.replace("tolerance: 0.5}", "tolerance: 0.5, max_foot_lift: 0.01}")
    outcome = sw.run_sweep(sw.load_sweep(write_spec(tmp_path, text)), tmp_path / "out",
                           sw.SerialExecutor(), progress=False)
    for row in outcome.table.searches:  # 30 N s lifts the foot exactly 1 cm
        assert 30.0 - 0.5 <= row["largest_recovered"] <= 30.0 < row["smallest_fallen"]
    data = json.loads((tmp_path / "out" / "results.json").read_text())
    assert {row["max_foot_lift_m"] for row in data["rows"]} >= {0.0, 0.044}
    # the same spec without the criterion: not falling is enough
    outcome = sw.run_sweep(sw.load_sweep(write_spec(tmp_path, SEARCH)), tmp_path / "plain",
                           sw.SerialExecutor(), progress=False)
    assert all(37.3 - 0.5 <= row["largest_recovered"] <= 37.3
               for row in outcome.table.searches)


def test_bisection_counts_the_steps_at_the_largest_recovered_impulse(tmp_path, monkeypatch):
    """With stepping on, each row has the number of steps its run took, and
    each search the steps at the largest recovered impulse."""
    calls: list = []
    monkeypatch.setattr(hyon.sim.run, "run", fake_run(37.3, calls, step_above=33.0))
    sweep = sw.load_sweep(write_spec(tmp_path, SEARCH))
    outcome = sw.run_sweep(sweep, tmp_path / "out", sw.SerialExecutor(), progress=False)
    rows = outcome.table.sorted_rows()
    assert {r["impulse_Ns"]: r["steps"] for r in rows}[32.0] == 0
    assert {r["impulse_Ns"]: r["steps"] for r in rows}[36.0] == 1
    assert [s["steps_at_largest"] for s in outcome.table.searches] == [1, 1]


def test_interrupted_sweep_keeps_finished_runs(tmp_path, monkeypatch):
    calls: list = []
    real = fake_run(37.3, calls)

    def flaky(**kwargs):
        if len(calls) == 5:
            raise KeyboardInterrupt
        return real(**kwargs)

    monkeypatch.setattr(hyon.sim.run, "run", flaky)
    sweep = sw.load_sweep(write_spec(tmp_path, SEARCH))
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        sw.run_sweep(sweep, out, sw.SerialExecutor(), progress=False)
    assert len(json.loads((out / "results.json").read_text())["rows"]) == 5
    monkeypatch.setattr(hyon.sim.run, "run", real)
    outcome = sw.run_sweep(sweep, out, sw.SerialExecutor(), progress=False)
    assert outcome.resumed == 5


def test_error_inside_the_simulation_is_a_fallen_row(tmp_path, monkeypatch):
    def broken(**_):
        raise RuntimeError("SAP solver failed to converge")

    monkeypatch.setattr(hyon.sim.run, "run", broken)
    sweep = sw.load_sweep(write_spec(tmp_path, SEARCH))
    outcome = sw.run_sweep(sweep, tmp_path / "out", sw.SerialExecutor(), progress=False)
    rows = outcome.table.sorted_rows()
    assert rows and all(r["fell"] and "SAP solver failed" in r["error"] for r in rows)
    assert all(s["largest_recovered"] is None for s in outcome.table.searches)


def test_bad_run_stops_the_sweep_with_one_line(tmp_path, capsys):
    spec = write_spec(tmp_path, f"""
scenario: {STAND}
duration: 0.05
axes: [{{name: body, values: [pelvis, hand]}}]
template: 'pushes: [{{body: ${{body}}, force: [0, 1, 0], duration: 0.01}}]'
""")
    code, _, err = cli(capsys, "sweep", spec, "--jobs", "1", "--quiet", "--out",
                       tmp_path / "out")
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "body=hand" in lines[0] and "unknown body 'hand'" in lines[0]


def test_a_bad_body_in_the_third_run_fails_before_any_run_simulates(tmp_path, capsys):
    """Each run simulates 4 s (about 17 s of wall time on 2 shared cores): built up front,
    the bad third run fails in seconds, and no row is written."""
    spec = write_spec(tmp_path, f"""
scenario: {STAND}
duration: 4.0
axes: [{{name: body, values: [pelvis, torso, nope]}}]
template: 'pushes: [{{body: ${{body}}, force: [0, 1, 0], start: 0.5, duration: 0.01}}]'
""")
    start = time.perf_counter()
    code, _, err = cli(capsys, "sweep", spec, "--jobs", "1", "--quiet", "--out",
                       tmp_path / "out")
    elapsed = time.perf_counter() - start
    assert code == 2
    assert err.strip() == (f"hyon: error: {spec} run body=nope: key 'pushes[0].body': "
                           "unknown body 'nope'; closest of the model's 35 bodies: pelvis, "
                           "r_forearm, l_forearm, neck_link2, neck_link1")
    assert not (tmp_path / "out").exists()
    assert elapsed < 10.0, elapsed  # one run alone takes longer


def test_recovery_map_checks_every_model_configuration_before_any_run(tmp_path, capsys,
                                                                      monkeypatch):
    """A number the model checks (an initial angle against the joint's limits)
    splits the runs into configurations; the third is refused up front."""
    from hyon.sweep import cli as sweep_cli

    def no_runs(*_, **__):
        raise AssertionError("a run started")

    monkeypatch.setattr(sweep_cli, "run_sweep", no_runs)
    spec = write_spec(tmp_path, f"""
scenario: {SCENARIOS / "hip_push.yaml"}
duration: 3.0
axes: [{{name: direction_deg, key: robot.initial_posture.neck_rotation, values: [0, 1, 2]}}]
search: {{name: impulse_Ns, lo: 0.0, hi: 100.0, tolerance: 0.5}}
template: 'pushes: [{{body: pelvis, force: [${{impulse_Ns}}, 0, 0], start: 0.5, duration: 0.1}}]'
""")
    code, _, err = cli(capsys, "recovery-map", spec, "--out", tmp_path / "out")
    assert code == 2
    assert err.strip() == (f"hyon: error: {spec} run direction_deg=2.0, impulse_Ns=100.0: "
                           "key 'robot.initial_posture.neck_rotation': 2 rad is outside the "
                           "joint's limits [-1.2, 1.2]; give an angle within them")
    assert not (tmp_path / "out").exists()


def test_runs_that_build_alike_are_built_once():
    from hyon.sweep.models import model_runs

    # The push direction and impulse change forces only: one build.
    recovery = sw.load_sweep(RECOVERY_MAP)
    runs = model_runs(recovery)
    assert len(runs) == 1 and runs[0].values == {"direction_deg": 0, "impulse_Ns": 100.0}
    # pushes [] or on the pelvis, times mass_scale 1.2, 0.8 or 1 (delay, noise,
    # friction and bandwidth are read only by the simulation): 6 builds.
    robustness = sw.load_sweep(SCENARIOS / "sweeps" / "robustness.sweep.yaml")
    assert len(robustness.grid()) == 12 and len(model_runs(robustness)) == 6


def comparable(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in sw.TIMING_FIELDS} for r in rows]


def test_process_pool_and_local_dask_cluster_give_the_same_table(tmp_path, capsys):
    distributed = pytest.importorskip("distributed")
    spec = write_spec(tmp_path, GOOD)
    pool_out, dask_out = tmp_path / "pool", tmp_path / "dask"
    code, out, _ = cli(capsys, "sweep", spec, "--jobs", "2", "--out", pool_out, "--quiet")
    assert code == 0 and "16 run(s) simulated" in out
    pool = json.loads((pool_out / "results.json").read_text())["rows"]
    assert len(pool) == 16 and not any(r["error"] for r in pool)
    assert len({r["max_com_horizontal_error_m"] for r in pool}) > 8  # the runs differ
    # resume: nothing is simulated again
    code, out, _ = cli(capsys, "sweep", spec, "--jobs", "2", "--out", pool_out, "--quiet")
    assert code == 0 and "0 run(s) simulated, 16 resumed" in out
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  dashboard_address=None) as cluster:
        code, out, err = cli(capsys, "sweep", spec, "--scheduler", cluster.scheduler_address,
                             "--out", dask_out, "--quiet")
    assert code == 0, err
    dask = json.loads((dask_out / "results.json").read_text())["rows"]
    assert comparable(dask) == comparable(pool)


def test_a_pool_replaced_every_few_runs_gives_the_serial_table(tmp_path, capsys, monkeypatch):
    # pydrake keeps each run's Diagram alive, so the pool is replaced after
    # RUNS_PER_WORKER runs a worker: here after 2, four times over 16 runs.
    monkeypatch.setattr(sw.executors, "RUNS_PER_WORKER", 2)
    spec = write_spec(tmp_path, GOOD)
    pools = []
    real = sw.executors.cf.ProcessPoolExecutor

    def counted(*args, **kwargs):
        pools.append(real(*args, **kwargs))
        return pools[-1]

    monkeypatch.setattr(sw.executors.cf, "ProcessPoolExecutor", counted)
    code, out, _ = cli(capsys, "sweep", spec, "--jobs", "2", "--out", tmp_path / "pool",
                       "--quiet")
    assert code == 0 and "16 run(s) simulated" in out
    assert len(pools) == 4
    code, out, _ = cli(capsys, "sweep", spec, "--jobs", "1", "--out", tmp_path / "serial",
                       "--quiet")
    assert code == 0
    rows = [json.loads((tmp_path / d / "results.json").read_text())["rows"]
            for d in ("pool", "serial")]
    assert comparable(rows[0]) == comparable(rows[1]) and len(rows[0]) == 16


def test_unreachable_scheduler_is_one_line(tmp_path, capsys, monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr(sw.executors, "CONNECT_TIMEOUT", "1s")
    spec = write_spec(tmp_path, GOOD)
    code, _, err = cli(capsys, "sweep", spec, "--scheduler", "tcp://127.0.0.1:9",
                       "--out", tmp_path / "o")
    assert code == 2 and len(err.strip().splitlines()) == 1 and "--scheduler" in err


# ------------------------------------------------------------- recovery map


@pytest.fixture(scope="module")
def geometry():
    s = scenario("stand.yaml")
    return standing_geometry(s, SCENARIOS, "stand.yaml")


def test_capture_bound_from_the_actual_feet(geometry):
    hull = geometry.hull
    assert len(hull) == 4  # the outer corners of the two feet
    xs, ys = [p[0] for p in hull], [p[1] for p in hull]
    com_x, com_y = geometry.com[:2]
    assert abs(com_y) < 1e-9
    assert geometry.edge_distance(90.0) == pytest.approx(max(ys) - com_y, abs=1e-12)
    assert geometry.edge_distance(0.0) == pytest.approx(max(xs) - com_x, abs=1e-12)
    assert geometry.edge_distance(180.0) == pytest.approx(com_x - min(xs), abs=1e-12)
    # the 45 deg ray leaves through the nearer of the front and the side edge
    nearer = min(max(xs) - com_x, max(ys) - com_y)
    assert geometry.edge_distance(45.0) == pytest.approx(nearer * math.sqrt(2))
    omega = math.sqrt(9.81 / geometry.height)
    assert geometry.bound(90.0) == pytest.approx(geometry.mass * omega * (max(ys) - com_y))
    assert geometry.bound(90.0) == pytest.approx(geometry.bound(270.0))
    assert 0.8 < geometry.height < 1.0 and geometry.mass == pytest.approx(93.7)


def test_recovery_map_figure(tmp_path, geometry):
    rows = map_rows(geometry, [
        {"direction_deg": d, "largest_recovered": 0.9 * geometry.bound(d),
         "smallest_fallen": geometry.bound(d)} for d in range(0, 360, 45)])
    assert all(isinstance(r, MapRow) and r.ratio == pytest.approx(0.9) for r in rows)
    png = tmp_path / "map.png"
    plot_map(png, rows, geometry)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000


def test_recovery_map_table_counts_the_steps_only_with_stepping(geometry):
    searches = [{"direction_deg": d, "largest_recovered": 40.0, "smallest_fallen": 40.5}
                for d in (0, 90)]
    plain = markdown_table(map_rows(geometry, searches), geometry)
    assert "steps" not in plain
    stepped = markdown_table(map_rows(geometry, [{**searches[0], "steps_at_largest": 1},
                                                 {**searches[1], "steps_at_largest": 0}]),
                             geometry)
    header, rule, *rows = stepped.splitlines()[2:]
    assert header.endswith("| steps there |") and rule.count("---:") == 7
    assert rows[0].endswith("| 1 |") and rows[1].endswith("| 0 |")


def test_recovery_map_tables_each_variant_and_its_change(tmp_path, geometry):
    """Axes besides the direction are variants: rows by variant, in the
    sweep's order, each against its own geometry's bound, and a table of
    each later variant's change against the first."""
    searches = [{"upper_body": v, "direction_deg": d, "largest_recovered": x,
                 "smallest_fallen": x + 0.4}
                for v, xs in (("false", (40.0, 50.0)), ("true", (44.0, 49.0)))
                for d, x in zip((90, 0), xs, strict=True)]
    geometries = {"upper_body=false": geometry, "upper_body=true": geometry}
    rows = map_rows(geometries, searches, variant_axes=("upper_body",))
    assert [(r.variant, r.direction_deg) for r in rows] == [
        ("upper_body=false", 0.0), ("upper_body=false", 90.0),
        ("upper_body=true", 0.0), ("upper_body=true", 90.0)]
    assert rows[0].bound_Ns == pytest.approx(geometry.bound(0.0))
    text = markdown_table(rows, geometry)
    assert "variant upper_body=false:" in text and "variant upper_body=true:" in text
    comparison = text.split("\n\n")[-1].splitlines()
    assert comparison[0].startswith("| direction | upper_body=false [N s] |")
    assert comparison[2] == "| 0 deg | 50.0 | 49.0 | -2.0 % |"
    assert comparison[3] == "| 90 deg | 40.0 | 44.0 | +10.0 % |"
    png = tmp_path / "map.png"
    plot_map(png, rows, geometry)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_recovery_map_without_the_direction_axis_says_so_in_one_line(tmp_path, capsys):
    text = (SCENARIOS / "sweeps" / "recovery_map_upper_body.sweep.yaml").read_text()
    spec = tmp_path / "no_direction.sweep.yaml"
    spec.write_text(text.replace("name: direction_deg", "name: heading")
                    .replace("../hip_push.yaml", str(SCENARIOS / "hip_push.yaml"))
                    .replace("(direction_deg)", "(heading)"))
    code, _, err = cli(capsys, "recovery-map", spec, "--dry-run")
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "'axes'" in err and "direction_deg" in err and "heading" in err, err


def test_shipped_upper_body_map_runs_the_strategy_off_and_on_in_one_sweep(capsys):
    spec = SCENARIOS / "sweeps" / "recovery_map_upper_body.sweep.yaml"
    code, out, _ = cli(capsys, "recovery-map", spec, "--dry-run")
    assert code == 0 and "16 grid point(s)" in out
    sweep = sw.load_sweep(spec)
    for value, enabled in (("false", False), ("true", True)):
        task = sweep.task({"upper_body": value, "direction_deg": 0.0, "impulse_Ns": 30.0})
        controller = load_scenario(task.scenario, task.overrides).controller
        assert controller.upper_body.enabled is enabled and controller.trunk.enabled is enabled


def test_shipped_recovery_map_spec_is_sound(capsys):
    code, out, _ = cli(capsys, "recovery-map", RECOVERY_MAP, "--dry-run")
    assert code == 0 and "8 grid point(s)" in out
    sweep = sw.load_sweep(RECOVERY_MAP)
    task = sweep.task({"direction_deg": 90.0, "impulse_Ns": 30.0})
    push = load_scenario(task.scenario, task.overrides).pushes[0]
    assert push.body == "pelvis" and push.duration == pytest.approx(0.1)
    assert math.hypot(*push.force) * push.duration == pytest.approx(30.0)
    assert push.force[1] == pytest.approx(300.0)


def test_recovers_80_percent_of_the_bound_in_every_direction(geometry):
    """The recovery map's acceptance check: a push of 80 % of the bound is
    recovered. The robot and its posture are mirror-symmetric (left/right), so
    the directions from 0 to 180 deg stand for all 8."""
    sweep = sw.load_sweep(RECOVERY_MAP)
    tasks = [sweep.task({"direction_deg": float(d), "impulse_Ns": 0.8 * geometry.bound(d)})
             for d in range(0, 181, 45)]
    executor = sw.make_executor(jobs=min(2, os.cpu_count() or 1))
    try:
        rows = [f.result() for f in [executor.submit(t) for t in tasks]]
    finally:
        executor.close()
    for task, row in zip(tasks, rows, strict=True):
        assert sw.recovered(row), (task.values, row)



@pytest.mark.parametrize("make,option,words", [
    (lambda d: (d / "o").write_text("x") and d / "o", "--out", "not a folder"),
    (lambda d: os.mkfifo(d / "results.json") or d, "--out", "FIFO"),
    (lambda d: d / "map.xyz", "--png", "unknown format"),
    (lambda d: d / "missing" / "map.png", "--png", "does not exist"),
])
def test_recovery_map_outputs_are_checked_before_any_run(tmp_path, capsys, monkeypatch,
                                                         make, option, words):
    from hyon.sweep import cli as sweep_cli

    def no_runs(*_, **__):
        raise AssertionError("a run started")

    monkeypatch.setattr(sweep_cli, "run_sweep", no_runs)
    target = make(tmp_path)
    argv = ["recovery-map", RECOVERY_MAP, "--out", tmp_path / "out"]
    if option == "--out":
        argv[-1] = target
    else:
        argv += ["--png", target]
    code, _, err = cli(capsys, *argv)
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert option in err and words in err, err
