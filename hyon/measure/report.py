"""The run report: what the physics did, from the monitor's measurements,
the allocation's and the stages' status, and the steps the run took (the
report's ``steps`` and the summary's lines)."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from hyon.measure.monitor import MonitorLayout
from hyon.outputs import write_output
from systems.stepping.records import Step


def fall_time(t: np.ndarray, data: np.ndarray, layout: MonitorLayout,
              height_fraction: float, max_tilt: float,
              start: int = 0, z0: float | None = None) -> tuple[float | None, str]:
    """First sample time, from sample ``start`` on, at which the robot counts as
    fallen (CoM below ``height_fraction`` of its first height ``z0``, by default
    that of the first sample here, or base tilted more than ``max_tilt``), and why."""
    if t.size <= start:
        return None, ""
    if z0 is None:
        z0 = data[layout.com.start + 2, 0]
    t, data = t[start:], data[:, start:]
    low = np.nonzero(data[layout.com.start + 2] < height_fraction * z0)[0]
    rpy = data[layout.base_rpy]
    tilt = np.nonzero(np.hypot(rpy[0], rpy[1]) > max_tilt)[0]
    first = [(t[low[0]], "CoM height") if low.size else None,
             (t[tilt[0]], "base tilt") if tilt.size else None]
    first = [f for f in first if f is not None]
    if not first:
        return None, ""
    when, why = min(first)
    return float(when), why


class FallWatch:
    """``fall_time`` of a run fed chunk by chunk (``MeasuredChunk``s of
    hyon.measure.monitor): the first fall, against the CoM height of the first sample."""

    def __init__(self, layout: MonitorLayout, height_fraction: float, max_tilt: float):
        self._layout, self._fraction, self._tilt = layout, height_fraction, max_tilt
        self._z0: float | None = None
        self.when: float | None = None
        self.why = ""

    def add(self, chunk) -> float | None:
        """Checks the chunk's samples (unless a fall came already); returns
        the fall's time, or None."""
        if self.when is None and chunk.t.size:
            if self._z0 is None:
                self._z0 = chunk.monitor[self._layout.com.start + 2, 0]
            self.when, self.why = fall_time(chunk.t, chunk.monitor, self._layout,
                                            self._fraction, self._tilt, z0=self._z0)
        return self.when


