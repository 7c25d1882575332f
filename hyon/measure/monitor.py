"""Measurements of the simulated robot, independent of the controller.

The report's numbers come from the simulated plant's state and Drake's contact
results, never from the controller's own numbers (except the desired values
they are compared with), so the report says what the physics did.

Measuring costs the simulation next to nothing: at every report sample, one
of Drake's C++ ``VectorLogSink``s (``add_measurement_logs``) records, side by
side in one vector (a C++ ``Multiplexer``, ``MeasurementLogs.rows``),

- ``robot_state``: the simulated plant's state of the robot, [q; v]
  (``plant.get_state_output_port(instance)``);
- ``measured_contact``: each contact body's vertical ground reaction (a
  face contact's: the face's push along its normal) and the CoP, from the
  plant's ``ContactResults`` (``ContactMonitor``, the only Python
  system here: contact forces cannot be rebuilt from the state afterwards);
- ``contact_forces``: the desired per-point forces f_S, the allocator's output
  held from the last control tick (the assembly's ``sampled_telemetry``);
- ``desired_cop``: the CoP clamp's output, held likewise;
- ``torque``: the torque servo's ``torque``, the torque delivered to the plant;
- ``push_force``: the ``pushes`` system's current force of each scheduled push;
- ``com_target_weights``: the support schedule's weights of the balancer's
  target, the preset contact points, as they stand at the sample: at a
  control tick, that tick's (during a ramp, between two ticks, the next
  tick's);
- ``desired_moment``: the controller's desired moment N, held likewise
  (zero without the trunk term);
- ``allocation_status`` and ``faults``: the allocator's status and the
  stages' fault flags, held likewise.

``Measurements`` then rebuilds, for the logged samples, the arrays that
``MonitorLayout`` and ``hyon.measure.signals.SignalLayout`` describe: it replays each
logged robot state through the simulated plant in a context of its own (CoM,
base attitude, the contact bodies' and pushed bodies' poses) and takes the
rest from the other logs.
It does so chunk by chunk; hyon.measure.recorder reduces each chunk and clears the
log, so that it never holds more than one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RollPitchYaw
from pydrake.multibody.plant import ContactResults, MultibodyPlant
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem, OutputPort
from pydrake.systems.primitives import LogVectorOutput, Multiplexer, VectorLogSink

from hyon.measure.signals import SignalLayout
from hyon.model.loader import RobotInfo
from hyon.scenario.schema import Push
from systems.cop_clamp import centroidal_moment_pivot


@dataclass(frozen=True)
class MonitorLayout:
    """Rows of the monitor's array (``Measurements.monitor``)."""

    num_feet: int
    num_pushes: int

    @property
    def size(self) -> int:
        return self.push.stop

    com = slice(0, 3)  # p_WCm, measured
    support_center = slice(3, 5)
    cop = slice(5, 7)  # measured from contact results
    desired_cop = slice(7, 9)
    base_rpy = slice(9, 12)

    @property
    def measured_fz(self) -> slice:  # ground reaction, up, per foot [N]
        return slice(12, 12 + self.num_feet)

    @property
    def desired_fz(self) -> slice:  # -(sum of the foot's f_Sz) [N]
        return slice(self.measured_fz.stop, self.measured_fz.stop + self.num_feet)

    @property
    def push(self) -> slice:
        return slice(self.desired_fz.stop, self.desired_fz.stop + 3 * self.num_pushes)


