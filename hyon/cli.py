"""The ``hyon`` command line."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hyon.errors import ScenarioError
from hyon.live import add_run_arguments, finish_viewer, viewer_for
from hyon.loading import load_scenario
from hyon.logs import check_log_path
from hyon.report import write_json


def _summary(report: dict) -> str:
    lines = [
        f"fell: {report['fell']}" + (f" at {report['fall_time_s']:.3f} s ({report['fall_reason']})"
                                     if report["fell"] else ""),
        f"simulated {report['sim_time_s']:.2f} s in {report['wall_time_s']:.1f} s wall",
    ]
    if "max_com_horizontal_error_m" in report:
        lines.append(f"CoM horizontal error: max {1e3 * report['max_com_horizontal_error_m']:.2f}"
                     f" mm, final {1e3 * report['final_com_horizontal_error_m']:.2f} mm")
        for foot, f in report["foot_force_z"].items():
            lines.append(f"{foot}: vertical force measured {f['mean_measured_N']:.1f} N, "
                         f"desired {f['mean_desired_N']:.1f} N, rms error "
                         f"{f['rms_error_N']:.2f} N")
    return "\n".join(lines)


def cmd_run(args: argparse.Namespace) -> int:
    from hyon.run import run

    scenario = load_scenario(args.scenario, args.scenario_text)
    path = Path(args.scenario)
    for option in ("report", "graphviz", "plot"):
        target = getattr(args, option)
        if target and not Path(target).resolve().parent.is_dir():
            raise ScenarioError(f"--{option} {target}: the folder does not exist")
    for target in args.log or []:
        check_log_path(target)
    viewer = viewer_for(args)  # --meshcat, --html (hyon.live)
    result = run(scenario=scenario, base_dir=path.resolve().parent, where=str(path),
                 progress=not args.quiet, stop_on_fall=not args.meshcat, viewer=viewer,
                 log_paths=args.log or [])  # written as the run goes
    if args.graphviz:
        Path(args.graphviz).write_text(result.station.diagram.GetGraphvizString(max_depth=2))
    if args.report:
        write_json(args.report, result.report)
    if args.plot:
        from hyon.plots import write_plot

        write_plot(args.plot, result.log, title=path.name)
    print(_summary(result.report))
    if viewer is not None:
        finish_viewer(viewer, args)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hyon", description="Balance a simulated humanoid with passivity-based "
        "optimal contact force control.")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="simulate a scenario file")
    run.add_argument("scenario", help="scenario YAML file, e.g. scenarios/stand.yaml")
    run.add_argument("--scenario-text", default="{}",
                     help="YAML layered over the scenario file, e.g. '{duration: 2}'")
    run.add_argument("--report", metavar="FILE.json", help="write the run report as JSON")
    run.add_argument("--graphviz", metavar="FILE.dot",
                     help="write the whole systems diagram (station and controller expanded)")
    run.add_argument("--log", metavar="FILE.npz", action="append",
                     help="write every logged signal (.npz or .csv; may be repeated)")
    run.add_argument("--plot", metavar="FILE.png", help="write the Fig. 6 style figure")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    add_run_arguments(run)  # --meshcat, --html and the live controls' settings
    run.set_defaults(func=cmd_run)
    from hyon.sweep import register as register_sweep_commands

    register_sweep_commands(sub)  # hyon sweep, hyon recovery-map
    from hyon.diagram import register as register_diagram_command

    register_diagram_command(sub)  # hyon diagram
    from hyon.results import add_parser as register_results_command

    register_results_command(sub)  # hyon results
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ScenarioError as e:
        # one line, whatever the input held (control characters escaped)
        message = "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(e))
        print(f"hyon: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("hyon: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
