"""The ``hyon`` command line."""

from __future__ import annotations

import argparse
import contextlib
import importlib.metadata
import sys
from pathlib import Path

from hyon import __version__
from hyon.measure.logs import RunLog, check_log_path
from hyon.measure.report import outcome_line, steps_lines, write_json
from hyon.model.notes import show_notes
from hyon.outputs import (
    GRAPHVIZ_FORMATS,
    HTML_FORMATS,
    REPORT_FORMATS,
    Output,
    OutputError,
    check_distinct,
    check_output,
    plot_formats,
    write_all,
    write_output,
)
from hyon.scenario.errors import ScenarioError
from hyon.scenario.loading import read_scenario
from hyon.view.live import add_run_arguments, finish_viewer, viewer_for


def _mm(metres: float) -> str:
    return f"{round(1e3 * metres, 1) + 0.0:.1f}"  # no "-0.0"


def _summary(report: dict) -> str:
    lines = [
        outcome_line(report),
        f"simulated {report['sim_time_s']:.2f} s in {report['wall_time_s']:.1f} s wall",
    ]
    if "max_com_horizontal_error_m" in report:
        lines.append(f"CoM horizontal error: max {1e3 * report['max_com_horizontal_error_m']:.2f}"
                     f" mm, final {1e3 * report['final_com_horizontal_error_m']:.2f} mm")
        for foot, f in report["foot_force_z"].items():
            lines.append(f"{foot}: vertical force measured {f['mean_measured_N']:.1f} N, "
                         f"desired {f['mean_desired_N']:.1f} N, rms error "
                         f"{f['rms_error_N']:.2f} N")
        for face, f in report.get("face_normal_force", {}).items():
            lines.append(f"{face}: force on its face measured {f['mean_measured_N']:.1f} N, "
                         f"desired {f['mean_desired_N']:.1f} N, rms error "
                         f"{f['rms_error_N']:.2f} N")
    bodies = report.get("contact_bodies", {})
    if bodies:
        lines.append("largest lift above the ground (lowest point / highest point): " + ", ".join(
            f"{name} {_mm(b['max_lift_m'])} / {_mm(b['max_point_lift_m'])} mm"
            for name, b in bodies.items()))
    lines.extend(steps_lines(report))
    return "\n".join(lines)


def check_run_outputs(args: argparse.Namespace, inputs: list[Path]) -> dict:
    """``hyon run``'s outputs by option, each checked (hyon.outputs) before
    anything is built; None where nothing is to be written."""
    outs = {
        "report": check_output(args.report, "--report", REPORT_FORMATS, inputs, stdout=True),
        "graphviz": check_output(args.graphviz, "--graphviz", GRAPHVIZ_FORMATS, inputs,
                                 stdout=True),
        "log": [out for out in (check_log_path(target, inputs) for target in args.log or [])
                if out is not None],  # --log '': no log
        "plot": check_output(args.plot, "--plot", plot_formats() if args.plot else (), inputs),
        "html": check_output(args.html, "--html", HTML_FORMATS, inputs),
    }
    check_distinct([outs["report"], outs["graphviz"], *outs["log"], outs["plot"],
                    outs["html"]])
    return outs


def cmd_run(args: argparse.Namespace) -> int:
    from hyon.sim.run import run

    loaded = read_scenario(args.scenario, args.scenario_text)
    scenario, path = loaded.scenario, Path(args.scenario)
    outs = check_run_outputs(args, list(loaded.inputs))
    if outs["html"] is None:
        args.html = None  # --html '': no replay
    # with an output on standard output, the messages for people go to stderr
    say = sys.stderr if any(o is not None and o.stdout for o in
                            [outs["report"], outs["graphviz"]]) else sys.stdout
    viewer = viewer_for(args, scenario)  # --meshcat, --html (hyon.view.live)
    result = run(scenario=scenario, base_dir=path.resolve().parent, where=loaded.where,
                 progress=not args.quiet, stop_on_fall=not args.meshcat, viewer=viewer,
                 log_paths=[o.path for o in outs["log"]])  # written as the run goes
    for written in result.written_logs:
        print(f"wrote {written}", file=say, flush=True)
    writes = [
        (outs["graphviz"], lambda o: write_output(
            o.path, result.assembly.diagram.GetGraphvizString(max_depth=2), o.option)),
        (outs["report"], lambda o: write_json(o.path, result.report, option=o.option)),
        (outs["plot"], lambda o: write_figure(o, result.log, path.name, scenario.duration,
                                              result.report.get("steps", []))),
    ]
    # a failure keeps the other outputs
    failed = [*result.failed_outputs, *write_all(writes, say)]
    print(_summary(result.report), file=say, flush=True)
    if viewer is not None:
        try:
            with contextlib.redirect_stdout(say):
                finish_viewer(viewer, args)
        except OSError as e:
            failed.append(f"--html {args.html}: cannot write: {e.strerror or e}")
    if failed:
        raise OutputError("; ".join(failed))
    return 0


