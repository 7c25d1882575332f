"""The report's experiment figures, from a run's log (hyon.measure.logs.RunLog).

- CoP tracking: desired CoP against the actual CoP from contact results;
- each push: the CoM's peak deviation from where it was when the push began,
  the settling time after the push ends, and the pushed point's displacement;
- each contact body: its final tilt and what its preset points rest on
  (uneven ground, appendix C);
- the allocation's pull requests: samples where a preset point is asked to pull.

Each figure is a running quantity (``ExperimentStats``): the log is fed to it
chunk by chunk, in time order, and nothing of a chunk is kept beyond a few
numbers, so a run's memory does not grow with its length. The figures equal
those of the whole log at once (``experiment_report``): maxima, minima, counts
and last values exactly, means and RMS values to rounding (their sums are
summed chunk by chunk).
"""

from __future__ import annotations

import math

import numpy as np

from hyon.measure.logs import RunLog

GRAVITY = 9.81


def com_error(log: RunLog) -> np.ndarray:
    """Horizontal distance of the CoM from the support centre [m]."""
    return np.linalg.norm(log.xy("com") - log.xy("support_center"), axis=0)


class CopTracking:
    """RMS and peak of |desired CoP - actual CoP| (horizontal) [m] from
    ``from_time`` on, over the samples where the CoP is defined."""

    def __init__(self, from_time: float):
        self._from, self._n, self._sum_sq, self._max = from_time, 0, 0.0, -math.inf

    def add(self, log: RunLog) -> None:
        err = np.linalg.norm(log.xy("desired_cop") - log.xy("cop"), axis=0)
        err = err[(log.t >= self._from) & np.isfinite(err)]
        if err.size:
            self._n += err.size
            self._sum_sq += float(np.sum(err ** 2))
            self._max = max(self._max, float(err.max()))

    def result(self) -> dict:
        if self._n == 0:
            return {"cop_tracking_rms_error_m": None, "cop_tracking_max_error_m": None}
        return {"cop_tracking_rms_error_m": math.sqrt(self._sum_sq / self._n),
                "cop_tracking_max_error_m": self._max}


class FootForceRms:
    """Per contact body, the RMS of measured minus desired vertical force from
    ``from_time`` on, as a fraction of the weight ``weight`` [N]."""

    def __init__(self, feet: list[str], weight: float, from_time: float):
        self._feet, self._weight, self._from = feet, weight, from_time
        self._n, self._sum_sq = 0, dict.fromkeys(feet, 0.0)

    def add(self, log: RunLog) -> None:
        keep = log.t >= self._from
        self._n += int(np.count_nonzero(keep))
        for foot in self._feet:
            err = log[f"fz_measured.{foot}"][keep] - log[f"fz_desired.{foot}"][keep]
            self._sum_sq[foot] += float(np.sum(err ** 2))

    def result(self) -> dict:
        return {"foot_force_rms_error_of_weight": {
            foot: math.sqrt(s / self._n) / self._weight for foot, s in self._sum_sq.items()}}


# A desired reaction below -PULL_TOLERANCE [N] is a pull. The allocations'
# forces are exact to about 1e-11 of the request (1e-8 N on a full-size robot):
# a point at its pyramid's apex, zero force, comes out 1e-13 N either side.
PULL_TOLERANCE = 1e-6


class PullRequests:
    """How often, and how hard, the allocation asks a preset point to pull
    (its desired vertical reaction below ``-PULL_TOLERANCE``), from
    ``from_time`` on."""

    def __init__(self, points: list[str], from_time: float):
        self._points, self._from = points, from_time
        self._n, self._pulls, self._worst = 0, 0, math.inf

    def add(self, log: RunLog) -> None:
        keep = log.t >= self._from
        if not keep.any():
            return
        fz = np.vstack([log[f"point_fz_desired.{p}"][keep] for p in self._points])
        worst = fz.min(axis=0)
        self._n += worst.size
        self._pulls += int(np.count_nonzero(worst < -PULL_TOLERANCE))
        self._worst = min(self._worst, float(worst.min()))

    def result(self) -> dict:
        worst = -self._worst if -self._worst > PULL_TOLERANCE else 0.0
        return {"commanded_pulls": {"pull_sample_fraction": self._pulls / self._n,
                                    "max_pull_N": worst}}


