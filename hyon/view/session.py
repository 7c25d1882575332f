"""A live run and its restarts, on the simulation thread (hyon.view.live).

``LiveSession.monitor`` is the simulator's monitor while live: after every
step it writes the sliders into the controller's parameters; every poll
period (simulated) it looks for a click of the reset control and checks
whether the robot fell (the report's criterion: CoM height or base tilt);
and it lets the inspector (hyon.view.inspector) read the ports at most every
0.1 s of wall time. A fall or a reset ends the simulator's advance early,
so a fallen robot stays where it fell instead of sinking through the floor
(only its soles collide).

After the scenario's run, ``serve`` keeps the page up: it says on the page
why the run stopped (the duration reached, a fall, a failed step) and, on a
click of the reset control, puts the whole Context back to the one the run
started from (time 0, the robot's state, the servo, the support schedule,
the pushes; the logs are emptied) and runs again.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer
from pydrake.math import RollPitchYaw
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Context, Diagram, EventStatus
from pydrake.systems.primitives import VectorLogSink

from hyon.scenario.schema import Report
from hyon.view.controls import LiveControls
from hyon.view.inspector import Inspector, walk
from hyon.view.markers import BalanceVisualizer

RESET_BUTTON = "reset \N{ANTICLOCKWISE OPEN CIRCLE ARROW}"
RESET_KEY = "KeyR"
IDLE_POLL_S = 0.05  # wall time between looks at the reset control while stopped


@dataclass
class FallCriterion:
    """Fallen: CoM below ``height_fraction`` of its initial height, or the
    floating base tilted more than ``tilt`` [rad] (hyon.measure.report.fall_time)."""

    height_fraction: float = Report.fall_height_fraction
    tilt: float = Report.fall_tilt


class LiveSession:
    """The live run: its monitor, its status on the page, its restarts."""

    def __init__(self, meshcat: Meshcat, simulator: Simulator, assembly, controls: LiveControls,
                 duration: float, fall: FallCriterion, poll_period: float,
                 inspector: Inspector | None = None):
        self.meshcat, self.simulator, self.controls = meshcat, simulator, controls
        self.duration, self.fall, self.poll_period = duration, fall, poll_period
        self.inspector = inspector
        self.diagram: Diagram = assembly.diagram
        self.plant, self.instance = assembly.plant, assembly.robot.instance
        # What draws the robot and its markers: drawn once more where a run stops.
        self.drawers = [system for _, system in walk(self.diagram)
                        if isinstance(system, (MeshcatVisualizer, BalanceVisualizer))]
        self.base = next(self.plant.get_body(i) for i in self.plant.GetFloatingBaseBodies()
                         if self.plant.get_body(i).model_instance() == self.instance)
        # The Context the run starts from (before Initialize), for the reset.
        self.initial: Context = simulator.get_context().Clone()
        self.z0 = float(self._com(simulator.get_context())[2])
        self.status, self.message = "running", "running"
        self.stopped = ""  # why the simulator stopped early: "reset", "fell"
        self.runs = 1
        self._next_poll = 0.0
        self._status_button = ""
        meshcat.AddButton(RESET_BUTTON, RESET_KEY)
        self._resets_seen = self._reset_clicks()

    def _com(self, root: Context) -> np.ndarray:
        context = self.plant.GetMyContextFromRoot(root)
        return self.plant.CalcCenterOfMassPositionInWorld(context, [self.instance])

    def fell(self, root: Context) -> str:
        """Why the robot counts as fallen ("" while it stands)."""
        if self._com(root)[2] < self.fall.height_fraction * self.z0:
            return "CoM height"
        context = self.plant.GetMyContextFromRoot(root)
        rpy = RollPitchYaw(self.plant.EvalBodyPoseInWorld(context, self.base).rotation())
        if np.hypot(rpy.roll_angle(), rpy.pitch_angle()) > self.fall.tilt:
            return "base tilt"
        return ""

    def _reset_clicks(self) -> int:
        clicks = self.meshcat.GetButtonClicks(RESET_BUTTON)
        if self._status_button:  # the status line is a button that resets too
            clicks += self.meshcat.GetButtonClicks(self._status_button)
        return clicks

    def reset_requested(self) -> bool:
        clicks = self._reset_clicks()
        requested = clicks > self._resets_seen
        self._resets_seen = clicks
        return requested

    def monitor(self, root: Context) -> EventStatus:
        self.controls.apply(root)
        t = root.get_time()
        if t >= self._next_poll:
            self._next_poll = t + self.poll_period
            if self.reset_requested():
                self.stopped = "reset"
            elif why := self.fell(root):
                self.stopped = "fell"
                self._show("fell", f"fell at {t:.2f} s ({why}): stopped")
        if self.inspector is not None:
            self.inspector.publish(root, self.status, self.message, force=bool(self.stopped))
        if self.stopped:
            return EventStatus.ReachedTermination(None, self.stopped)
        return EventStatus.Succeeded()

    def _show(self, status: str, message: str) -> None:
        """The status on the inspector's page and, unless running, as a line
        (a button that resets) in Meshcat's controls."""
        self.status, self.message = status, message
        if self._status_button:
            self.meshcat.DeleteButton(self._status_button)
            self._status_button = ""
        if status != "running":
            self._status_button = f"{message} \N{EM DASH} click to reset"
            self.meshcat.AddButton(self._status_button)
        self._resets_seen = self._reset_clicks()
        if self.inspector is not None:
            self.inspector.publish(self.simulator.get_context(), status, message, force=True)

    def after_run(self) -> None:
        """Says what stopped the run that just returned, on the page and the
        terminal (nothing for a reset: the run starts again)."""
        root = self.simulator.get_context()
        t = root.get_time()
        if self.stopped == "reset":
            return
        for drawer in self.drawers:  # the pose it stopped in, not the last frame's
            drawer.ForcedPublish(drawer.GetMyContextFromRoot(root))
        if self.stopped != "fell":
            if t >= self.duration - 1e-9:
                self._show("over", f"run over at {t:.2f} s")
            else:
                self._show("failed", f"the simulation failed at {t:.3f} s")
        print(f"live run {self.runs}: {self.message} (the reset control runs it again)",
              flush=True)

    def reset(self) -> None:
        """The whole Context back to the run's start, then Initialize."""
        root = self.simulator.get_mutable_context()
        root.SetTimeStateAndParametersFrom(self.initial)
        for _, system in walk(self.diagram):
            if isinstance(system, VectorLogSink):
                system.GetMutableLog(system.GetMyMutableContextFromRoot(root)).Clear()
        self.controls.apply(root)  # the sliders stay as they are
        self.stopped, self._next_poll = "", 0.0
        self.runs += 1
        self._show("running", "running")
        self.simulator.Initialize()

    def run_again(self) -> None:
        """Resets and runs to the scenario's duration (or a fall, or a reset)."""
        self.reset()
        try:
            self.simulator.AdvanceTo(self.duration)
        except RuntimeError:
            pass  # said on the page: the simulation failed at its time
        self.after_run()

    def serve_step(self) -> bool:
        """Runs again if the reset control was used; returns whether it did.
        Otherwise the stopped run's values stay readable (the page may ask
        for another stage)."""
        if self.stopped == "reset" or self.reset_requested():
            self.run_again()
            return True
        if self.inspector is not None:
            self.inspector.publish(self.simulator.get_context(), self.status, self.message)
        return False

    def serve(self) -> None:
        """Until Ctrl+C: runs again on every reset."""
        try:
            while True:
                if not self.serve_step():
                    time.sleep(IDLE_POLL_S)
        except KeyboardInterrupt:
            pass
