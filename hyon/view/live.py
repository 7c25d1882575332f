"""Meshcat for a run: the live view with its controls, and recorded replays.

``Viewer`` is what ``hyon run --meshcat`` and ``--html`` add around the station:
it adds the robot and the balance markers (hyon.view.markers) and, live,
the Meshcat buttons (and keys) that push the robot's base, the sliders
that retune the running controller, the reset control and the inspector's
page of the controller's port values (hyon.view.session, hyon.view.inspector).

The buttons and sliders are hyon.view.controls; the monitor of a live run,
its reset and its status are hyon.view.session; the page of the
controller's port values is hyon.view.inspector.
"""

from __future__ import annotations

import argparse
import logging
import math
import signal
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ZeroOrderHold

from hyon.outputs import write_output
from hyon.scenario.errors import ScenarioError
from hyon.scenario.schema import Robot, Scenario
from hyon.view.controls import (
    PUSH_BUTTONS,
    PUSH_DURATION_SLIDER,
    PUSH_FORCE_SLIDER,
    LiveControls,
    LivePushes,
)
from hyon.view.inspector import Inspector
from hyon.view.markers import VisualizationParams, add_balance_visualization
from hyon.view.session import FallCriterion, LiveSession
from hyon.view.step_markers import add_step_visualization


@dataclass
class LiveOptions:
    realtime_rate: float = 1.0  # target simulated / wall time
    push_force: float = 150.0  # [N], the buttons' initial force
    push_duration: float = 0.2  # [s]
    poll_period: float = 0.01  # [s] between reads of the buttons
    duration: float = math.inf  # [s] of a run, the scenario's
    fall: FallCriterion = field(default_factory=FallCriterion)  # the scenario's report's


