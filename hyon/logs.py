"""A run's time series by name, and its ``.npz`` / ``.csv`` files.

Columns (one sample per ``report.sample_period``; forces are ground
reactions, up positive [N]; angles [rad]; positions in the world frame [m]):

- ``com_x, com_y, com_z``: centre of mass; ``support_center_x, _y``: centre of
  the preset contact points (the balancer's goal);
- ``cop_x, cop_y``: actual CoP from Drake's contact results (NaN when nothing
  touches); ``desired_cop_x, _y``: the CoP clamp's output;
- ``base_roll, base_pitch, base_yaw``: floating base attitude;
- ``fz_measured.<foot>``, ``fz_desired.<foot>``: each contact body's measured
  vertical force and the sum of its desired contact forces;
- ``q.<joint>``, ``tau.<joint>``: joint angles and delivered torques [N m];
- ``push<i>.force_x, _y, _z``: push i's force while active (else 0);
  ``push<i>.point_x, _y, _z``: where its point of application is;
- ``point_x.<foot>.<point>`` (and ``_y``, ``_z``): preset contact points;
  ``point_fz_desired.<foot>.<point>``: their desired force (negative: pull);
- ``tilt.<foot>``: angle of the contact body's z axis from the vertical.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hyon.monitor import Measurements
from hyon.outputs import LOG_FORMATS, Output, check_output, write_output
from hyon.scenario import Scenario

LOG_SUFFIXES = tuple(f".{f}" for f in LOG_FORMATS)


@dataclass
class RunLog:
    """Sample times ``t`` [s], columns by name, and what they describe (``meta``:
    joint and contact labels, pushes, plot choices, mass)."""

    t: np.ndarray
    columns: dict[str, np.ndarray]
    meta: dict = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    @property
    def feet(self) -> list[str]:
        return self.meta["feet"]

    @property
    def pushes(self) -> list[dict]:
        return self.meta["pushes"]

    def xy(self, prefix: str) -> np.ndarray:
        """(2, N) array of ``prefix_x`` and ``prefix_y``."""
        return np.vstack([self.columns[f"{prefix}_x"], self.columns[f"{prefix}_y"]])

    def push_point(self, i: int) -> np.ndarray:
        """(3, N) positions of push i's point of application."""
        return np.vstack([self.columns[f"push{i}.point_{a}"] for a in "xyz"])

    def points_z(self, foot: str) -> np.ndarray:
        """(k, N) heights of a contact body's preset points."""
        return np.vstack([self.columns[f"point_z.{p}"] for p in self.meta["points"]
                          if p.split(".", 1)[0] == foot])

    def sliced(self, t_end: float) -> RunLog:
        """The samples up to ``t_end``."""
        keep = self.t <= t_end
        return RunLog(self.t[keep], {k: v[keep] for k, v in self.columns.items()}, self.meta)


def collect_log(station, context, scenario: Scenario,
                measurements: Measurements | None = None) -> RunLog:
    """The monitor's and the signals' arrays of a simulated ``station`` by
    name; ``measurements`` (hyon.monitor), when given, already rebuilt from
    its logs up to some time, saves replaying those samples again."""
    if measurements is None:
        measurements = Measurements(station)
    measurements.update(context)
    t, m, s = measurements.t.copy(), measurements.monitor, measurements.signals
    L, S = measurements.layout, measurements.signal_layout
    robot = station.robot
    cols: dict[str, np.ndarray] = {}
    for k, a in enumerate("xyz"):
        cols[f"com_{a}"] = m[L.com.start + k]
    for name, sl in (("support_center", L.support_center), ("cop", L.cop),
                     ("desired_cop", L.desired_cop)):
        cols[f"{name}_x"], cols[f"{name}_y"] = m[sl.start], m[sl.start + 1]
    for k, a in enumerate(("roll", "pitch", "yaw")):
        cols[f"base_{a}"] = m[L.base_rpy.start + k]
    for i, foot in enumerate(robot.contact_labels):
        cols[f"fz_measured.{foot}"] = m[L.measured_fz.start + i]
        cols[f"fz_desired.{foot}"] = m[L.desired_fz.start + i]
    for i in range(L.num_pushes):
        for k, a in enumerate("xyz"):
            cols[f"push{i}.force_{a}"] = m[L.push.start + 3 * i + k]
            cols[f"push{i}.point_{a}"] = s[S.push_points.start + 3 * i + k]
    for j, joint in enumerate(robot.joint_names):
        cols[f"q.{joint}"] = s[S.q.start + j]
        cols[f"tau.{joint}"] = s[S.tau.start + j]
    points = [p.replace("/", ".") for p in robot.point_labels]
    for j, point in enumerate(points):
        for k, a in enumerate("xyz"):
            cols[f"point_{a}.{point}"] = s[S.contact_points.start + 3 * j + k]
        cols[f"point_fz_desired.{point}"] = s[S.desired_point_fz.start + j]
    for i, foot in enumerate(robot.contact_labels):
        cols[f"tilt.{foot}"] = s[S.foot_tilt.start + i]
    meta = {
        "mass_kg": float(station.mass),
        "feet": list(robot.contact_labels),
        "points": points,
        "joints": list(robot.joint_names),
        "pushes": [{"body": p.body, "p_BQ": list(p.p_BQ), "force": list(p.force),
                    "start": p.start, "duration": p.duration} for p in scenario.pushes],
        "plot": {"axis": scenario.plot.axis, "base_angle": scenario.plot.base_angle,
                 "torso_joints": list(scenario.plot.torso_joints),
                 "hip_joints": list(scenario.plot.hip_joints)},
        "contact_sphere_radius": (scenario.robot.contact_sphere_radius
                                  if scenario.robot.collision == "contact_points" else 0.0),
        "ground_steps": [{"center": list(g.center), "size": list(g.size)}
                         for g in scenario.ground.steps],
        "settle_time": scenario.report.settle_time,
        "settle_tolerance": scenario.report.settle_tolerance,
    }
    return RunLog(t, cols, meta)


def check_log_path(path: str, inputs=(), option: str = "--log") -> Output | None:
    """The checked log output (hyon.outputs): ``.npz`` or ``.csv`` in a folder
    that takes new files, not a device, FIFO or input; raises ScenarioError."""
    return check_output(path, option, LOG_FORMATS, inputs)


def write_log(path: str | Path, log: RunLog, option: str = "--log") -> None:
    """Writes ``.npz`` (arrays by column name, plus ``t`` and ``meta`` as
    JSON) or ``.csv`` (a header row, then one row per sample), atomically."""
    path = Path(path)
    if path.suffix.lower() == ".npz":
        def write(f):
            np.savez_compressed(f, t=log.t, meta=np.array(json.dumps(log.meta)),
                                **log.columns)
    elif path.suffix.lower() == ".csv":
        def write(f):
            names = ["t", *log.columns]
            table = np.column_stack([log.t, *log.columns.values()])
            np.savetxt(f, table, delimiter=",", header=",".join(names), comments="",
                       fmt="%.9g")
    else:
        raise ValueError(f"unknown log file type {path.suffix!r}; valid: {LOG_SUFFIXES}")
    write_output(path, write, option)


def read_log(path: str | Path) -> RunLog:
    """Reads a ``.npz`` log written by ``write_log``."""
    with np.load(path, allow_pickle=False) as data:
        meta = json.loads(str(data["meta"]))
        columns = {k: data[k] for k in data.files if k not in ("t", "meta")}
        return RunLog(data["t"], columns, meta)