class Settling:
    """Seconds after ``after`` until an error stays below ``tolerance`` to the
    last sample fed; None if it is above it at the last sample, or if no
    sample came at or after ``after``. Fed in time order, chunk by chunk."""

    def __init__(self, after: float, tolerance: float):
        self._after, self._tolerance = after, tolerance
        self._late = False  # a sample at or after `after` came
        self._above = False  # the last one was above the tolerance
        self._settled_at: float | None = None  # the first sample after the last above

    def add(self, t: np.ndarray, error: np.ndarray) -> None:
        late = t >= self._after
        if not late.any():
            return
        t, error = t[late], error[late]
        if self._above:  # the previous chunk ended above the tolerance
            self._settled_at = float(t[0] - self._after)
        above = np.nonzero(error > self._tolerance)[0]
        self._late = True
        self._above = bool(above.size) and above[-1] == t.size - 1
        if above.size and not self._above:
            self._settled_at = float(t[above[-1] + 1] - self._after)

    def result(self) -> float | None:
        if not self._late or self._above:
            return None
        return 0.0 if self._settled_at is None else self._settled_at


def settling_time(t: np.ndarray, error: np.ndarray, after: float,
                  tolerance: float) -> float | None:
    """``Settling`` of the whole series at once."""
    settling = Settling(after, tolerance)
    settling.add(t, error)
    return settling.result()


class PushWindow:
    """One push's figures over the window from its start to ``window_end``
    (the next push's start, or the end of the run): the CoM's and the pushed
    point's displacement from the window's first sample, the CoM's error and
    height range, and the settling time after the push ends."""

    def __init__(self, index: int, push: dict, window_end: float, tolerance: float):
        self._index, self._push, self._window_end = index, push, window_end
        self._start, self._end = push["start"], push["start"] + push["duration"]
        self._settling = Settling(self._end, tolerance)
        self._com0 = self._point0 = None  # at the window's first sample
        self._peak_com = self._peak_error = self._peak_point = -math.inf
        self._z_min, self._z_max = math.inf, -math.inf
        self._at_end = self._final = None

    def add(self, log: RunLog, error: np.ndarray) -> None:
        idx = np.nonzero((log.t >= self._start) & (log.t <= self._window_end))[0]
        if idx.size == 0:
            return
        com = np.vstack([log["com_x"][idx], log["com_y"][idx]])
        point = log.push_point(self._index)[:, idx]
        if self._com0 is None:
            self._com0, self._point0 = com[:, :1], point[:, :1]
        d_com = np.linalg.norm(com - self._com0, axis=0)
        d_point = np.linalg.norm(point - self._point0, axis=0)
        z = log["com_z"][idx]
        self._peak_com = max(self._peak_com, float(d_com.max()))
        self._peak_error = max(self._peak_error, float(error[idx].max()))
        self._z_min, self._z_max = min(self._z_min, float(z.min())), max(self._z_max,
                                                                          float(z.max()))
        self._peak_point = max(self._peak_point, float(d_point.max()))
        during = log.t[idx] <= self._end
        if during.any():
            self._at_end = float(d_point[during][-1])
        self._final = float(d_point[-1])
        self._settling.add(log.t[idx], error[idx])

    def result(self) -> dict:
        push = self._push
        entry = {"body": push["body"], "start_s": self._start, "end_s": self._end,
                 "force_N": push["force"],
                 "impulse_Ns": float(np.linalg.norm(push["force"]) * push["duration"])}
        if self._com0 is None:
            entry["applied"] = False
            return entry
        entry.update({
            "applied": True,
            "peak_com_deviation_m": self._peak_com,
            "peak_com_error_m": self._peak_error,
            "com_height_range_m": self._z_max - self._z_min,
            "settling_time_s": self._settling.result(),
            "peak_displacement_m": self._peak_point,
            "displacement_at_push_end_m": self._at_end,
            "final_displacement_m": self._final,
        })
        return entry