@dataclass
class Viewer:
    """Meshcat for one run. ``live``: buttons, sliders and real time;
    ``pushes``: the push buttons alone (the station without its controller,
    ``hyon sim``); ``record``: keep an animation for ``write_html``;
    ``inspector``: live, the page of the controller's port values."""

    meshcat: Meshcat
    live: bool = False
    record: bool = False
    pushes: bool = False
    options: LiveOptions = field(default_factory=LiveOptions)
    params: VisualizationParams = field(default_factory=VisualizationParams)
    controls: LiveControls | None = None
    inspector: Inspector | None = None
    session: LiveSession | None = None

    @property
    def url(self) -> str:
        return self.meshcat.web_url()

    @property
    def adds_pushes(self) -> bool:
        """Whether ``add_to`` feeds the buttons' pushes to the station."""
        return self.live or self.pushes

    @property
    def stopped(self) -> bool:
        """Live, whether the run stopped early (a fall, or the reset control)."""
        return self.session is not None and bool(self.session.stopped)

    def add_to(self, builder: DiagramBuilder, station, controller, telemetry: dict,
               scenario: Scenario) -> list[ZeroOrderHold]:
        """Adds the view around a built station (hyon.sim.station): the robot
        from the station's ``query_object``, the balance markers from the
        held ``telemetry`` (hyon.sim.build), the step markers with a hold of
        their own when the controller steps and, live, the buttons' pushes
        into the station's ``applied_spatial_force``. Returns the holds added."""
        if self.adds_pushes:
            self._add_pushes(builder, station, scenario.robot)
        plant, robot = station.plant, station.robot
        p = self.params
        MeshcatVisualizer.AddToBuilder(
            builder, station.get_query_object_output_port(), self.meshcat,
            MeshcatVisualizerParams(publish_period=p.publish_period, enable_alpha_slider=True,
                                    initial_alpha_slider_value=p.robot_alpha))
        add_balance_visualization(
            builder, self.meshcat, plant, robot, robot_state=station.get_state_output_port(),
            contact_results=station.get_contact_results_output_port(),
            contact_forces=telemetry["contact_forces"], desired_cop=telemetry["desired_cop"],
            desired_moment=telemetry["desired_moment"],
            spatial_forces=station.get_applied_spatial_force_output_port(), params=p)
        if not controller.HasOutputPort("step_markers"):
            return []
        markers = controller.GetOutputPort("step_markers")  # drawn only: a hold of its own
        hold = builder.AddNamedSystem("sampled_step_markers", ZeroOrderHold(
            scenario.controller.period, markers.size()))
        builder.Connect(markers, hold.get_input_port())
        add_step_visualization(builder, self.meshcat, hold.get_output_port(), p)
        return [hold]

    def _add_pushes(self, builder: DiagramBuilder, station, robot: Robot) -> None:
        """The buttons' pushes on the robot's base, into the station."""
        m, o = self.meshcat, self.options
        for name, (key, _) in PUSH_BUTTONS.items():
            m.AddButton(name, key)
        m.AddSlider(PUSH_FORCE_SLIDER, 0.0, max(1000.0, o.push_force), 10.0, o.push_force)
        m.AddSlider(PUSH_DURATION_SLIDER, 0.05, max(2.0, o.push_duration), 0.05,
                    o.push_duration)
        base = station.plant.GetBodyByName(robot.floating_base, station.robot.instance)
        live = builder.AddNamedSystem("live_pushes", LivePushes(
            m, base.index(), robot.base_yaw, o.poll_period))
        builder.Connect(live.get_spatial_forces_output_port(),
                        station.get_applied_spatial_force_input_port())

    def prepare(self, simulator: Simulator, assembly) -> None:
        """Before Initialize: camera, recording and, live, the sliders, the
        live session (the simulator's monitor: sliders, reset, fall, the
        inspector's snapshots; it keeps a copy of this Context for the reset),
        the inspector's diagram and the real-time rate."""
        plant = assembly.plant
        set_default_camera(self.meshcat, plant.CalcCenterOfMassPositionInWorld(
            plant.GetMyContextFromRoot(simulator.get_context()), [assembly.robot.instance]))
        if self.record:
            self.meshcat.StartRecording(1.0 / self.params.publish_period)
        if self.live:
            balancer = assembly.stage("balancer")
            gains = balancer.get_gains(balancer.GetMyContextFromRoot(simulator.get_context()))
            self.controls = LiveControls(self.meshcat, balancer, assembly.stage("torque_mapping"),
                                         assembly.robot.damping.copy(), tuple(gains))
            o = self.options
            self.session = LiveSession(self.meshcat, simulator, assembly, self.controls,
                                       o.duration, o.fall, o.poll_period, self.inspector)
            if self.inspector is not None:
                self.inspector.attach(assembly.diagram, assembly.stage_names)
            simulator.set_monitor(self.session.monitor)
            simulator.set_target_realtime_rate(o.realtime_rate)

    def write_html(self, path: str | Path) -> int:
        """Publishes the recording and writes the standalone replay; returns its size."""
        if self.record:
            self.meshcat.StopRecording()
            self.meshcat.PublishRecording()
        html = self.meshcat.StaticHtml()
        write_output(path, html, "--html")
        return len(html)

    def serve_forever(self) -> None:
        """Says why the run stopped, then keeps the pages up (and runs again
        on every reset) until Ctrl+C."""
        self.session.after_run()
        own_ctrl_c()
        print("serving until Ctrl+C (the reset control runs the scenario again)", flush=True)
        try:
            self.session.serve()
        finally:
            if self.inspector is not None:
                self.inspector.close()


def set_default_camera(meshcat: Meshcat, p_WCm: np.ndarray) -> None:
    """Looks at a robot facing +x, whose CoM is at p_WCm, from its front
    right (where a push to its left comes from), the whole body in view."""
    h = float(p_WCm[2])
    target = np.array([p_WCm[0], p_WCm[1], 0.85 * h])
    meshcat.SetCameraPose(target + h * np.array([1.6, -1.15, 0.25]), target)