class ContactMonitor(LeafSystem):
    """Input ``contact_results`` (the simulated plant's); output
    ``measured_contact``: each contact body's vertical ground reaction [N, up]
    (a face contact's: the reaction along its face's normal ``n_W``, the push
    positive), then the CoP (x, y) [m] of the ground feet's point contacts,
    NaN when none touches.

    Evaluated only by its log, once per report sample, and written for
    pydrake's per-call cost: at most five calls into Drake per contact, plain
    floats, each contact body found by its index in one dictionary."""

    def __init__(self, plant: MultibodyPlant, robot: RobotInfo,
                 face_normals: list[np.ndarray | None] | None = None):
        super().__init__()
        self._foot_of_body = {int(plant.GetBodyByName(c.body, robot.instance).index()): i
                              for i, c in enumerate(robot.contact_sets)}
        self._num_feet = len(robot.contact_sets)
        # A face contact's force is measured but is not in the feet's CoP.
        self._on_face = [bool(f) for f in robot.on_face]
        # Per contact body, its face's unit normal (None: a foot, measured
        # along z as before, to the last bit).
        self._normal = check_face_normals(face_normals, robot)
        # As plain floats: the face's reaction in three products, not a numpy call.
        self._normal_xyz = [None if n is None else tuple(n.tolist()) for n in self._normal]
        self._contact_results = self.DeclareAbstractInputPort(
            "contact_results", AbstractValue.Make(ContactResults()))
        self.DeclareVectorOutputPort("measured_contact", self._num_feet + 2, self._calc,
                                     prerequisites_of_calc={self._contact_results.ticket()})

    def _calc(self, context, output: BasicVector) -> None:
        results = self._contact_results.Eval(context)
        contact, foot_of = results.point_pair_contact_info, self._foot_of_body.get
        fz = [0.0] * self._num_feet
        mx = my = total = 0.0
        for i in range(results.num_point_pair_contacts()):
            info = contact(i)
            foot = foot_of(int(info.bodyB_index()))
            if foot is not None:  # contact_force() is the force on body B
                sign = 1.0
            else:
                foot = foot_of(int(info.bodyA_index()))
                if foot is None:
                    continue
                sign = -1.0
            if self._on_face[foot]:  # along the face's normal, not in the CoP
                nx, ny, nz = self._normal_xyz[foot]
                fx, fy, f_z = info.contact_force().tolist()
                fz[foot] += sign * (nx * fx + ny * fy + nz * f_z)
                continue
            f_up = sign * info.contact_force().item(2)
            x, y, _ = info.contact_point().tolist()
            fz[foot] += f_up
            mx += f_up * x
            my += f_up * y
            total += f_up
        cop = [mx / total, my / total] if total > 1e-9 else [np.nan, np.nan]
        output.SetFromVector(fz + cop)


def check_face_normals(face_normals: list[np.ndarray | None] | None, robot: RobotInfo
                       ) -> list[np.ndarray | None]:
    """Per contact body, its face's unit normal n_W (3,) as a float array,
    None for a ground foot; ``face_normals`` None: every face's normal +z
    (a level top face)."""
    if face_normals is None:
        face_normals = [np.array([0.0, 0.0, 1.0]) if f else None for f in robot.on_face]
    if len(face_normals) != len(robot.on_face):
        raise ValueError(f"{len(face_normals)} face normals for "
                         f"{len(robot.on_face)} contact bodies")
    normals = []
    for n, on_face in zip(face_normals, robot.on_face, strict=True):
        if (n is None) == bool(on_face):
            raise ValueError("a face normal for each face contact and none for a foot")
        normals.append(None if n is None else np.asarray(n, dtype=float).reshape(3))
    return normals


# The signals the measurement log records, in its rows' order.
LOGGED = ("robot_state", "measured_contact", "contact_forces", "desired_cop", "torque",
          "push_force", "com_target_weights", "desired_moment", "allocation_status", "faults")


@dataclass
class MeasurementLogs:
    """The C++ log behind the report (the module docstring says what it
    holds), its rows by signal (LOGGED), and the scenario's names that
    ``Measurements`` needs to read them."""

    contact_monitor: ContactMonitor
    log: VectorLogSink
    rows: dict[str, slice]
    base_body: str  # the floating base, whose attitude is measured
    pushes: list[Push]
    # Per contact body, its face's unit normal n_W (None: a ground foot).
    face_normals: list[np.ndarray | None]