def push_windows(pushes: list[dict], tolerance: float) -> list[PushWindow]:
    """One ``PushWindow`` per push, each up to the next push's start."""
    starts = sorted(p["start"] for p in pushes)
    windows = []
    for i, push in enumerate(pushes):
        later = [s for s in starts if s > push["start"]]
        windows.append(PushWindow(i, push, later[0] if later else math.inf, tolerance))
    return windows


def support_height(log: RunLog, x, y):
    """Top of the ground (z = 0) or of the highest step under (x, y) [m]; for
    arrays of points, an array."""
    top = np.zeros(np.broadcast(x, y).shape)
    for step in log.meta.get("ground_steps", []):
        (cx, cy, cz), (lx, ly, lz) = step["center"], step["size"]
        under = (np.abs(x - cx) <= lx / 2) & (np.abs(y - cy) <= ly / 2)
        top = np.where(under, np.maximum(top, cz + lz / 2), top)
    return float(top) if top.ndim == 0 else top


class ContactBodies:
    """Per contact body: its largest lift during the run (the height of its
    lowest preset point above the surface under it, the largest over the
    samples) [m], and the largest height any of its points reached (a body
    tilted on one edge lifts its other points); at the end of the run: its
    tilt [deg]; how far it has moved horizontally since the start (slipped or
    stepped) [m]; for each preset point the height of the surface it rests on
    (None: hanging more than ``rest_gap`` above it); and ``flat_on_height_m``,
    the height of the one surface at least three of its points rest on with
    the body tilted less than ``flat_tilt`` (None if there is no such
    surface). Keeps the first and the last sample, the largest tilt and the largest lift."""

    def __init__(self, rest_gap: float = 0.005, flat_tilt: float = math.radians(3.0)):
        self._rest_gap, self._flat_tilt = rest_gap, flat_tilt
        self._first: RunLog | None = None
        self._last: RunLog | None = None
        self._max_tilt: dict[str, float] = {}
        self._max_lift: dict[str, float] = {}
        self._max_point_lift: dict[str, float] = {}

    def add(self, log: RunLog) -> None:
        if log.t.size == 0:
            return
        if self._first is None:
            self._first = log.at(0)
        self._last = log.at(-1)
        for foot in log.ground_feet:
            tilt = float(log[f"tilt.{foot}"].max())
            self._max_tilt[foot] = max(self._max_tilt.get(foot, -math.inf), tilt)
            heights = self._heights(log, foot)
            for table, height in ((self._max_lift, heights.min(axis=0)),
                                  (self._max_point_lift, heights.max(axis=0))):
                table[foot] = max(table.get(foot, -math.inf), float(height.max()))

    @staticmethod
    def _heights(log: RunLog, foot: str) -> np.ndarray:
        """(points, samples): the body's preset points' heights above the
        surface under each (the contact spheres' radius taken off)."""
        r = log.meta.get("contact_sphere_radius", 0.0)
        names = [p for p in log.meta["points"] if p.split(".", 1)[0] == foot]
        x, y, z = (np.array([log[f"point_{a}.{p}"] for p in names]) for a in "xyz")
        return z - r - support_height(log, x, y)

    def result(self) -> dict:
        first, last = self._first, self._last
        r = last.meta.get("contact_sphere_radius", 0.0)
        out = {}
        for foot in last.ground_feet:
            names = [p for p in last.meta["points"] if p.split(".", 1)[0] == foot]
            xy = [np.array([[log[f"point_{a}.{p}"] for a in "xy"] for p in names]).mean(axis=0)
                  for log in (first, last)]
            gaps, rests = {}, {}
            for p in names:
                x, y, z = (float(last[f"point_{a}.{p}"][-1]) for a in "xyz")
                top = support_height(last, x, y)
                label = p.split(".", 1)[1]
                gaps[label] = z - r - top
                rests[label] = top if gaps[label] < self._rest_gap else None
            heights = [h for h in rests.values() if h is not None]
            levels = {round(h, 6) for h in heights}
            tilt = float(last[f"tilt.{foot}"][-1])
            flat_on = None
            if len(levels) == 1 and len(heights) >= 3 and tilt < self._flat_tilt:
                flat_on = heights[0]
            out[foot] = {
                "final_tilt_deg": math.degrees(tilt),
                "max_tilt_deg": math.degrees(self._max_tilt[foot]),
                "max_lift_m": self._max_lift[foot],
                "max_point_lift_m": self._max_point_lift[foot],
                "final_horizontal_displacement_m": float(np.linalg.norm(xy[1][:, -1]
                                                                        - xy[0][:, -1])),
                "final_point_gaps_m": gaps,
                "final_point_support_heights_m": rests,
                "flat_on_height_m": flat_on,
            }
        return {"contact_bodies": out}