def _link_options(args: argparse.Namespace):
    """``--link-config``, then ``--lcm`` and the link's options, checked
    (hyon.hardware.links)."""
    from hyon.hardware.links import load_options

    names = ("channel_prefix", "lockstep", "realtime", "timeout", "wait")
    return load_options(args.link_config, {"url": args.lcm, **{
        name: getattr(args, name, None) for name in names}})


def cmd_sim(args: argparse.Namespace) -> int:
    """``hyon sim --lcm``: the station alone, the controller over LCM."""
    from hyon.hardware.links import open_lcm
    from hyon.hardware.sim_run import run_station
    from hyon.view.live import Viewer, quiet_meshcat, serve_until_interrupted

    options = _link_options(args)
    loaded = read_scenario(args.scenario, args.scenario_text)
    scenario, path = loaded.scenario, Path(args.scenario)
    args.graphviz = None
    outs = check_run_outputs(args, list(loaded.inputs))
    say = sys.stderr if outs["report"] is not None and outs["report"].stdout else sys.stdout
    lcm = open_lcm(options)
    viewer = None
    if args.meshcat or outs["html"] is not None:
        # The push buttons act on the station, here; the gain sliders would
        # need the controller, in the other process.
        viewer = Viewer(quiet_meshcat(), record=outs["html"] is not None, pushes=args.meshcat)
        if args.meshcat:
            print(f"Meshcat: {viewer.url}", file=say, flush=True)
    result = run_station(scenario=scenario, base_dir=path.resolve().parent, where=loaded.where,
                         lcm=lcm, options=options, progress=not args.quiet, viewer=viewer,
                         log_paths=[o.path for o in outs["log"]])
    for written in result.written_logs:
        print(f"wrote {written}", file=say, flush=True)
    writes = [
        (outs["report"], lambda o: write_json(o.path, result.report, option=o.option)),
        (outs["plot"], lambda o: write_figure(o, result.log, path.name, scenario.duration)),
        (outs["html"], lambda o: viewer.write_html(o.path)),
    ]
    failed = [*result.failed_outputs, *write_all(writes, say)]
    print(_summary(result.report), file=say, flush=True)
    if failed:
        raise OutputError("; ".join(failed))
    if args.meshcat:
        serve_until_interrupted("serving Meshcat until Ctrl+C", say)
    return 0


def cmd_control(args: argparse.Namespace) -> int:
    """``hyon control --lcm``: the controller alone, the station over LCM."""
    from hyon.hardware.controller_side import make_controller_process, serve
    from hyon.hardware.links import open_lcm
    from hyon.view.live import serve_until_interrupted

    options = _link_options(args)
    loaded = read_scenario(args.scenario, args.scenario_text)
    lcm = open_lcm(options)
    process = make_controller_process(loaded.scenario, Path(args.scenario).resolve().parent,
                                      loaded.where, lcm, options)
    inspector = None
    if args.meshcat:  # no plant here to draw: the inspector's page alone
        from hyon.view.inspector import Inspector

        inspector = Inspector()
        inspector.attach(process.diagram, process.controller.stage_names)
        print(f"inspector: {inspector.url}", file=sys.stderr, flush=True)
    done = serve(process, lcm, options, inspector)
    print(f"control: answered {done['ticks']} ticks up to t = {done['time_s']:.3f} s, "
          f"{done['fault_ticks']} on the fault command; each answer (sensors in hand to "
          f"command sent) p50 {done['answer_ms']['p50']:.3f} ms, p99 "
          f"{done['answer_ms']['p99']:.3f} ms", file=sys.stderr, flush=True)
    if inspector is not None:
        serve_until_interrupted("serving the inspector until Ctrl+C", sys.stderr)
    return 0 if done["started"] else 1


def _add_link_arguments(parser: argparse.ArgumentParser) -> None:
    """The options ``hyon sim`` and ``hyon control`` share (docs/hardware.md);
    each left out takes the --link-config file's value, else the default."""
    from hyon.hardware.links import LinkOptions

    o = LinkOptions()
    parser.add_argument("scenario", help="scenario YAML file, e.g. scenarios/hip_push.yaml")
    parser.add_argument("--scenario-text", default="{}",
                        help="YAML layered over the scenario file, e.g. '{duration: 2}'")
    parser.add_argument("--link-config", metavar="FILE.yaml",
                        help="the link's options as YAML (url, channel_prefix, lockstep, "
                        "realtime, timeout, wait); the command line's override them")
    parser.add_argument("--lcm", metavar="URL",
                        help=f"the LCM URL both processes use (default {o.url})")
    parser.add_argument("--channel-prefix", metavar="PREFIX",
                        help="the channels' prefix (default: the robot's model instance name)")
    parser.add_argument("--timeout", type=float, metavar="S",
                        help=f"a message older than this or silence this long is a fault "
                        f"(default {o.timeout:g} s)")
    parser.add_argument("--wait", type=float, metavar="S",
                        help=f"how long to wait for the other process (default {o.wait:g} s)")
    parser.add_argument("--meshcat", action="store_true",
                        help="hyon sim: show the run in Meshcat; hyon control: serve the "
                        "controller's inspector page (its stages' ports, live)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--verbose", action="store_true", help="show every Drake parser warning")


