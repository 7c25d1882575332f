"""The report's experiment figures, from a run's log (hyon.logs.RunLog).

- CoP tracking: desired CoP against the actual CoP from contact results;
- each push: the CoM's peak deviation from where it was when the push began,
  the settling time after the push ends, and the pushed point's displacement;
- each contact body: its final tilt and what its preset points rest on
  (uneven ground, appendix C);
- the allocation's pull requests: samples where a preset point is asked to pull.
"""

from __future__ import annotations

import math

import numpy as np

from hyon.logs import RunLog

GRAVITY = 9.81


def cop_tracking(log: RunLog, from_time: float) -> dict:
    """RMS and peak of |desired CoP - actual CoP| (horizontal) [m] after ``from_time``."""
    err = np.linalg.norm(log.xy("desired_cop") - log.xy("cop"), axis=0)
    keep = (log.t >= min(from_time, log.t[-1])) & np.isfinite(err)
    if not keep.any():
        return {"cop_tracking_rms_error_m": None, "cop_tracking_max_error_m": None}
    return {"cop_tracking_rms_error_m": float(np.sqrt(np.mean(err[keep] ** 2))),
            "cop_tracking_max_error_m": float(err[keep].max())}


def com_error(log: RunLog) -> np.ndarray:
    """Horizontal distance of the CoM from the support centre [m]."""
    return np.linalg.norm(log.xy("com") - log.xy("support_center"), axis=0)


def settling_time(t: np.ndarray, error: np.ndarray, after: float,
                  tolerance: float) -> float | None:
    """Seconds after ``after`` until ``error`` stays below ``tolerance`` to the
    end of ``t``; None if it is above it at the last sample."""
    late = t >= after
    if not late.any() or error[late][-1] > tolerance:
        return None
    above = np.nonzero(late & (error > tolerance))[0]
    if above.size == 0:
        return 0.0
    return float(t[min(above[-1] + 1, t.size - 1)] - after)


def push_metrics(log: RunLog, tolerance: float) -> list[dict]:
    """One entry per push, over the window from its start to the next push's
    start (or the end of the run)."""
    pushes = log.pushes
    starts = sorted(p["start"] for p in pushes)
    error = com_error(log)
    com = np.vstack([log["com_x"], log["com_y"], log["com_z"]])
    out = []
    for i, push in enumerate(pushes):
        start, end = push["start"], push["start"] + push["duration"]
        later = [s for s in starts if s > start]
        window_end = later[0] if later else log.t[-1]
        win = (log.t >= start) & (log.t <= window_end)
        entry = {"body": push["body"], "start_s": start, "end_s": end,
                 "force_N": push["force"], "impulse_Ns": float(
                     np.linalg.norm(push["force"]) * push["duration"])}
        if not win.any() or log.t[-1] < start:
            entry["applied"] = False
            out.append(entry)
            continue
        k0 = int(np.nonzero(win)[0][0])
        idx = np.nonzero(win)[0]
        d_com = np.linalg.norm(com[:2, idx] - com[:2, k0:k0 + 1], axis=0)
        p = log.push_point(i)
        d_point = np.linalg.norm(p[:, idx] - p[:, k0:k0 + 1], axis=0)
        during = log.t[idx] <= end
        entry.update({
            "applied": True,
            "peak_com_deviation_m": float(d_com.max()),
            "peak_com_error_m": float(error[idx].max()),
            "com_height_range_m": float(np.ptp(com[2, idx])),
            "settling_time_s": (settling_time(log.t[idx], error[idx], end, tolerance)
                                if log.t[idx][-1] >= end else None),
            "peak_displacement_m": float(d_point.max()),
            "displacement_at_push_end_m": float(d_point[during][-1]),
            "final_displacement_m": float(d_point[-1]),
        })
        out.append(entry)
    return out


def support_height(log: RunLog, x: float, y: float) -> float:
    """Top of the ground (z = 0) or of the highest step under (x, y) [m]."""
    top = 0.0
    for step in log.meta.get("ground_steps", []):
        (cx, cy, cz), (lx, ly, lz) = step["center"], step["size"]
        if abs(x - cx) <= lx / 2 and abs(y - cy) <= ly / 2:
            top = max(top, cz + lz / 2)
    return top


def contact_body_metrics(log: RunLog, rest_gap: float = 0.005,
                         flat_tilt: float = math.radians(3.0)) -> dict:
    """Per contact body at the end of the run: its tilt [deg]; how far it has
    moved horizontally since the start (slipped or stepped) [m]; for each preset
    point the height of the surface it rests on (None: hanging more than
    ``rest_gap`` above it); and ``flat_on_height_m``, the height of the one
    surface at least three of its points rest on with the body tilted less
    than ``flat_tilt`` (None if there is no such surface)."""
    r = log.meta.get("contact_sphere_radius", 0.0)
    out = {}
    for foot in log.feet:
        tilt = log[f"tilt.{foot}"]
        names = [p for p in log.meta["points"] if p.split(".", 1)[0] == foot]
        gaps, rests = {}, {}
        xy = np.array([[log[f"point_{a}.{p}"] for a in "xy"] for p in names]).mean(axis=0)
        for p in names:
            x, y, z = (float(log[f"point_{a}.{p}"][-1]) for a in "xyz")
            top = support_height(log, x, y)
            label = p.split(".", 1)[1]
            gaps[label] = z - r - top
            rests[label] = top if gaps[label] < rest_gap else None
        heights = [h for h in rests.values() if h is not None]
        levels = {round(h, 6) for h in heights}
        flat_on = None
        if (len(levels) == 1 and len(heights) >= 3 and tilt[-1] < flat_tilt):
            flat_on = heights[0]
        out[foot] = {
            "final_tilt_deg": math.degrees(float(tilt[-1])),
            "max_tilt_deg": math.degrees(float(tilt.max())),
            "final_horizontal_displacement_m": float(np.linalg.norm(xy[:, -1] - xy[:, 0])),
            "final_point_gaps_m": gaps,
            "final_point_support_heights_m": rests,
            "flat_on_height_m": flat_on,
        }
    return out


def pull_requests(log: RunLog, from_time: float) -> dict:
    """How often, and how hard, the allocation asks a preset point to pull."""
    fz = np.vstack([log[f"point_fz_desired.{p}"] for p in log.meta["points"]])
    keep = log.t >= min(from_time, log.t[-1])
    worst = fz[:, keep].min(axis=0)
    return {"pull_sample_fraction": float(np.mean(worst < 0.0)),
            "max_pull_N": float(max(0.0, -worst.min()))}


def plotted_ranges(log: RunLog) -> dict[str, list[float]]:
    """[min, max] of every trace of the Fig. 6 style figure (hyon.plots), in its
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


def experiment_report(log: RunLog) -> dict:
    """The report's experiment section (added beside ``balance_report``)."""
    if log.t.size == 0:
        return {}
    settle = log.meta["settle_time"]
    weight = log.meta["mass_kg"] * GRAVITY
    fz_rms = {}
    for foot in log.feet:
        keep = log.t >= min(settle, log.t[-1])
        err = log[f"fz_measured.{foot}"][keep] - log[f"fz_desired.{foot}"][keep]
        fz_rms[foot] = float(np.sqrt(np.mean(err ** 2)) / weight)
    report = cop_tracking(log, settle)
    report["foot_force_rms_error_of_weight"] = fz_rms
    report["pushes"] = push_metrics(log, log.meta["settle_tolerance"])
    report["contact_bodies"] = contact_body_metrics(log)
    report["commanded_pulls"] = pull_requests(log, settle)
    return report
