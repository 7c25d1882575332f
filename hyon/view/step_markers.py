"""The capture-point step in Meshcat (with ``controller.stepping`` on): the
instantaneous capture point on the ground, the planned footstep (where the
swing foot's centre lands, re-planned during the swing) and the swing target
(the centre of the swing points' spring-damper targets now), each on its own
path under /hyon so that it can be toggled in the browser. The footstep and
the target show only while a foot swings. As in hyon.view.markers, each
object is created once, then moved and shown or hidden, every call stamped
with the simulation time so that a recording replays it."""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Cylinder, Meshcat, Rgba, Sphere
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder, LeafSystem, OutputPort

from hyon.view.markers import PREFIX, VisualizationParams, draw_on_top
from systems.stepping.stage import MARKERS

STEP_MARKER_PATHS = {  # path -> what is drawn there
    f"{PREFIX}/capture_point": "instantaneous capture point p_C + v_C / omega (disc)",
    f"{PREFIX}/planned_footstep": "planned landing point of the swing foot's centre (ring)",
    f"{PREFIX}/swing_target": "the swing foot's target now, its points' centre (sphere)",
}
CAPTURE_COLOR = Rgba(1.0, 0.45, 0.0, 1.0)
FOOTSTEP_COLOR = Rgba(1.0, 0.45, 0.0, 0.45)
TARGET_COLOR = Rgba(0.95, 0.2, 0.6, 1.0)


class StepMarkers(LeafSystem):
    """Input ``step_markers`` (the step stage's: capture point, ground z,
    planned landing, swing target; NaN where there is none). Draws on
    initialization and every ``publish_period``; no outputs."""

    def __init__(self, meshcat: Meshcat, params: VisualizationParams | None = None):
        super().__init__()
        self._meshcat = meshcat
        self._period = (params or VisualizationParams()).publish_period
        # what the browser shows (as hyon.view.markers's shapes keep it; not
        # system state): ``visible`` is sent only when it changes
        self._shown: dict[str, bool] = {}
        self.DeclareVectorInputPort("step_markers", MARKERS)
        self.DeclareInitializationPublishEvent(self._initialize)
        self.DeclarePeriodicPublishEvent(self._period, 0.0, self._draw)
        self.DeclareForcedPublishEvent(self._draw)

    def _initialize(self, context) -> None:
        m = self._meshcat
        m.SetObject(f"{PREFIX}/capture_point", Cylinder(0.025, 0.008), CAPTURE_COLOR)
        m.SetObject(f"{PREFIX}/planned_footstep", Cylinder(0.06, 0.003), FOOTSTEP_COLOR)
        m.SetObject(f"{PREFIX}/swing_target", Sphere(0.02), TARGET_COLOR)
        for path in STEP_MARKER_PATHS:  # stamped at t = 0: a replay starts hidden too
            m.SetProperty(path, "visible", False, 0.0)
            self._shown[path] = False
        draw_on_top(m, f"{PREFIX}/capture_point")
        self._draw(context)

    def _show(self, path: str, p_W: np.ndarray, t: float) -> None:
        drawn = bool(np.all(np.isfinite(p_W)))
        if drawn:
            self._meshcat.SetTransform(path, RigidTransform(p_W), t)
        if self._shown[path] != drawn:
            self._meshcat.SetProperty(path, "visible", drawn, t)
            self._shown[path] = drawn

    def _draw(self, context) -> None:
        t = context.get_time()
        v = self.get_input_port().Eval(context)
        ground = v[2]
        self._show(f"{PREFIX}/capture_point", np.array([v[0], v[1], ground]), t)
        self._show(f"{PREFIX}/planned_footstep", np.array([v[3], v[4], ground]), t)
        self._show(f"{PREFIX}/swing_target", v[5:8], t)


def add_step_visualization(builder: DiagramBuilder, meshcat: Meshcat, step_markers: OutputPort,
                           params: VisualizationParams | None = None) -> StepMarkers:
    markers = builder.AddNamedSystem("step_visualizer", StepMarkers(meshcat, params))
    builder.Connect(step_markers, markers.get_input_port())
    return markers
