"""A run's time series by name, and its ``.npz`` / ``.csv`` files.

Columns (one sample per ``report.sample_period``; forces are ground
reactions, up positive [N]; angles [rad]; positions in the world frame [m]):

- ``com_x, com_y, com_z``: centre of mass; ``support_center_x, _y``: centre of
  the preset contact points (the balancer's goal);
- ``cop_x, cop_y``: actual CoP from Drake's contact results (NaN when nothing
  touches); ``desired_cop_x, _y``: the CoP clamp's output;
- ``base_roll, base_pitch, base_yaw``: floating base attitude;
- ``fz_measured.<foot>``, ``fz_desired.<foot>``: each contact body's measured
  vertical force and the sum of its desired contact forces' vertical parts
  (a contact on a scene face: both along the face's normal, push positive);
- ``q.<joint>``, ``tau.<joint>``: joint angles and delivered torques [N m];
- ``push<i>.force_x, _y, _z``: push i's force while active (else 0);
  ``push<i>.point_x, _y, _z``: where its point of application is;
- ``point_x.<foot>.<point>`` (and ``_y``, ``_z``): preset contact points;
  ``point_fz_desired.<foot>.<point>``: their desired force (negative: pull);
- ``tilt.<foot>``: angle of the contact body's z axis from the vertical;
- ``desired_moment_x, _y, _z``: the controller's desired moment N about the
  CoM (ground-applied, as f_P; zero without the trunk term) [N m];
- ``cmp_x, cmp_y``: the centroidal moment pivot of the desired contact forces
  through the CoM (the desired CoP when N is zero; NaN when they push nothing).
"""

from __future__ import annotations

import json
import os
import shutil
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hyon.measure.monitor import MeasuredChunk, Measurements
from hyon.outputs import LOG_FORMATS, Output, OutputError, check_output, write_output
from hyon.scenario.schema import Scenario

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
    def ground_feet(self) -> list[str]:
        """The contact bodies on the ground (``feet`` but the face contacts)."""
        faces = set(self.meta.get("face_contacts", ()))
        return [f for f in self.meta["feet"] if f not in faces]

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

    def at(self, k: int) -> RunLog:
        """Sample ``k`` alone (a copy, so it keeps no chunk alive)."""
        k = slice(k, k + 1 or None)
        return RunLog(self.t[k].copy(), {n: v[k].copy() for n, v in self.columns.items()},
                      self.meta)


class LogColumns:
    """Names the rows of a assembly's measurements (hyon.measure.monitor) as the log's
    columns; ``log`` turns a ``MeasuredChunk`` into a ``RunLog`` of views."""

    def __init__(self, assembly, scenario: Scenario, measurements: Measurements):
        self.meta = log_meta(assembly, scenario)
        L, S = measurements.layout, measurements.signal_layout
        robot = assembly.robot
        rows: dict[str, tuple[str, int]] = {}  # column: (array, row), in the files' order
        for k, a in enumerate("xyz"):
            rows[f"com_{a}"] = "monitor", L.com.start + k
        for name, sl in (("support_center", L.support_center), ("cop", L.cop),
                         ("desired_cop", L.desired_cop)):
            rows[f"{name}_x"], rows[f"{name}_y"] = ("monitor", sl.start), ("monitor", sl.start + 1)
        for k, a in enumerate(("roll", "pitch", "yaw")):
            rows[f"base_{a}"] = "monitor", L.base_rpy.start + k
        for i, foot in enumerate(robot.contact_labels):
            rows[f"fz_measured.{foot}"] = "monitor", L.measured_fz.start + i
            rows[f"fz_desired.{foot}"] = "monitor", L.desired_fz.start + i
        for i in range(L.num_pushes):
            for k, a in enumerate("xyz"):
                rows[f"push{i}.force_{a}"] = "monitor", L.push.start + 3 * i + k
                rows[f"push{i}.point_{a}"] = "signals", S.push_points.start + 3 * i + k
        for j, joint in enumerate(robot.joint_names):
            rows[f"q.{joint}"] = "signals", S.q.start + j
            rows[f"tau.{joint}"] = "signals", S.tau.start + j
        for j, point in enumerate(self.meta["points"]):
            for k, a in enumerate("xyz"):
                rows[f"point_{a}.{point}"] = "signals", S.contact_points.start + 3 * j + k
            rows[f"point_fz_desired.{point}"] = "signals", S.desired_point_fz.start + j
        for i, foot in enumerate(robot.contact_labels):
            rows[f"tilt.{foot}"] = "signals", S.foot_tilt.start + i
        for k, a in enumerate("xyz"):
            rows[f"desired_moment_{a}"] = "signals", S.desired_moment.start + k
        for k, a in enumerate("xy"):
            rows[f"cmp_{a}"] = "signals", S.cmp.start + k
        self._rows = rows

    def log(self, chunk: MeasuredChunk) -> RunLog:
        arrays = {"monitor": chunk.monitor, "signals": chunk.signals}
        return RunLog(chunk.t, {n: arrays[a][row] for n, (a, row) in self._rows.items()},
                      self.meta)


