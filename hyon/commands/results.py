"""``hyon results``: run the paper's experiments and write their figures.

For every experiment below: ``<out>/<name>.png`` (the Fig. 6 style figure)
and ``<out>/<name>.json`` (the run report); then ``<out>/summary.md``, a
table of the reports' headline figures. docs/results.md discusses them.
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from hyon.measure.report import outcome_line
from hyon.outputs import (
    OutputError,
    check_output_folder,
    write_output,
)
from hyon.scenario.errors import ScenarioError
from hyon.sweep.jobs import check_jobs, usable_cpus

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
GRAVITY = 9.81


@dataclass(frozen=True)
class Experiment:
    name: str
    scenario: str  # file in scenarios/
    paper: str  # what it reproduces
    scenario_text: str = "{}"


EXPERIMENTS = (
    Experiment("paper_session", "paper_session.yaml", "Fig. 6 (Figs. 4 and 5 in one session)"),
    Experiment("hip_push", "hip_push.yaml", "Fig. 4"),
    Experiment("hip_push_paper_kd", "hip_push.yaml", "Fig. 4, the paper's K_DC = 3 per unit mass",
               "{controller: {balancer: {kd: 3.0}}}"),
    Experiment("torso_push", "torso_push.yaml", "Fig. 5"),
    Experiment("arm_compliance", "arm_compliance.yaml", "Fig. 7"),
    Experiment("knee_push", "knee_push.yaml", "Fig. 8"),
    Experiment("knee_push_stiff_legs", "knee_push.yaml", "Fig. 8, stand.yaml's leg stiffness",
               "{robot: {joint_groups: {legs: {posture_stiffness: 100.0}}}}"),
    Experiment("uneven_ground", "uneven_ground.yaml", "appendix C"),
    Experiment("uneven_ground_heel", "uneven_ground_heel.yaml", "appendix C, Fig. 9 (a)"),
    Experiment("uneven_ground_heel_free_legs", "uneven_ground_heel.yaml",
               "appendix C, Fig. 9 (a), eq. (25) alone in the legs",
               "{robot: {joint_groups: {legs: {posture_stiffness: 0.0}}}}"),
    Experiment("hip_push_hard", "hip_push_hard.yaml", "section 2.4 P5 (eq. 22)"),
    Experiment("hip_push_hard_feasible", "hip_push_hard.yaml", "section 2.4 P5, push-only",
               "{controller: {allocation: feasible}}"),
)


def run_experiment(experiment: Experiment, out: Path) -> dict:
    """Simulates one experiment and writes its figure and report."""
    from hyon.measure.metrics import plotted_ranges
    from hyon.measure.plots import run_title, write_plot
    from hyon.measure.report import write_json
    from hyon.scenario.loading import read_scenario
    from hyon.sim.run import run

    path = SCENARIOS / experiment.scenario
    loaded = read_scenario(path, experiment.scenario_text)
    scenario = loaded.scenario
    result = run(scenario=scenario, base_dir=path.parent, where=loaded.where, progress=False)
    title = run_title(experiment.scenario, scenario.duration, result.log.pushes) + (
        "" if experiment.scenario_text == "{}" else f"\n{experiment.scenario_text}")
    write_plot(out / f"{experiment.name}.png", result.log, title=title)
    report = {**result.report, "allocation_method": scenario.controller.allocation,
              "plotted_ranges": plotted_ranges(result.log)}
    write_json(out / f"{experiment.name}.json", report)
    return report


def _mm(x) -> str:
    return "-" if x is None else f"{1e3 * x:.1f}"


def _fell(report: dict) -> str:
    return f"at {report['fall_time_s']:.2f} s" if report["fell"] else "no"


def summary_row(experiment: Experiment, report: dict) -> str:
    weight = report["mass_kg"] * GRAVITY
    feet = report.get("foot_force_z", {})
    fz = ", ".join(f"{f['rms_error_N']:.1f} ({100 * f['rms_error_N'] / weight:.2f} %)"
                   for f in feet.values())
    pulls = report.get("commanded_pulls", {})
    closed = report.get("allocation", {}).get("min_closed_form_ground_reaction_N")
    pushes = "; ".join(
        f"{p['body']}: CoM {_mm(p.get('peak_com_deviation_m'))}, "
        f"settle {'-' if p.get('settling_time_s') is None else format(p['settling_time_s'], '.2f')}"
        f" s, point {_mm(p.get('peak_displacement_m'))}"
        for p in report.get("pushes", []))
    flat = "; ".join(
        f"{foot}: tilt {c['final_tilt_deg']:.1f} deg (max {c['max_tilt_deg']:.1f}), "
        + ("not flat" if c["flat_on_height_m"] is None
           else f"flat at {_mm(c['flat_on_height_m'])}")
        + f", moved {_mm(c['final_horizontal_displacement_m'])}"
        for foot, c in report.get("contact_bodies", {}).items())
    return (f"| {experiment.name} | {experiment.paper} | "
            f"{report.get('allocation_method', '-')} | {_fell(report)} | "
            f"{_mm(report.get('cop_tracking_rms_error_m'))} | {fz} | "
            f"{'-' if closed is None else format(closed, '.0f')} | "
            f"{100 * pulls.get('pull_sample_fraction', 0.0):.1f} % / "
            f"{pulls.get('max_pull_N', 0.0):.0f} N | {pushes or '-'} | {flat} |")


def write_summary(out: Path, reports: dict[str, dict]) -> None:
    lines = [
        "# Experiment summary",
        "",
        "Written by `hyon results`; lengths in mm. Foot force: RMS error of measured "
        "against desired vertical force per foot (left, right), N and % of the weight. "
        "Closed form: the smallest vertical ground reaction eq. (22) asks of any preset "
        "point (negative: a pull). Commanded pulls: share of samples in which the "
        "allocation actually used asks some point to pull, and the largest such pull. "
        "Pushes: peak CoM deviation from where it was when the "
        "push began, settling time after the push ends, peak displacement of the pushed "
        "point. Feet: final (and largest) tilt, the height of the surface the foot ends "
        "flat on, and how far it has moved horizontally since the start.",
        "",
        "| experiment | paper | allocation | fell | CoP RMS error | foot force RMS error "
        "| closed form [N] | commanded pulls | pushes | feet |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    lines += [summary_row(e, reports[e.name]) for e in EXPERIMENTS if e.name in reports]
    write_output(out / "summary.md", "\n".join(lines) + "\n", "--out")


def cmd_results(args: argparse.Namespace) -> int:
    check_jobs(args.jobs)
    names = [e.name for e in EXPERIMENTS]
    for name in args.only or []:
        if name not in names:
            raise ScenarioError(f"--only {name}: unknown experiment; valid choices: "
                                f"{', '.join(names)}")
    chosen = [e for e in EXPERIMENTS if not args.only or e.name in args.only]
    names = [f"{e.name}.{suffix}" for e in chosen for suffix in ("png", "json")]
    out = check_output_folder(args.out, "--out", create=False, files=[*names, "summary.md"])
    start = time.perf_counter()
    jobs = min(args.jobs, len(chosen))
    failed = []
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = {e.name: pool.submit(run_experiment, e, out) for e in chosen}
        reports = {}
        for name, future in futures.items():
            try:
                reports[name] = future.result()
            except OutputError as e:  # the other experiments' files are still written
                failed.append(str(e))
                print(f"{name}: {e}", flush=True)
                continue
            print(f"{name}: {outcome_line(reports[name])}, "
                  f"{reports[name]['wall_time_s']:.0f} s wall", flush=True)
    previous = {}
    for e in EXPERIMENTS:  # keep the other experiments' rows from earlier runs
        file = out / f"{e.name}.json"
        if e.name not in reports and file.is_file():
            previous[e.name] = json.loads(file.read_text())
    try:
        write_summary(out, {**previous, **reports})
    except OutputError as e:
        failed.append(str(e))
    print(f"wrote {len(reports)} figure{'' if len(reports) == 1 else 's'} and "
          f"{out / 'summary.md'} in "
          f"{time.perf_counter() - start:.0f} s")
    if failed:
        raise OutputError("; ".join(failed))
    return 0


def add_parser(sub) -> None:
    parser = sub.add_parser("results", help="run the paper's experiments, write figures")
    parser.add_argument("--out", default="docs/results",
                        help="folder for the figures, reports and summary.md")
    parser.add_argument("--only", nargs="+", metavar="NAME",
                        help=f"only these experiments ({', '.join(e.name for e in EXPERIMENTS)})")
    parser.add_argument("--jobs", type=int, default=usable_cpus(),
                        help="simulations run in parallel (default: one per CPU this "
                        "process may use; at most 4 per CPU)")
    parser.set_defaults(func=cmd_results)
