"""``hyon diagram``: the systems diagram of a scenario, drawn by Graphviz.

By default the controller (hyon.sim.controller): every stage a box named as in
the diagram (``kinematics``, ``balancer``, ...) with its named ports, the
support sources, and the wires between them, on one screen. ``--all`` draws
the whole diagram of a run: the station, the controller, the telemetry hold
and the logs. docs/architecture.md walks through them and
docs/visualization.md pairs the wiring with the signals drawn in Meshcat.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
from pathlib import Path

from hyon import outputs
from hyon.scenario.errors import ScenarioError
from hyon.scenario.loading import LoadedScenario, read_scenario

FORMATS = outputs.DIAGRAM_FORMATS
MAX_DEPTH = 100  # far deeper than any diagram's nesting; Drake takes a C++ int


def diagram_source(scenario_file: str | Path, scenario_text: str = "{}",
                   depth: int | None = None, live: bool = False,
                   whole: bool = False, loaded: LoadedScenario | None = None) -> str:
    """The Graphviz source of the scenario's controller, or with ``whole`` of
    the run's whole diagram (``live``: with the Meshcat systems of ``hyon run
    --meshcat``), ``depth`` levels of nested diagrams expanded (default: the
    controller's stages, or the station's and controller's systems).
    ``loaded``: the scenario already read from these two."""
    from hyon.sim.build import make_assembly

    path = Path(scenario_file)
    loaded = loaded or read_scenario(path, scenario_text)
    viewer = None
    if live:
        from hyon.view.live import Viewer, quiet_meshcat

        viewer = Viewer(quiet_meshcat(), live=True)
    assembly = make_assembly(loaded.scenario, path.resolve().parent, loaded.where,
                             viewer=viewer)
    system = assembly.diagram if whole else assembly.controller
    if depth is None:
        depth = 2 if whole else 1
    title = f"hyon: {path.name}" if whole else f"hyon controller: {path.name}"
    return titled(system.GetGraphvizString(max_depth=depth), title)


def titled(source: str, title: str) -> str:
    """Drake names the graph by a number (``digraph _224``), which Graphviz
    writes as the drawing's title; this names it ``title``."""
    quoted = title.replace("\\", "\\\\").replace('"', '\\"')
    return re.sub(r"^digraph _\d+ \{", lambda _: f'digraph "{quoted}" {{', source, count=1)


def render(source: str, output: str | Path, option: str = "-o") -> None:
    """Writes ``source`` to ``output`` (atomically) in the format its suffix names."""
    output = Path(output)
    fmt = outputs.check_output(output, option, FORMATS, allow_empty=False).format
    if fmt == "dot":
        outputs.write_output(output, source, option)
        return
    dot = shutil.which("dot")
    if dot is None:
        raise ScenarioError(f"{option} {output}: Graphviz's dot is not installed (apt-get "
                            "install graphviz); -o FILE.dot writes the diagram's source instead")
    done = subprocess.run([dot, f"-T{fmt}"], input=source.encode(), capture_output=True,
                          check=False)
    if done.returncode != 0:
        message = " ".join(done.stderr.decode(errors="replace").split())[:300]
        raise ScenarioError(f"{option} {output}: dot failed: {message}")
    outputs.write_output(output, done.stdout, option)


def cmd_diagram(args: argparse.Namespace) -> int:
    if args.depth is not None and not 1 <= args.depth <= MAX_DEPTH:
        raise ScenarioError(f"--depth {args.depth}: must be in [1, {MAX_DEPTH}]")
    if args.meshcat and not args.all:
        raise ScenarioError("--meshcat: works only with --all (the controller alone has no "
                            "Meshcat systems); add --all or leave it out")
    loaded = read_scenario(args.scenario, args.scenario_text)
    outputs.check_output(args.output, "-o", FORMATS, loaded.inputs, allow_empty=False)
    render(diagram_source(args.scenario, args.scenario_text, args.depth, args.meshcat,
                          whole=args.all, loaded=loaded), args.output)
    print(f"wrote {args.output}")
    return 0


def register(sub) -> None:
    parser = sub.add_parser("diagram", help="draw a scenario's controller, or its whole "
                            "systems diagram (Graphviz)")
    parser.add_argument("scenario", help="scenario YAML file, e.g. scenarios/stand.yaml")
    parser.add_argument("-o", "--output", required=True, metavar="FILE.svg",
                        help=f"output file; its suffix picks the format: {', '.join(FORMATS)}")
    parser.add_argument("--scenario-text", default="{}",
                        help="YAML layered over the scenario file, e.g. '{pushes: []}'")
    parser.add_argument("--all", action="store_true",
                        help="the whole diagram of a run (station, controller, logs), not "
                        "only the controller")
    parser.add_argument("--depth", type=int, default=None,
                        help="levels of nested diagrams to expand (default: the controller's "
                        "stages; with --all 2, the station's and the controller's systems)")
    parser.add_argument("--meshcat", action="store_true",
                        help="with --all: include the systems that hyon run --meshcat adds")
    parser.set_defaults(func=cmd_diagram)