def own_ctrl_c() -> None:
    """Ctrl+C ends a serving loop: Python's own SIGINT handler, installed again
    whatever a library may have installed since the start (on the main
    thread, the only one that may)."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.default_int_handler)


def serve_until_interrupted(line: str, file=None) -> None:
    """Says ``line`` and keeps the process (its pages) up until Ctrl+C."""
    own_ctrl_c()
    print(line, file=file, flush=True)
    while True:
        time.sleep(1.0)


def quiet_meshcat() -> Meshcat:
    """Meshcat, without Drake's "Meshcat listening for connections" line
    (hyon prints the URL where it serves, and nothing where it does not)."""
    logger = logging.getLogger("drake")
    level = logger.level
    logger.setLevel(logging.WARNING)
    try:
        return Meshcat()
    finally:
        logger.setLevel(level)


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """``hyon run``'s Meshcat options."""
    o = LiveOptions()
    parser.add_argument("--meshcat", action="store_true",
                        help="show the run live in Meshcat (prints its URL), at real time, "
                        "with push buttons and gain sliders; keeps serving until Ctrl+C")
    parser.add_argument("--html", metavar="FILE.html",
                        help="record the run and write Meshcat's standalone replay")
    parser.add_argument("--realtime-rate", type=float, default=o.realtime_rate, metavar="R",
                        help=f"with --meshcat: simulated seconds per wall second, 0 for as "
                        f"fast as possible (default {o.realtime_rate:g})")
    parser.add_argument("--push-force", type=float, default=o.push_force, metavar="N",
                        help=f"with --meshcat: the push buttons' force [N] (default "
                        f"{o.push_force:g}; a slider in the page)")
    parser.add_argument("--push-duration", type=float, default=o.push_duration, metavar="S",
                        help=f"with --meshcat: the push buttons' duration [s] (default "
                        f"{o.push_duration:g}; a slider in the page)")


def viewer_for(args: argparse.Namespace, scenario: Scenario | None = None) -> Viewer | None:
    """The Viewer that ``hyon run``'s options ask for (None for neither
    --meshcat nor --html); checks the options and, live, starts the inspector
    and prints the two URLs. ``scenario`` gives a live run its duration and
    fall criterion."""
    defaults = LiveOptions()
    for name in ("realtime_rate", "push_force", "push_duration"):
        value = getattr(args, name)
        if not args.meshcat and value != getattr(defaults, name):
            option = f"--{name.replace('_', '-')}"
            raise ScenarioError(f"{option} {value:g}: works only with --meshcat (a live run); "
                                "add --meshcat or leave it out")
    if not (args.meshcat or args.html):
        return None
    if args.html and not Path(args.html).resolve().parent.is_dir():
        raise ScenarioError(f"--html {args.html}: the folder does not exist")
    checks = (("realtime-rate", args.realtime_rate, 0.0, "must be >= 0"),
              ("push-force", args.push_force, 0.0, "must be >= 0"),
              ("push-duration", args.push_duration, 1e-9, "must be positive"))
    for name, value, least, message in checks:
        if not (math.isfinite(value) and value >= least):
            raise ScenarioError(f"--{name} {value:g}: {message}")
    options = LiveOptions(realtime_rate=args.realtime_rate, push_force=args.push_force,
                          push_duration=args.push_duration)
    if scenario is not None:
        r = scenario.report
        options.duration = scenario.duration
        options.fall = FallCriterion(r.fall_height_fraction, r.fall_tilt)
    viewer = Viewer(quiet_meshcat(), live=args.meshcat, record=bool(args.html),
                    options=options, inspector=Inspector() if args.meshcat else None)
    if viewer.live:
        print(f"Meshcat: {viewer.url}  (push the robot with the arrow keys or the buttons "
              "under Open Controls)", flush=True)
        print(f"diagram: {viewer.inspector.url}  (click a stage to see its port values, "
              "live)", flush=True)
    return viewer


def finish_viewer(viewer: Viewer, args: argparse.Namespace) -> None:
    """After the run: the replay file, then (live) serving until Ctrl+C."""
    if args.html:
        size = viewer.write_html(args.html)
        print(f"wrote {args.html} ({size / 1e6:.1f} MB)", flush=True)
    if viewer.live:
        viewer.serve_forever()