class BalanceStats:
    """CoM error and per-foot vertical force tracking, fed a run's log
    (hyon.measure.logs.RunLog) chunk by chunk: the CoM over the whole run, the forces
    from ``settle_time`` on (the last sample alone if the run ends before)."""

    def __init__(self, foot_labels: list[str], settle_time: float,
                 face_labels: list[str] = ()):
        # Face contacts (a hand on a table) are tracked as the feet are, but
        # reported apart: their force is along the face's normal.
        self._faces = list(face_labels)
        self._feet = [f for f in foot_labels if f not in self._faces] + self._faces
        self._settle = settle_time
        self._max_error, self._min_height = -math.inf, math.inf
        self._final_error: float | None = None
        self._forces = self._force_sums(settle_time)
        self._last = None

    def _force_sums(self, from_time: float) -> dict:
        sums = {"from": from_time, "first_t": None, "n": 0}
        for label in self._feet:
            sums[label] = {"sum_sq": 0.0, "max_abs": -math.inf, "max_rel": -math.inf,
                           "sum_measured": 0.0, "sum_desired": 0.0}
        return sums

    def add(self, log) -> None:
        if log.t.size == 0:
            return
        com_error = np.linalg.norm(log.xy("com") - log.xy("support_center"), axis=0)
        self._max_error = max(self._max_error, float(com_error.max()))
        self._final_error = float(com_error[-1])
        self._min_height = min(self._min_height, float(log["com_z"].min()))
        self._last = log.at(-1)
        self._add_forces(self._forces, log)

    def _add_forces(self, sums: dict, log) -> None:
        settled = log.t >= sums["from"]
        if not settled.any():
            return
        if sums["first_t"] is None:
            sums["first_t"] = float(log.t[settled][0])
        sums["n"] += int(np.count_nonzero(settled))
        for label in self._feet:
            measured = log[f"fz_measured.{label}"][settled]
            desired = log[f"fz_desired.{label}"][settled]
            err = measured - desired
            s = sums[label]
            s["sum_sq"] += float(np.sum(err ** 2))
            s["max_abs"] = max(s["max_abs"], float(np.max(np.abs(err))))
            s["max_rel"] = max(s["max_rel"], float(np.max(
                np.abs(err) / np.maximum(np.abs(desired), 1e-9))))
            s["sum_measured"] += float(np.sum(measured))
            s["sum_desired"] += float(np.sum(desired))

    def result(self) -> dict:
        """Empty before the first sample."""
        if self._last is None:
            return {}
        sums = self._forces
        if sums["first_t"] is None:  # the run ended before settle_time
            sums = self._force_sums(float(self._last.t[-1]))
            self._add_forces(sums, self._last)
        n = sums["n"]
        feet = {label: {"rms_error_N": math.sqrt(sums[label]["sum_sq"] / n),
                        "max_abs_error_N": sums[label]["max_abs"],
                        "max_relative_error": sums[label]["max_rel"],
                        "mean_measured_N": sums[label]["sum_measured"] / n,
                        "mean_desired_N": sums[label]["sum_desired"] / n}
                for label in self._feet}
        faces = {label: feet.pop(label) for label in self._faces}
        extra = {"face_normal_force": faces} if faces else {}
        return {
            "max_com_horizontal_error_m": self._max_error,
            "final_com_horizontal_error_m": self._final_error,
            "min_com_height_m": self._min_height,
            "foot_force_z": feet,
            "force_statistics_from_s": sums["first_t"],
            **extra,
        }


class StatusStats:
    """The allocation's and the stages' status logs, fed chunk by chunk:
    ``allocation_report`` and ``fault_report`` of everything fed."""

    def __init__(self, stage_names):
        self._stages = list(stage_names)
        self._kinds = [0, 0, 0]
        self._max_closed_form = self._max_commanded = -math.inf
        self._allocation_samples = 0
        self._faults = [0] * len(self._stages)

    def add(self, chunk) -> None:
        """A ``MeasuredChunk``'s allocation status and fault flags."""
        self.add_allocation(chunk.allocation_status)
        self.add_faults(chunk.faults)

    def add_allocation(self, status: np.ndarray) -> None:
        """Columns of [kind, closed-form max f_z, commanded max f_z]."""
        if status.size == 0:
            return
        kinds = status[0].astype(int)
        for k in range(3):
            self._kinds[k] += int(np.count_nonzero(kinds == k))
        self._max_closed_form = max(self._max_closed_form, float(status[1].max()))
        self._max_commanded = max(self._max_commanded, float(status[2].max()))
        self._allocation_samples += status.shape[1]

    def add_faults(self, fault_data: np.ndarray) -> None:
        """Columns of each stage's non-finite-input flag."""
        if fault_data.size:
            for i in range(len(self._stages)):
                self._faults[i] += int(np.count_nonzero(fault_data[i]))

    def allocation(self) -> dict:
        """How often each allocation rule produced the result, and the smallest
        vertical ground reaction the paper's closed form asked of any point
        (negative: the point would have to pull on the ground)."""
        some = self._allocation_samples > 0
        return {
            "closed_form_samples": self._kinds[0],
            "constrained_samples": self._kinds[1],
            "clamped_cop_samples": self._kinds[2],
            "min_closed_form_ground_reaction_N": -self._max_closed_form if some else None,
            "min_commanded_ground_reaction_N": -self._max_commanded if some else None,
        }

    def faults(self) -> dict:
        """Samples at which each stage was fed a non-finite input."""
        return {"stage_fault_samples": dict(zip(self._stages, self._faults, strict=True))}

    def result(self) -> dict:
        """The report's ``allocation`` and ``faults`` sections."""
        return {"allocation": self.allocation(), "faults": self.faults()}