class ExperimentStats:
    """The report's experiment section (beside ``hyon.measure.report.BalanceStats``),
    fed a run's log chunk by chunk. The statistics from ``settle_time`` on
    fall back to the last sample alone when the run ends before it."""

    def __init__(self, meta: dict):
        self._meta = meta
        self._settled = self._settled_stats(meta["settle_time"])
        self._pushes = push_windows(meta["pushes"], meta["settle_tolerance"])
        self._bodies = ContactBodies()
        self._last: RunLog | None = None

    def _settled_stats(self, from_time: float) -> list:
        meta = self._meta
        return [CopTracking(from_time),
                FootForceRms([f for f in meta["feet"] if f not in meta.get("face_contacts", ())],
                             meta["mass_kg"] * GRAVITY, from_time),
                PullRequests(meta["points"], from_time)]

    def add(self, log: RunLog) -> None:
        if log.t.size == 0:
            return
        self._last = log.at(-1)
        for stat in self._settled:
            stat.add(log)
        error = com_error(log)
        for push in self._pushes:
            push.add(log, error)
        self._bodies.add(log)

    def result(self) -> dict:
        if self._last is None:
            return {}
        settled = self._settled
        t_end = float(self._last.t[-1])
        if t_end < self._meta["settle_time"]:  # only the last sample counts
            settled = self._settled_stats(t_end)
            for stat in settled:
                stat.add(self._last)
        cop, fz, pulls = (stat.result() for stat in settled)
        return {**cop, **fz, "pushes": [push.result() for push in self._pushes],
                **self._bodies.result(), **pulls}


def experiment_report(log: RunLog) -> dict:
    """``ExperimentStats`` of a whole log at once."""
    stats = ExperimentStats(log.meta)
    stats.add(log)
    return stats.result()


def plotted_ranges(log: RunLog) -> dict[str, list[float]]:
    """[min, max] of every trace of the Fig. 6 style figure (hyon.measure.plots), in its
    units: CoP and CoM from the support centre [mm], angle changes from the
    first sample [deg], vertical forces [N]; all after ``settle_time``."""
    plot = log.meta["plot"]
    a = plot["axis"]
    origin = log[f"support_center_{a}"]
    traces = {f"{name}_{a} [mm]": 1e3 * (log[f"{name}_{a}"] - origin)
              for name in ("cop", "desired_cop", "com")}
    angles = [f"base_{plot['base_angle']}"] + [f"q.{j}" for j in
                                               plot["torso_joints"] + plot["hip_joints"]]
    for name in angles:
        traces[f"{name} [deg]"] = np.degrees(log[name] - log[name][0])
    for foot in log.feet:
        for which in ("measured", "desired"):
            traces[f"fz_{which}.{foot} [N]"] = log[f"fz_{which}.{foot}"]
    settled = log.t >= min(log.meta["settle_time"], log.t[-1])
    return {k: [float(np.nanmin(v[settled])), float(np.nanmax(v[settled]))]
            for k, v in traces.items()}
