"""What the controller wants beside what the physics does, drawn in Meshcat.

``BalanceVisualizer`` draws, each on its own Meshcat path (see
``MARKER_PATHS`` and docs/visualization.md) so it can be toggled in the
browser: the CoM (drawn on top of the robot, which holds it) and its ground
projection and plumb line, the desired and the measured CoP, the centroidal
moment pivot (CMP) of the desired contact forces, the desired moment about
the CoM, the support polygon, at every preset contact point the desired ground
reaction -f_S (the allocator's) and the measured force on the foot (Drake's
contact results), and every applied push as an arrow ending at its point of
application. The robot itself is Drake's ``MeshcatVisualizer``.

As Drake's own contact visualizer does, every object is created once and then
only moved (``SetTransform``), stretched (the ``scale`` property) and shown or
hidden (``visible``), each call stamped with the simulation time so that a
recording replays it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    Cylinder,
    Meshcat,
    MeshcatCone,
    Rgba,
    Sphere,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import (
    ContactResults,
    ExternallyAppliedSpatialForce,
    MultibodyPlant,
)
from pydrake.systems.framework import DiagramBuilder, LeafSystem, OutputPort

from hyon.model.loader import RobotInfo
from systems import support_polygon as sp
from systems.cop_clamp import centroidal_moment_pivot

PREFIX = "/hyon"
ROBOT_PATH = "/drake/visualizer"  # MeshcatVisualizer's default prefix
MARKER_PATHS = {  # path -> what is drawn there
    f"{PREFIX}/com": "centre of mass (sphere)",
    f"{PREFIX}/com_projection": "the CoM's ground projection (disc and plumb line)",
    f"{PREFIX}/desired_cop": "desired CoP r_P (sphere)",
    f"{PREFIX}/measured_cop": "measured CoP, from the contact results (disc)",
    f"{PREFIX}/cmp": "CMP of the desired contact forces (disc; the desired CoP without a moment)",
    f"{PREFIX}/desired_moment": "desired moment on the robot about the CoM, -N (arrow)",
    f"{PREFIX}/support_polygon": "convex hull of the contact points (edges)",
    f"{PREFIX}/desired_force": "desired ground reaction -f_S at every contact point",
    f"{PREFIX}/measured_force": "measured contact force on the foot at every contact point",
    f"{PREFIX}/pushes": "every applied push, the arrow ending where it is applied",
}


@dataclass
class VisualizationParams:
    publish_period: float = 1.0 / 32.0  # [s]; also the recording's frame period
    newtons_per_meter: float = 500.0  # contact force arrows' length scale
    push_newtons_per_meter: float = 250.0  # push arrows' length scale
    newton_meters_per_meter: float = 100.0  # the desired moment's arrow length scale
    robot_alpha: float = 0.6  # the robot's initial opacity (a slider in the page)
    force_threshold: float = 1.0  # [N]: weaker forces are hidden
    desired_color: Rgba = field(default_factory=lambda: Rgba(0.1, 0.75, 0.2, 0.55))
    measured_color: Rgba = field(default_factory=lambda: Rgba(0.9, 0.15, 0.1, 1.0))
    com_color: Rgba = field(default_factory=lambda: Rgba(1.0, 0.8, 0.0, 1.0))
    polygon_color: Rgba = field(default_factory=lambda: Rgba(0.1, 0.4, 0.95, 1.0))
    cmp_color: Rgba = field(default_factory=lambda: Rgba(0.0, 0.7, 0.7, 1.0))
    push_color: Rgba = field(default_factory=lambda: Rgba(0.75, 0.1, 0.85, 1.0))


class _Shapes:
    """Stretchable segments and arrows on Meshcat paths, and the visibility
    of every marker.

    Geometry under ``path``: ``shaft`` (a unit cylinder along +z, from 0 to 1,
    stretched by the ``scale`` property) and, for arrows, ``head`` (a cone
    whose tip is moved to the end). ``_shown`` mirrors what the browser shows
    (it is not system state), so that ``visible`` is sent only when it changes.
    """

    def __init__(self, meshcat: Meshcat):
        self._meshcat = meshcat
        self._shown: dict[str, bool] = {}
        self._head: dict[str, float] = {}

    def reset(self) -> None:
        self._shown.clear()
        self._head.clear()

    def hide_until_drawn(self, path: str) -> None:
        # Stamped at t = 0 so that a replay does not show it before either.
        self._meshcat.SetProperty(path, "visible", False, 0.0)
        self._shown[path] = False

    def create(self, path: str, radius: float, rgba: Rgba, head: bool) -> None:
        m = self._meshcat
        self.hide_until_drawn(path)
        m.SetObject(f"{path}/shaft/cylinder", Cylinder(radius, 1.0), rgba)
        m.SetTransform(f"{path}/shaft/cylinder", RigidTransform([0.0, 0.0, 0.5]))
        if head:
            self._head[path] = 4.0 * radius
            m.SetObject(f"{path}/head", MeshcatCone(4.0 * radius, 2.5 * radius, 2.5 * radius),
                        rgba)

    def exists(self, path: str) -> bool:
        return path in self._shown

    def set_visible(self, path: str, visible: bool, t: float) -> None:
        if self._shown[path] != visible:
            self._meshcat.SetProperty(path, "visible", visible, t)
            self._shown[path] = visible

    def draw(self, path: str, p_WA: np.ndarray, v_W: np.ndarray, t: float) -> None:
        """The segment or arrow from p_WA to p_WA + v_W (hidden if too short)."""
        length = float(np.linalg.norm(v_W))
        if not np.isfinite(length) or length < 1e-4:
            self.set_visible(path, False, t)
            return
        m = self._meshcat
        m.SetTransform(path, RigidTransform(RotationMatrix.MakeFromOneVector(v_W, 2), p_WA), t)
        head = self._head.get(path)
        shaft = length if head is None else max(length - head, 1e-4)
        m.SetProperty(f"{path}/shaft", "scale", [1.0, 1.0, shaft], t)
        if head is not None:
            # The cone's apex is at its origin, opening along +z: flip it and
            # put the apex at the arrow's tip.
            m.SetTransform(f"{path}/head", RigidTransform(RotationMatrix.MakeXRotation(np.pi),
                                                          [0.0, 0.0, length]), t)
        self.set_visible(path, True, t)


def contact_point_forces(contact_results: ContactResults, p_WS: np.ndarray,
                         foot_of_body: dict[int, int], point_foot: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray | None]:
    """The measured contact force on the feet, each point contact given to the
    nearest preset point of its foot (alpha x 3, world frame), and the CoP of
    all foot contacts (None when nothing touches)."""
    f = np.zeros_like(p_WS)
    moment, total = np.zeros(2), 0.0
    for i in range(contact_results.num_point_pair_contacts()):
        info = contact_results.point_pair_contact_info(i)
        a, b = int(info.bodyA_index()), int(info.bodyB_index())
        if b in foot_of_body:
            foot, f_W = foot_of_body[b], info.contact_force()  # on body B
        elif a in foot_of_body:
            foot, f_W = foot_of_body[a], -info.contact_force()
        else:
            continue
        p_WC = info.contact_point()
        candidates = np.flatnonzero(point_foot == foot)
        nearest = candidates[np.argmin(np.linalg.norm(p_WS[candidates] - p_WC, axis=1))]
        f[nearest] += f_W
        moment += f_W[2] * p_WC[:2]
        total += f_W[2]
    return f, (moment / total if total > 1e-9 else None)


class BalanceVisualizer(LeafSystem):
    """Inputs ``robot_state`` (the simulated robot's [q; v]), ``contact_results``,
    ``contact_forces`` (f_S, 3 alpha), ``desired_cop`` (3), ``desired_moment``
    (N, 3) and ``spatial_forces`` (the pushes applied to the plant). Draws in Meshcat on
    initialization and every ``publish_period``; no outputs."""

    def __init__(self, meshcat: Meshcat, plant: MultibodyPlant, robot: RobotInfo,
                 params: VisualizationParams | None = None):
        super().__init__()
        self._meshcat = meshcat
        self._params = params or VisualizationParams()
        # A scratch context of the simulated plant (not state: set from the input).
        self._plant = plant
        self._plant_context = plant.CreateDefaultContext()
        self._instance = robot.instance
        self._frames = [plant.GetBodyByName(c.body, robot.instance).body_frame()
                        for c in robot.contact_sets]
        self._p_BS = [c.p_BS.T.copy() for c in robot.contact_sets]
        self._point_foot = np.concatenate([np.full(len(c.p_BS), i)
                                           for i, c in enumerate(robot.contact_sets)])
        self._foot_of_body = {int(plant.GetBodyByName(c.body, robot.instance).index()): i
                              for i, c in enumerate(robot.contact_sets)}
        self._point_labels = list(robot.point_labels)
        self._segments = _Shapes(meshcat)
        alpha = len(self._point_foot)
        nx = plant.num_positions(robot.instance) + plant.num_velocities(robot.instance)
        self._robot_state = self.DeclareVectorInputPort("robot_state", nx)
        self._contact_results = self.DeclareAbstractInputPort(
            "contact_results", AbstractValue.Make(ContactResults()))
        self._contact_forces = self.DeclareVectorInputPort("contact_forces", 3 * alpha)
        self._desired_cop = self.DeclareVectorInputPort("desired_cop", 3)
        self._desired_moment = self.DeclareVectorInputPort("desired_moment", 3)
        self._spatial_forces = self.DeclareAbstractInputPort(
            "spatial_forces", AbstractValue.Make([ExternallyAppliedSpatialForce()]))
        self.DeclareInitializationPublishEvent(self._initialize)
        self.DeclarePeriodicPublishEvent(self._params.publish_period, 0.0, self._draw)
        self.DeclareForcedPublishEvent(self._draw)

    def _initialize(self, context) -> None:
        m, p, s = self._meshcat, self._params, self._segments
        m.Delete(PREFIX)
        s.reset()
        # Drake's cylinders stand along z: the discs below lie on the ground.
        m.SetObject(f"{PREFIX}/com", Sphere(0.03), p.com_color)
        m.SetObject(f"{PREFIX}/com_projection/disc", Cylinder(0.03, 0.004), p.com_color)
        s.create(f"{PREFIX}/com_projection/plumb_line", 0.004, p.com_color, head=False)
        # The CoM sits inside the pelvis: it and its plumb line are drawn on top.
        for path in (f"{PREFIX}/com", f"{PREFIX}/com_projection/plumb_line/shaft/cylinder"):
            draw_on_top(m, path)
        m.SetObject(f"{PREFIX}/desired_cop", Sphere(0.018), p.desired_color)
        m.SetObject(f"{PREFIX}/measured_cop", Cylinder(0.03, 0.006), p.measured_color)
        s.hide_until_drawn(f"{PREFIX}/measured_cop")  # shown while the feet touch
        m.SetObject(f"{PREFIX}/cmp", Cylinder(0.024, 0.003), p.cmp_color)
        s.hide_until_drawn(f"{PREFIX}/cmp")  # shown while the feet push down
        s.create(f"{PREFIX}/desired_moment", 0.008, p.cmp_color, head=True)
        for k in range(len(self._point_foot)):
            s.create(f"{PREFIX}/support_polygon/edge_{k}", 0.004, p.polygon_color, head=False)
        for label in self._point_labels:
            s.create(f"{PREFIX}/desired_force/{label}", 0.008, p.desired_color, head=True)
            s.create(f"{PREFIX}/measured_force/{label}", 0.004, p.measured_color, head=True)
        s.create(f"{PREFIX}/pushes/0", 0.012, p.push_color, head=True)  # more on demand
        self._draw(context)

    def _draw(self, context) -> None:
        m, p, s = self._meshcat, self._params, self._segments
        t = context.get_time()
        plant, ctx = self._plant, self._plant_context
        plant.SetPositionsAndVelocities(ctx, self._instance, self._robot_state.Eval(context))
        W = plant.world_frame()
        p_WS = np.hstack([plant.CalcPointsPositions(ctx, f, p_BS, W)
                          for f, p_BS in zip(self._frames, self._p_BS, strict=True)]).T
        z_ground = float(p_WS[:, 2].mean())

        p_WCm = plant.CalcCenterOfMassPositionInWorld(ctx, [self._instance])
        m.SetTransform(f"{PREFIX}/com", RigidTransform(p_WCm), t)
        p_WG = np.array([p_WCm[0], p_WCm[1], z_ground])
        m.SetTransform(f"{PREFIX}/com_projection/disc", RigidTransform(p_WG), t)
        s.draw(f"{PREFIX}/com_projection/plumb_line", p_WG, p_WCm - p_WG, t)

        r_P = self._desired_cop.Eval(context)
        m.SetTransform(f"{PREFIX}/desired_cop", RigidTransform(r_P), t)
        f_S = self._contact_forces.Eval(context).reshape(-1, 3)
        cmp = centroidal_moment_pivot(f_S.sum(axis=0), p_WCm, z_ground)
        if np.isfinite(cmp).all():
            m.SetTransform(f"{PREFIX}/cmp", RigidTransform(cmp), t)
        s.set_visible(f"{PREFIX}/cmp", bool(np.isfinite(cmp).all()), t)
        # on the robot, as the forces are drawn: the ground reaction's moment
        N = self._desired_moment.Eval(context)
        s.draw(f"{PREFIX}/desired_moment", p_WCm, -N / p.newton_meters_per_meter, t)
        f_measured, cop = contact_point_forces(self._contact_results.Eval(context), p_WS,
                                               self._foot_of_body, self._point_foot)
        if cop is not None:
            m.SetTransform(f"{PREFIX}/measured_cop",
                           RigidTransform([cop[0], cop[1], z_ground]), t)
        s.set_visible(f"{PREFIX}/measured_cop", cop is not None, t)

        hull = sp.convex_hull(p_WS[:, :2])
        for k in range(len(self._point_foot)):
            path = f"{PREFIX}/support_polygon/edge_{k}"
            if len(hull) >= 2 and k < len(hull):
                a, b = hull[k], hull[(k + 1) % len(hull)]
                s.draw(path, np.array([a[0], a[1], z_ground]),
                       np.array([b[0] - a[0], b[1] - a[1], 0.0]), t)
            else:
                s.set_visible(path, False, t)

        k_f = 1.0 / p.newtons_per_meter
        f_desired = -f_S  # ground reaction
        for j, label in enumerate(self._point_labels):
            for kind, f in (("desired_force", f_desired[j]), ("measured_force", f_measured[j])):
                path = f"{PREFIX}/{kind}/{label}"
                if np.linalg.norm(f) < p.force_threshold:
                    s.set_visible(path, False, t)
                else:
                    s.draw(path, p_WS[j], k_f * f, t)

        self._draw_pushes(self._spatial_forces.Eval(context), t)

    def _draw_pushes(self, forces: list[ExternallyAppliedSpatialForce], t: float) -> None:
        plant, ctx, s, p = self._plant, self._plant_context, self._segments, self._params
        drawn = 0
        for applied in forces:
            f_W = applied.F_Bq_W.translational()
            if np.linalg.norm(f_W) < p.force_threshold:
                continue
            path = f"{PREFIX}/pushes/{drawn}"
            if not s.exists(path):
                s.create(path, 0.012, p.push_color, head=True)
            X_WB = plant.EvalBodyPoseInWorld(ctx, plant.get_body(applied.body_index))
            p_WQ = X_WB @ applied.p_BoBq_B
            v_W = f_W / p.push_newtons_per_meter
            s.draw(path, p_WQ - v_W, v_W, t)  # the arrow ends where the push is applied
            drawn += 1
        k = drawn
        while s.exists(f"{PREFIX}/pushes/{k}"):
            s.set_visible(f"{PREFIX}/pushes/{k}", False, t)
            k += 1


ON_TOP_RENDER_ORDER = 10.0  # drawn after the robot's (translucent) geometry


def draw_on_top(meshcat: Meshcat, path: str) -> None:
    """The object at ``path`` stays visible inside or behind other geometry:
    three.js draws it last (with the translucent objects, after them) and
    without the depth test."""
    mesh = f"{path}/<object>"  # where Meshcat's page keeps the object set at path
    meshcat.SetProperty(mesh, "material.transparent", True)
    meshcat.SetProperty(mesh, "material.depthTest", False)
    meshcat.SetProperty(mesh, "renderOrder", ON_TOP_RENDER_ORDER)


def add_balance_visualization(builder: DiagramBuilder, meshcat: Meshcat, plant: MultibodyPlant,
                              robot: RobotInfo, *, robot_state: OutputPort,
                              contact_results: OutputPort, contact_forces: OutputPort,
                              desired_cop: OutputPort, desired_moment: OutputPort,
                              spatial_forces: OutputPort,
                              params: VisualizationParams | None = None) -> BalanceVisualizer:
    """Adds the balance markers, drawn from the simulated plant's ports."""
    visualizer = builder.AddNamedSystem("balance_visualizer", BalanceVisualizer(
        meshcat, plant, robot, params or VisualizationParams()))
    inputs = {"robot_state": robot_state, "contact_results": contact_results,
              "contact_forces": contact_forces, "desired_cop": desired_cop,
              "desired_moment": desired_moment, "spatial_forces": spatial_forces}
    for name, port in inputs.items():
        builder.Connect(port, visualizer.GetInputPort(name))
    return visualizer