def allocation_report(status: np.ndarray) -> dict:
    """``StatusStats.allocation`` of a whole allocation log."""
    stats = StatusStats([])
    stats.add_allocation(status)
    return stats.allocation()


def fault_report(fault_data: np.ndarray, stage_names) -> dict:
    """``StatusStats.faults`` of a whole fault log."""
    stats = StatusStats(stage_names)
    stats.add_faults(fault_data)
    return stats.faults()


def stepping_report(controller, root_context) -> dict:
    """The report's ``steps``: each step taken (trigger time, foot, planned
    landing point and reach, touch-down, the landed foot's tilt and slide
    from the controller's kinematics); nothing when stepping is off."""
    if not controller.HasSubsystemNamed("stepping"):
        return {}
    stage = controller.GetSubsystemByName("stepping")
    context = stage.GetMyContextFromRoot(root_context)
    return steps_section(stage.get_steps_output_port().Eval(context),
                         stage.get_steps_refused_output_port().Eval(context),
                         controller.contact_labels)


def steps_section(steps: Sequence[Step], refused: Sequence[float],
                  labels: Sequence[str]) -> dict:
    """The report's ``steps`` of the step stage's record: its ``steps`` and
    the times a step was ``refused``; ``labels`` name the contact sets."""
    return {"steps_refused_s": list(refused), "steps": [{
        "time_s": s.time, "foot": labels[s.foot], "landing_xy_m": list(s.landing),
        "reach_m": s.reach, "capturable": s.capturable, "touchdown_time_s": s.touchdown_time,
        "landed_xy_m": None if s.landed is None else list(s.landed),
        "tilt_deg": s.tilt_deg, "slide_m": s.slide} for s in steps]}


def steps_lines(report: dict) -> list[str]:
    """The run summary's lines for the steps taken and those refused."""
    lines = []
    for i, s in enumerate(report.get("steps", []), 1):
        x, y = s["landing_xy_m"]
        td = ("no touch-down" if s["touchdown_time_s"] is None
              else f"touch-down {s['touchdown_time_s']:.3f} s")
        lines.append(f"step {i}: {s['time_s']:.3f} s, {s['foot']} to ({x:.3f}, {y:.3f}) m, "
                     f"reach {s['reach_m']:.3f} m, {td}"
                     + ("" if s["capturable"] else
                        "; the capture point is not capturable within reach"))
    for t in report.get("steps_refused_s", []):
        lines.append(f"at {t:.3f} s the capture point left the support with the "
                     "episode's steps spent (controller.stepping.max_steps): no step")
    return lines


FALL_REASONS = {"CoM height": "CoM too low", "base tilt": "base tilted too far"}


def outcome_line(report: dict) -> str:
    """The run's outcome for people: ``stood: 10.00 s, no fall`` or
    ``fell at 0.713 s (CoM too low)``."""
    if not report["fell"]:
        return f"stood: {report['sim_time_s']:.2f} s, no fall"
    why = FALL_REASONS.get(report["fall_reason"], report["fall_reason"])
    if report.get("error"):
        why += f": {report['error']}"
    return f"fell at {report['fall_time_s']:.3f} s ({why})"


def write_json(path: str | Path, report: dict, indent: int = 2, option: str = "") -> None:
    """Writes atomically: an existing file is replaced only by a complete one
    (``-``: standard output; hyon.outputs)."""
    write_atomically(path, json.dumps(finite_or_none(report), indent=indent) + "\n", option)


def write_atomically(path: str | Path, text: str, option: str = "") -> None:
    """Replaces ``path`` (through a symbolic link) only once the new text is
    completely written; raises OutputError naming ``option``."""
    write_output(path, text, option)


def finite_or_none(x):
    """The value with every non-finite float as None (JSON has no NaN)."""
    if isinstance(x, dict):
        return {k: finite_or_none(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [finite_or_none(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x