def add_measurement_logs(builder: DiagramBuilder, plant: MultibodyPlant, robot: RobotInfo,
                         base_body: str, pushes: list[Push], *, period: float,
                         contact_results: OutputPort,
                         face_normals: list[np.ndarray | None] | None = None,
                         **signals: OutputPort) -> MeasurementLogs:
    """The contact monitor and one log, every ``period`` seconds, of every
    signal the measurements are rebuilt from: ``signals`` names each LOGGED
    one's port but ``measured_contact``, the monitor's output
    (``robot_state`` and ``contact_results``: the simulated plant's, as its
    station exports them). ``face_normals``: per contact body, the unit
    normal n_W of the face it presses on, None for a ground foot (None:
    every face level, +z); a face contact's force is measured along it."""
    normals = check_face_normals(face_normals, robot)
    monitor = builder.AddNamedSystem("contact_monitor", ContactMonitor(plant, robot, normals))
    builder.Connect(contact_results, monitor.get_input_port())
    ports = {**signals, "measured_contact": monitor.get_output_port()}
    if set(ports) != set(LOGGED):
        raise ValueError(f"logged signals {sorted(ports)}; expected {sorted(LOGGED)}")
    sizes = [ports[name].size() for name in LOGGED]
    measured = builder.AddNamedSystem("measured_signals", Multiplexer(sizes))
    for i, name in enumerate(LOGGED):
        builder.Connect(ports[name], measured.get_input_port(i))
    sink = LogVectorOutput(measured.get_output_port(), builder, period)
    sink.set_name("measurement_log")
    bounds = np.cumsum([0, *sizes])
    rows = {name: slice(int(bounds[i]), int(bounds[i + 1])) for i, name in enumerate(LOGGED)}
    return MeasurementLogs(monitor, sink, rows, base_body, list(pushes), normals)


def points_in_world(X_WB: np.ndarray, p_BQ: np.ndarray) -> np.ndarray:
    """(N, k, 3) positions of k points p_BQ (k, 3) of a body whose (N, 3, 4)
    poses [R | p] are X_WB: R p_BQ + p, summed in the order Drake's
    CalcPointsPositions sums (Eigen's: x and y left to right, z from the
    right), so the result is bit-identical to calling it sample by sample."""
    R, p = X_WB[:, None, :, :3], X_WB[:, None, :, 3]
    x = p_BQ[:, None, 0], p_BQ[:, None, 1], p_BQ[:, None, 2]
    p_WQ = (R[..., 0] * x[0] + R[..., 1] * x[1] + R[..., 2] * x[2]) + p
    z = R[..., 2, :]
    p_WQ[..., 2] = (z[..., 0] * p_BQ[:, 0] + (z[..., 1] * p_BQ[:, 1] + z[..., 2] * p_BQ[:, 2])
                    + p[..., 2])
    return p_WQ


def desired_pushes(f_S: np.ndarray, point_bounds: np.ndarray,
                   face_normals: list[np.ndarray | None]) -> np.ndarray:
    """(bodies, N): each contact body's desired push from the allocator's
    forces f_S (3 alpha, N; GAFs, point-major): -(the sum of its points'
    f_Sz) on a foot; on a face, -(the sum of n_W . f_S), along its normal
    (contact body i has the points ``point_bounds[i]:point_bounds[i + 1]``)."""
    b = point_bounds
    out = np.empty((len(face_normals), f_S.shape[1]))
    for i, n in enumerate(face_normals):
        if n is None:
            out[i] = -f_S[2::3][b[i]:b[i + 1]].sum(axis=0)
        else:
            f = f_S[3 * b[i]:3 * b[i + 1]].reshape(-1, 3, f_S.shape[1])  # (points, 3, N)
            out[i] = -np.einsum("j,pjn->n", n, f)
    return out


