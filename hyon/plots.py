"""The paper's Fig. 6, from a run's log: four panels over time.

1. actual CoP, desired CoP and CoM along the scenario's ``plot.axis``
   (relative to the support centre, the balancer's goal), pushes marked
   (shaded while they act, an arrow with the body's name at the start);
2. the base angle ``plot.base_angle`` and the ``plot.torso_joints``;
3. the ``plot.hip_joints`` (the paper: hip ab/adduction);
4. each contact body's measured vertical force and its desired value.

Joint angles are drawn as changes from their first sample (the initial
posture), in degrees.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hyon.logs import RunLog  # noqa: E402
from hyon.outputs import write_output  # noqa: E402

PANEL_TITLES = ("CoP and CoM", "base and torso", "joints", "vertical ground reaction")


def _mark_pushes(ax, log: RunLog) -> None:
    for push in log.pushes:
        if push["start"] <= log.t[-1]:
            ax.axvspan(push["start"], push["start"] + push["duration"], color="0.8", lw=0,
                       zorder=0)


def _deg(x: np.ndarray) -> np.ndarray:
    return np.degrees(x - x[0])


def _fit_y(ax, traces: list[np.ndarray]) -> None:
    """Y limits from the traces (impacts at the first instant left out)."""
    values = np.concatenate(traces) if traces else np.zeros(0)
    values = values[np.isfinite(values)]
    if values.size:
        lo, hi = values.min(), values.max()
        pad = 0.05 * max(hi - lo, 1.0)
        ax.set_ylim(lo - pad, hi + pad)


def fig6(log: RunLog, title: str = ""):
    """The figure (matplotlib Figure) with the four panels."""
    plot = log.meta["plot"]
    a = plot["axis"]
    fig, axes = plt.subplots(4, 1, sharex=True, figsize=(10.0, 9.0), constrained_layout=True)
    t = log.t
    origin = log[f"support_center_{a}"]
    settled = t >= min(log.meta.get("settle_time", 0.0), t[-1])

    ax = axes[0]
    cop = {name: 1e3 * (log[f"{name}_{a}"] - origin) for name in ("cop", "desired_cop", "com")}
    ax.plot(t, cop["cop"], color="tab:blue", lw=0.8, label=f"{a}_P (actual, contact results)")
    ax.plot(t, cop["desired_cop"], color="tab:orange", lw=0.8, ls="--", label=f"{a}_P,des")
    ax.plot(t, cop["com"], color="k", lw=1.2, label=f"{a}_C (CoM)")
    _fit_y(ax, [v[settled] for v in cop.values()])
    for push in log.pushes:
        if push["start"] <= t[-1]:
            ax.annotate(push["body"], xy=(push["start"], 1.0), xycoords=("data", "axes fraction"),
                        xytext=(0, -2), textcoords="offset points", ha="center", va="top",
                        fontsize=7, arrowprops={"arrowstyle": "-|>", "lw": 0.8})
    ax.set_ylabel(f"{a} from support centre [mm]")

    ax = axes[1]
    ax.plot(t, _deg(log[f"base_{plot['base_angle']}"]), color="tab:purple",
            label=f"base {plot['base_angle']}")
    for name in plot["torso_joints"]:
        ax.plot(t, _deg(log[f"q.{name}"]), label=name)
    ax.set_ylabel("angle change [deg]")

    ax = axes[2]
    for name in plot["hip_joints"]:
        ax.plot(t, _deg(log[f"q.{name}"]), label=name)
    ax.set_ylabel("angle change [deg]")

    ax = axes[3]
    for k, foot in enumerate(log.feet):
        color = f"C{k}"
        ax.plot(t, log[f"fz_measured.{foot}"], color=color, lw=0.8, label=f"{foot} measured")
        ax.plot(t, log[f"fz_desired.{foot}"], color=color, lw=1.2, ls="--",
                label=f"{foot} desired")
    ax.set_ylabel("F_z [N]")
    ax.set_xlabel("time [s]")
    _fit_y(ax, [log[f"fz_{w}.{f}"][settled] for f in log.feet for w in ("measured", "desired")])

    for ax, name in zip(axes, PANEL_TITLES, strict=True):
        _mark_pushes(ax, log)
        ax.set_title(name, fontsize=9, loc="left")
        ax.grid(True, lw=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    axes[-1].set_xlim(t[0], t[-1])
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def run_title(name: str, duration: float, pushes: list[dict]) -> str:
    """What was run: the scenario, its duration and its pushes (as in the
    log's ``meta``)."""
    def push(p: dict) -> str:
        return (f"{p['body']} {np.linalg.norm(p['force']):.0f} N at {p['start']:g} s "
                f"for {p['duration']:g} s")
    pushes_text = "; ".join(push(p) for p in pushes) if pushes else "no push"
    return f"{name}: {duration:g} s, {pushes_text}"


def write_plot(path: str | Path, log: RunLog, title: str = "", option: str = "--plot") -> None:
    """Writes the figure atomically in the format ``path``'s suffix names."""
    fig = fig6(log, title)
    fmt = Path(path).suffix.lower().lstrip(".")
    try:
        write_output(path, lambda f: fig.savefig(f, format=fmt, dpi=110), option)
    finally:
        plt.close(fig)