def log_meta(assembly, scenario: Scenario) -> dict:
    """What a run's columns describe: joint and contact labels, pushes, plot choices, mass."""
    robot = assembly.robot
    return {
        "mass_kg": float(assembly.mass),
        "feet": list(robot.contact_labels),
        # Contact bodies on a scene face (a hand on a table): not feet.
        "face_contacts": [label for label, face in zip(robot.contact_labels, robot.on_face,
                                                        strict=True) if face],
        "points": [p.replace("/", ".") for p in robot.point_labels],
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


def collect_log(assembly, context, scenario: Scenario) -> RunLog:
    """Every sample still held in a simulated ``assembly``'s logs, by name."""
    measurements = Measurements(assembly)
    return LogColumns(assembly, scenario, measurements).log(measurements.update(context))


PLOT_SAMPLES = 1 << 15  # a log longer than this (65 s at 2 ms) is kept decimated


class DecimatedLog:
    """A run's log in bounded memory, fed chunk by chunk, for its figure
    (hyon.measure.plots) and for looking at it: every sample while the run has at
    most ``max_samples``. Beyond that, the first sample and then buckets of
    ``stride`` consecutive samples (the stride doubling as the run goes on),
    each bucket as two samples at its first and its last time holding each
    column's smallest and largest value in it (NaN left out; the largest
    first where the column falls towards the next bucket), in at most half
    of ``max_samples``: the envelope that a line through every sample fills
    at the figure's resolution. Its arrays are allocated once (the samples'
    buffer for ``expected_samples``, doubling if more come, up to
    ``max_samples``), so the memory it takes does not fragment as the run
    goes on."""

    def __init__(self, max_samples: int = PLOT_SAMPLES, expected_samples: int = 4096):
        self._max = max(8, max_samples)
        self._expected = expected_samples  # the buffer's first capacity
        self._names: list[str] = []
        self._meta: dict = {}
        self._raw: np.ndarray | None = None  # (1 + columns, capacity): t, then the columns
        self._num_raw = 0  # every sample while stride is 1, else those not yet bucketed
        self.stride = 1
        self._first: np.ndarray | None = None  # (1 + columns, 1)
        self._low: np.ndarray | None = None  # each bucket's minima, (1 + columns, max / 4)
        self._high: np.ndarray | None = None
        self._num_buckets = 0

    def add(self, log: RunLog) -> None:
        if log.t.size == 0:
            return
        if not self._names:
            self._names, self._meta = list(log.columns), log.meta
        block = np.vstack([log.t, *log.columns.values()])
        if self.stride == 1 and self._num_raw + block.shape[1] <= self._max:
            self._append_raw(block)
            return
        if self.stride == 1:  # from now on decimated
            raw = self._raw[:, :self._num_raw]
            self._first = raw[:, :1].copy()
            self._low, self._high = (np.empty((raw.shape[0], self._max // 4)) for _ in "lh")
            self._raw, self._num_raw, self.stride = None, 0, 4
            for start in range(1, raw.shape[1], 4096):  # a slice at a time: small copies
                self._bucket(raw[:, start:start + 4096])
        self._bucket(block)

    def _append_raw(self, block: np.ndarray) -> None:
        n = self._num_raw + block.shape[1]
        if self._raw is None or n > self._raw.shape[1]:
            capacity = min(self._max, max(n, self._expected, 2 * (0 if self._raw is None
                                                                  else self._raw.shape[1])))
            grown = np.empty((block.shape[0], capacity))
            if self._raw is not None:
                grown[:, :self._num_raw] = self._raw[:, :self._num_raw]
            self._raw = grown
        self._raw[:, self._num_raw:n] = block
        self._num_raw = n

    def _bucket(self, block: np.ndarray) -> None:
        """Turns the whole buckets among the samples not yet bucketed and
        ``block`` into envelopes, first halving the buckets kept (doubling
        the stride) if they would not fit."""
        if self._num_raw:
            block = np.hstack([self._raw[:, :self._num_raw], block])
        while self._num_buckets + -(-block.shape[1] // self.stride) > self._low.shape[1]:
            self._merge()
        k = block.shape[1] // self.stride
        n = k * self.stride
        if k:
            grouped = block[:, :n].reshape(block.shape[0], k, self.stride)
            b = self._num_buckets
            np.fmin.reduce(grouped, axis=2, out=self._low[:, b:b + k])
            np.fmax.reduce(grouped, axis=2, out=self._high[:, b:b + k])
            self._num_buckets += k
        self._raw, self._num_raw = block[:, n:].copy(), block.shape[1] - n

    def _merge(self) -> None:
        """Neighbouring buckets as one (an odd last one stays as it is), in place."""
        b = self._num_buckets // 2 * 2
        m = b // 2
        for kept, pick in ((self._low, np.fmin), (self._high, np.fmax)):
            merged = pick(kept[:, :b:2], kept[:, 1:b:2])
            kept[:, :m] = merged
            kept[:, m:m + self._num_buckets - b] = kept[:, b:self._num_buckets]
        self._num_buckets = m + self._num_buckets - b
        self.stride *= 2

    def log(self) -> RunLog | None:
        """The log kept so far (None before the first sample)."""
        if not self._names:
            return None
        if self.stride == 1:
            table = self._raw[:, :self._num_raw]
        else:  # filled in place: the buckets' minimum, then maximum, in turn
            b, p = self._num_buckets, self._num_raw
            table = np.empty((1 + len(self._names), 1 + 2 * b + p))
            table[:, :1] = self._first
            table[:, 1:1 + 2 * b:2], table[:, 2:2 + 2 * b:2] = self._low[:, :b], self._high[:, :b]
            table[:, 1 + 2 * b:] = self._raw[:, :p]
            # Where a column falls towards the next bucket, its maximum first:
            # a line through a falling stretch then does not zig-zag.
            for row in table:  # row by row, to hold little more than the table
                low, high = row[1:1 + 2 * b:2], row[2:2 + 2 * b:2]
                middle = low + high
                falling = np.append(middle[1:] < middle[:-1], False)
                low[falling], high[falling] = high[falling], low[falling]
        return RunLog(table[0], dict(zip(self._names, table[1:], strict=True)), self._meta)


def check_log_path(path: str, inputs=(), option: str = "--log") -> Output | None:
    """The checked log output (hyon.outputs): ``.npz`` or ``.csv`` in a folder
    that takes new files, not a device, FIFO or input; raises ScenarioError."""
    return check_output(path, option, LOG_FORMATS, inputs)


class LogWriter:
    """Writes a run's log to ``path`` chunk by chunk, holding none of it in
    memory: ``.csv`` (a header row, then one row per sample) or ``.npz``
    (arrays by column name, plus ``t`` and ``meta`` as JSON, as
    ``numpy.savez_compressed`` writes them). The chunks go to a spool file
    beside the target; ``close`` writes the file from it through
    ``hyon.outputs.write_output`` (atomically, through a symbolic link), so
    until then an existing ``path`` is left untouched. A chunk that cannot be
    spooled (a full disk) marks the log failed, and ``close`` says so;
    ``abort`` removes the spool."""

    def __init__(self, path: str | Path, meta: dict, option: str = "--log"):
        self.path = Path(path)
        self.option = option
        self._kind = self.path.suffix.lower()
        if self._kind not in LOG_SUFFIXES:
            raise ValueError(f"unknown log file type {self.path.suffix!r}; valid: {LOG_SUFFIXES}")
        self._meta = meta
        target = Path(os.path.realpath(self.path))
        self._spool = target.with_name(f".{target.name[:64]}.{os.getpid()}.spool")
        self._file = self._spool.open("wb")
        self._names: list[str] | None = None
        self._blocks: list[int] = []  # samples per chunk in the spool file
        self._error = ""

    def write(self, log: RunLog) -> None:
        if self._error:
            return
        try:
            if self._names is None:
                self._names = ["t", *log.columns]
                if self._kind == ".csv":
                    self._file.write((",".join(self._names) + "\n").encode())
            table = np.vstack([log.t, *log.columns.values()])  # (columns, samples)
            if self._kind == ".csv":
                np.savetxt(self._file, table.T, delimiter=",", fmt="%.9g")
            else:
                self._file.write(np.ascontiguousarray(table, dtype="<f8").data)
                self._blocks.append(log.t.size)
        except OSError as e:
            self._error = e.strerror or str(e)
            self.abort()

    def close(self) -> None:
        """Completes the file (replacing an existing one); raises OutputError
        if it cannot be written."""
        if self._error:
            raise OutputError(f"{self.option} {self.path}: cannot write: {self._error}")
        self._file.close()
        try:
            write_output(self.path, self._finish, self.option)
        finally:
            self._spool.unlink(missing_ok=True)

    def abort(self) -> None:
        self._file.close()
        self._spool.unlink(missing_ok=True)

    def _finish(self, f) -> None:
        if self._kind == ".csv":
            with self._spool.open("rb") as spool:
                shutil.copyfileobj(spool, f, 1 << 20)
        else:
            self._assemble(f)

    def _assemble(self, out, block_bytes: int = 1 << 20) -> None:
        """Each column as one ``.npy`` member, read block by block from the spool."""
        names, total = self._names or ["t"], sum(self._blocks)
        with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED, allowZip64=True) as archive, \
                self._spool.open("rb") as spool:
            for j, name in enumerate(names):
                with archive.open(f"{name}.npy", "w", force_zip64=True) as member:
                    np.lib.format.write_array_header_1_0(
                        member, {"descr": "<f8", "fortran_order": False, "shape": (total,)})
                    offset = 0
                    for n in self._blocks:  # column j of each chunk's (columns, n) table
                        spool.seek(offset + 8 * j * n)
                        left = 8 * n
                        while left:
                            data = spool.read(min(left, block_bytes))
                            member.write(data)
                            left -= len(data)
                        offset += 8 * n * len(names)
                if j == 0:
                    with archive.open("meta.npy", "w", force_zip64=True) as member:
                        np.lib.format.write_array(member, np.array(json.dumps(self._meta)))


def write_log(path: str | Path, log: RunLog, option: str = "--log") -> None:
    """A whole log at once (``LogWriter``)."""
    writer = LogWriter(path, log.meta, option)
    try:
        writer.write(log)
        writer.close()
    except BaseException:
        writer.abort()
        raise


def read_log(path: str | Path) -> RunLog:
    """Reads a ``.npz`` log written by ``write_log``."""
    with np.load(path, allow_pickle=False) as data:
        meta = json.loads(str(data["meta"]))
        columns = {k: data[k] for k in data.files if k not in ("t", "meta")}
        return RunLog(data["t"], columns, meta)