@dataclass
class MeasuredChunk:
    """Consecutive samples of the measurements: times ``t`` (N,), the monitor's
    array (``MonitorLayout``, (size, N)) and the signals' (``SignalLayout``);
    as logged, the allocator's status (3, N) and the stages' fault flags
    (one row per stage, N)."""

    t: np.ndarray
    monitor: np.ndarray
    signals: np.ndarray
    allocation_status: np.ndarray | None = None
    faults: np.ndarray | None = None


class Measurements:
    """The monitor's and the signals' arrays of a simulated assembly (rows as
    ``layout`` and ``signal_layout`` name them, one column per logged sample),
    rebuilt from the assembly's logs chunk by chunk: ``update`` rebuilds the
    samples logged since its last call, so a running simulation can be
    checked, reduced and written as it goes. With ``drop_logs`` it then
    clears the logs, so that they hold at most one chunk (the root context
    must then be the simulator's mutable one)."""

    def __init__(self, assembly, drop_logs: bool = False):
        plant, robot = assembly.plant, assembly.robot
        logs: MeasurementLogs = assembly.measurement_logs
        self._plant, self._logs = plant, logs
        self._drop_logs = drop_logs
        self._context = plant.CreateDefaultContext()
        self._instance = robot.instance
        self._nq = plant.num_positions(robot.instance)
        self._base = plant.GetBodyByName(logs.base_body, robot.instance)
        feet = [plant.GetBodyByName(c.body, robot.instance) for c in robot.contact_sets]
        pushed = [plant.GetBodyByName(p.body, robot.instance) for p in logs.pushes]
        self._bodies = feet + pushed  # whose poses each sample records
        self._p_BS = [np.asarray(c.p_BS, dtype=float).reshape(-1, 3)
                      for c in robot.contact_sets]
        self._p_BQ = [np.array(p.p_BQ, dtype=float).reshape(1, 3) for p in logs.pushes]
        self._point_bounds = np.cumsum([0] + [len(p) for p in self._p_BS])
        self._face_normals = logs.face_normals
        # The support centre is the ground feet's (as the balancer's target):
        # 1 on their points, None when every contact is a foot.
        self._ground_points = None if not any(robot.on_face) else np.repeat(
            [0.0 if f else 1.0 for f in robot.on_face], [len(p) for p in self._p_BS])[:, None]
        # Each actuated joint's angle: its row in the robot's own state [q; v].
        in_plant = plant.GetPositionsFromArray(
            robot.instance, np.arange(plant.num_positions(), dtype=float))
        row = {int(k): i for i, k in enumerate(in_plant)}
        self._q_rows = np.array([row[plant.GetJointByName(n, robot.instance).position_start()]
                                 for n in robot.joint_names], dtype=int)
        num_feet, num_pushes = len(feet), len(pushed)
        self.layout = MonitorLayout(num_feet, num_pushes)
        self.signal_layout = SignalLayout(len(robot.joint_names), num_pushes,
                                          int(self._point_bounds[-1]), num_feet)
        self.num_samples = 0  # rebuilt so far

    def update(self, root_context) -> MeasuredChunk:
        """The samples logged since the last call."""
        if self._drop_logs:
            log = self._logs.log.FindMutableLog(root_context)
            # Copies: the log's arrays are views that Clear() releases.
            t, data = np.array(log.sample_times()), np.array(log.data())
            log.Clear()
        else:
            log = self._logs.log.FindLog(root_context)
            start = self.num_samples
            # Copies: a log's data() is a view that the next sample may reallocate.
            t = np.array(log.sample_times()[start:])
            data = np.array(log.data()[:, start:])
        self.num_samples += t.size
        return self.rebuild(t, {name: data[rows] for name, rows in self._logs.rows.items()})

    def rebuild(self, t: np.ndarray, logged: dict[str, np.ndarray]) -> MeasuredChunk:
        """The measurements at sample times ``t`` from the signals logged there
        (``logged``: each LOGGED signal's rows, one column per sample)."""
        n = t.size
        status, faults = logged["allocation_status"], logged["faults"]
        if n == 0:
            return MeasuredChunk(t, np.zeros((self.layout.size, 0)),
                                 np.zeros((self.signal_layout.size, 0)), status, faults)
        state, contact = logged["robot_state"], logged["measured_contact"]
        f_S = logged["contact_forces"]
        cop_d, tau, push = logged["desired_cop"], logged["torque"], logged["push_force"]
        weights, moment = logged["com_target_weights"], logged["desired_moment"]
        com, rpy, X_WB = self._replay(state[:self._nq])
        nf = self.layout.num_feet
        p_WS = np.concatenate([points_in_world(X_WB[:, i], p)
                               for i, p in enumerate(self._p_BS)], axis=1)  # (N, alpha, 3)
        p_WQ = [points_in_world(X_WB[:, nf + i], p) for i, p in enumerate(self._p_BQ)]
        f_Sz = f_S[2::3]  # (alpha, N)

        L = self.layout
        m = np.empty((L.size, n))
        m[L.com] = com.T
        if self._ground_points is not None:  # per sample: no foot active keeps them all
            feet = weights * self._ground_points
            weights = np.where(feet.sum(axis=0) > 0.0, feet, weights)
        m[L.support_center] = self._support_center(p_WS, weights)
        m[L.cop] = contact[nf:nf + 2]
        m[L.desired_cop] = cop_d[:2]
        m[L.base_rpy] = rpy.T
        m[L.measured_fz] = contact[:nf]
        m[L.desired_fz] = desired_pushes(f_S, self._point_bounds, self._face_normals)
        m[L.push] = push

        S = self.signal_layout
        s = np.empty((S.size, n))
        s[S.q] = state[self._q_rows]
        s[S.tau] = tau
        if p_WQ:
            s[S.push_points] = np.concatenate(p_WQ, axis=1).reshape(n, -1).T
        s[S.contact_points] = p_WS.reshape(n, -1).T  # point-major
        s[S.desired_point_fz] = -f_Sz
        s[S.foot_tilt] = np.arccos(np.clip(X_WB[:, :nf, 2, 2], -1.0, 1.0)).T
        s[S.desired_moment] = moment
        f_P = np.stack([f_S[0::3].sum(axis=0), f_S[1::3].sum(axis=0), f_Sz.sum(axis=0)])
        s[S.cmp] = centroidal_moment_pivot(f_P, com.T, cop_d[2])[:2]
        return MeasuredChunk(t, m, s, status, faults)

    def _replay(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """CoM (N, 3), base roll-pitch-yaw (N, 3) and the recorded bodies'
        poses (N, bodies, 3, 4) of the robot at positions q (nq, N); the
        velocities change none of them."""
        plant, ctx, instance, base = self._plant, self._context, self._instance, self._base
        set_positions, pose = plant.SetPositions, plant.EvalBodyPoseInWorld
        com_of, instances = plant.CalcCenterOfMassPositionInWorld, [instance]
        bodies = self._bodies
        q = np.ascontiguousarray(q.T)
        n = len(q)
        com, rpy = np.empty((n, 3)), np.empty((n, 3))
        X_WB = np.empty((n, len(bodies), 3, 4))
        for k in range(n):
            set_positions(ctx, instance, q[k])
            com[k] = com_of(ctx, instances)
            rpy[k] = RollPitchYaw(pose(ctx, base).rotation()).vector()
            for j, body in enumerate(bodies):
                X_WB[k, j] = pose(ctx, body).GetAsMatrix34()
        return com, rpy, X_WB

    @staticmethod
    def _support_center(p_WS: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """(2, N): the balancer's target, the contact points' centre weighted by
        the support schedule (their plain centre when every weight is 0)."""
        xy = p_WS[:, :, :2]  # (N, alpha, 2)
        total = weights.sum(axis=0)
        weighted = np.einsum("nai,an->in", xy, weights) / np.where(total > 0, total, 1.0)
        return np.where(total > 0, weighted, xy.mean(axis=1).T)
