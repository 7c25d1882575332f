"""The run report: what the physics did, from the monitor's measurements."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from hyon.monitor import MonitorLayout
from hyon.outputs import write_output


def fall_time(t: np.ndarray, data: np.ndarray, layout: MonitorLayout,
              height_fraction: float, max_tilt: float,
              start: int = 0) -> tuple[float | None, str]:
    """First sample time, from sample ``start`` on, at which the robot counts as
    fallen (CoM below ``height_fraction`` of its first height, or base tilted
    more than ``max_tilt``), and why."""
    if t.size <= start:
        return None, ""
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


def balance_report(t: np.ndarray, data: np.ndarray, layout: MonitorLayout,
                   foot_labels: list[str], settle_time: float) -> dict:
    """CoM error and per-foot vertical force tracking from the logged signals."""
    com_error = np.linalg.norm(data[layout.com][:2] - data[layout.support_center], axis=0)
    settled = t >= min(settle_time, t[-1])
    feet = {}
    for i, label in enumerate(foot_labels):
        measured = data[layout.measured_fz.start + i, settled]
        desired = data[layout.desired_fz.start + i, settled]
        err = measured - desired
        feet[label] = {
            "rms_error_N": float(np.sqrt(np.mean(err ** 2))),
            "max_abs_error_N": float(np.max(np.abs(err))),
            "max_relative_error": float(np.max(np.abs(err) / np.maximum(np.abs(desired),
                                                                          1e-9))),
            "mean_measured_N": float(np.mean(measured)),
            "mean_desired_N": float(np.mean(desired)),
        }
    return {
        "max_com_horizontal_error_m": float(com_error.max()),
        "final_com_horizontal_error_m": float(com_error[-1]),
        "min_com_height_m": float(data[layout.com.start + 2].min()),
        "foot_force_z": feet,
        "force_statistics_from_s": float(t[settled][0]),
    }


def fault_report(fault_data: np.ndarray, stage_names) -> dict:
    """Samples at which each stage was fed a non-finite input."""
    if fault_data.size == 0:
        return {"stage_fault_samples": {name: 0 for name in stage_names}}
    return {"stage_fault_samples": {name: int(np.count_nonzero(fault_data[i]))
                                    for i, name in enumerate(stage_names)}}


def allocation_report(status: np.ndarray) -> dict:
    """How often each allocation rule produced the result, and the smallest
    vertical ground reaction the paper's closed form asked of any point
    (negative: the point would have to pull on the ground)."""
    kinds = status[0].astype(int) if status.size else np.zeros(0, int)
    return {
        "closed_form_samples": int(np.count_nonzero(kinds == 0)),
        "constrained_samples": int(np.count_nonzero(kinds == 1)),
        "clamped_cop_samples": int(np.count_nonzero(kinds == 2)),
        "min_closed_form_ground_reaction_N": float(-status[1].max()) if status.size else None,
        "min_commanded_ground_reaction_N": float(-status[2].max()) if status.size else None,
    }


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