def register_link_commands(sub) -> None:
    """``hyon sim`` and ``hyon control``: the station and the controller in
    two processes over LCM."""
    sim = sub.add_parser("sim", help="simulate the station alone; the controller over LCM")
    _add_link_arguments(sim)
    sim.add_argument("--lockstep", action="store_true", default=None,
                     help="wait for the command of every control tick (deterministic)")
    sim.add_argument("--realtime", action="store_true", default=None,
                     help="pace the simulation to the wall clock")
    sim.add_argument("--report", metavar="FILE.json",
                     help="write the run report as JSON ('-': standard output)")
    sim.add_argument("--log", metavar="FILE.npz", action="append",
                     help="write every logged signal (.npz or .csv; may be repeated)")
    sim.add_argument("--plot", metavar="FILE.png", help="write the Fig. 6 style figure")
    sim.add_argument("--html", metavar="FILE.html",
                     help="record the run and write Meshcat's standalone replay")
    sim.set_defaults(func=cmd_sim)
    control = sub.add_parser("control", help="run the controller alone; the station over LCM")
    _add_link_arguments(control)
    control.set_defaults(func=cmd_control)


def write_figure(out: Output, log: RunLog, name: str, duration: float,
                 steps: list[dict] | tuple = ()) -> None:
    from hyon.measure.plots import run_title, write_plot

    write_plot(out.path, log, title=run_title(name, duration, log.pushes), option=out.option,
               steps=steps)


def version() -> str:
    """The installed distribution's version, else the package's own."""
    try:
        return importlib.metadata.version("hyon")
    except importlib.metadata.PackageNotFoundError:
        return __version__


class _Once(argparse.Action):
    """An option that takes one value, refused when given twice: argparse
    would keep the last and drop the first without a word (a lost output
    file, an ignored --scenario-text)."""

    def __call__(self, parser, namespace, values, option_string=None):
        given = namespace.__dict__.setdefault("_options_given", set())
        if self.dest in given:
            parser.error(f"{'/'.join(self.option_strings)} given twice; give it once")
        given.add(self.dest)
        setattr(namespace, self.dest, values)


class Parser(argparse.ArgumentParser):
    """argparse with the command line's one-line errors (the usage is for
    ``--help``, not for each mistake) and options of one value given at most
    once. The subcommands' parsers are of this class too (argparse makes
    them of their parent's)."""

    def add_argument(self, *args, **kwargs):
        if args and args[0].startswith("-") and kwargs.get("action", "store") == "store":
            kwargs["action"] = _Once
        return super().add_argument(*args, **kwargs)

    def error(self, message: str):
        _error(f"{message} (see {self.prog} --help)")
        self.exit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="hyon", description="Balance a simulated humanoid with passivity-based "
        "optimal contact force control.")
    parser.add_argument("--version", action="version", version=f"hyon {version()}")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="simulate a scenario file")
    run.add_argument("scenario", help="scenario YAML file, e.g. scenarios/stand.yaml")
    run.add_argument("--scenario-text", default="{}",
                     help="YAML layered over the scenario file, e.g. '{duration: 2}'")
    run.add_argument("--report", metavar="FILE.json",
                     help="write the run report as JSON ('-': standard output)")
    run.add_argument("--graphviz", metavar="FILE.dot",
                     help="write the whole systems diagram, station and controller expanded "
                     "('-': standard output)")
    run.add_argument("--log", metavar="FILE.npz", action="append",
                     help="write every logged signal (.npz or .csv; may be repeated)")
    run.add_argument("--plot", metavar="FILE.png",
                     help="write the Fig. 6 style figure (.png, .svg, .pdf, ...: any format "
                     "matplotlib writes)")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.add_argument("--verbose", action="store_true", help="show every Drake parser warning")
    add_run_arguments(run)  # --meshcat, --html and the live controls' settings
    run.set_defaults(func=cmd_run)
    from hyon.commands.recovery_map import register as register_recovery_map_command
    from hyon.sweep.cli import register as register_sweep_command

    register_sweep_command(sub)  # hyon sweep
    register_recovery_map_command(sub)  # hyon recovery-map
    from hyon.commands.diagram import register as register_diagram_command

    register_diagram_command(sub)  # hyon diagram
    from hyon.commands.results import add_parser as register_results_command

    register_results_command(sub)  # hyon results
    from hyon.commands.robot import register as register_robot_command

    register_robot_command(sub)  # hyon robot
    register_link_commands(sub)  # hyon sim, hyon control
    return parser


def _error(message: str) -> None:
    """One line, whatever the input held (control characters escaped)."""
    message = "".join(c if c.isprintable() else repr(c)[1:-1] for c in message)
    print(f"hyon: error: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    show_notes(getattr(args, "verbose", False))  # the model loader's one-line notes
    try:
        return args.func(args)
    except ScenarioError as e:
        _error(str(e))
        return 2
    except OSError as e:  # the file system refused: one line, as for bad input
        _error((f"{e.filename}: " if e.filename else "") + str(e.strerror or e))
        return 2
    except KeyboardInterrupt:
        print("hyon: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
