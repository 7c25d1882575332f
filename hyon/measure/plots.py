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

from hyon.measure.logs import RunLog  # noqa: E402
from hyon.outputs import write_output  # noqa: E402

PANEL_TITLES = ("CoP and CoM", "base and torso", "joints", "vertical ground reaction")


def _mark_pushes(ax, log: RunLog) -> None:
    for push in log.pushes:
        if push["start"] <= log.t[-1]:
            ax.axvspan(push["start"], push["start"] + push["duration"], color="0.8", lw=0,
                       zorder=0)


STEP_COLOR = "tab:orange"


def _mark_steps(ax, steps: list[dict], t_end: float, label: bool) -> None:
    """Each step's swing (trigger to touch-down, or to the end when the foot
    never landed) shaded, touch-down a line; on the top panel, the foot."""
    for i, s in enumerate(steps):
        if s["time_s"] > t_end:
            continue
        down = s["touchdown_time_s"]
        ax.axvspan(s["time_s"], t_end if down is None else down, color=STEP_COLOR, alpha=0.15,
                   lw=0, label="swing" if label and i == 0 else None)
        if down is not None:
            ax.axvline(down, color=STEP_COLOR, lw=0.8, ls="-.",
                       label="touch-down" if label and i == 0 else None)
        if label:
            ax.annotate(f"step {i + 1}: {s['foot']}", xy=(s["time_s"], 0.0),
                        xycoords=("data", "axes fraction"), xytext=(2, 2),
                        textcoords="offset points", fontsize=7, color=STEP_COLOR)


def _label_pushes(ax, log: RunLog) -> None:
    """A marker at each push's start on the panel's top edge and, above the
    edge beside it (clear of the marker and the traces), the pushed body and
    the force; raised over the panel's title where it would meet it."""
    t0, t1 = log.t[0], log.t[-1]
    for push in log.pushes:
        if push["start"] > t1:
            continue
        at = (push["start"], 1.0)
        ax.plot(*at, marker="v", color="k", ms=5, clip_on=False, zorder=5,
                transform=ax.get_xaxis_transform())
        near_title = (push["start"] - t0) < 0.15 * max(t1 - t0, 1e-9)
        ax.annotate(f"{push['body']} {np.linalg.norm(push['force']):.0f} N", xy=at,
                    xycoords=("data", "axes fraction"), xytext=(5, 13 if near_title else 2),
                    textcoords="offset points", ha="left", va="bottom", fontsize=7)


def _coincides(y: np.ndarray, other: np.ndarray, scale: float) -> bool:
    """Whether two traces would be drawn as one line: they differ nowhere by
    more than 1 % of the panel's range."""
    both = np.isfinite(y) & np.isfinite(other)
    return bool(both.any()) and float(np.max(np.abs(y[both] - other[both]))) <= 0.01 * scale


def _plot_traces(ax, t: np.ndarray, traces: list[tuple[str, np.ndarray]],
                 drawn: list[tuple[str, np.ndarray]] = ()) -> None:
    """Draws labelled traces (after the ``drawn`` ones, already plotted); a
    trace lying on top of an earlier one is dashed over it and says so in
    the legend, so both stay visible."""
    everything = [y for _, y in (*drawn, *traces)]
    finite = np.concatenate(everything) if everything else np.zeros(0)
    finite = finite[np.isfinite(finite)]
    scale = float(np.ptp(finite)) if finite.size else 0.0
    earlier = list(drawn)
    dashed = 0
    for label, y in traces:
        under = next((name for name, other in earlier if _coincides(y, other, scale)), None)
        if under is None:
            ax.plot(t, y, label=label)
        else:  # each further one's dashes shifted, to fall in the gaps of the last
            ax.plot(t, y, ls=(3.5 * dashed, (4, 3)), lw=1.8,
                    label=f"{label}\n(dashed: on {under})")
            dashed += 1
        earlier.append((label, y))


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


def _has_moment(log: RunLog) -> bool:
    """The log has the CMP and a desired moment that is not zero throughout."""
    names = [f"desired_moment_{k}" for k in "xyz"]
    return all(n in log.columns for n in ["cmp_x", "cmp_y", *names]) and \
        any(bool(np.any(log[n] != 0.0)) for n in names)


def fig6(log: RunLog, title: str = "", steps: list[dict] | tuple = ()):
    """The figure (matplotlib Figure) with the four panels; ``steps`` (the
    report's) shade each step's swing and mark its touch-down."""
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
    if _has_moment(log):  # else the CMP is the desired CoP
        cop["cmp"] = 1e3 * (log[f"cmp_{a}"] - origin)
        ax.plot(t, cop["cmp"], color="tab:cyan", lw=0.8, ls=":", label=f"{a}_CMP (desired)")
    _fit_y(ax, [v[settled] for v in cop.values()])
    _label_pushes(ax, log)
    ax.set_ylabel(f"{a} from support centre [mm]")

    ax = axes[1]
    base = (f"base {plot['base_angle']}", _deg(log[f"base_{plot['base_angle']}"]))
    ax.plot(t, base[1], color="tab:purple", label=base[0])
    _plot_traces(ax, t, [(name, _deg(log[f"q.{name}"])) for name in plot["torso_joints"]],
                 drawn=[base])
    ax.set_ylabel("angle change [deg]")

    ax = axes[2]
    _plot_traces(ax, t, [(name, _deg(log[f"q.{name}"])) for name in plot["hip_joints"]])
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

    for k, (ax, name) in enumerate(zip(axes, PANEL_TITLES, strict=True)):
        _mark_pushes(ax, log)
        _mark_steps(ax, list(steps), float(t[-1]), label=k == 0)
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
        force = ", ".join(f"{f:g}" for f in p["force"])
        return (f"push on {p['body']} ({force}) N from {p['start']:g} s "
                f"to {p['start'] + p['duration']:g} s")
    pushes_text = "; ".join(push(p) for p in pushes) if pushes else "no push"
    return f"{name}, {duration:g} s: {pushes_text}"


def write_plot(path: str | Path, log: RunLog, title: str = "", option: str = "--plot",
               steps: list[dict] | tuple = ()) -> None:
    """Writes the figure atomically in the format ``path``'s suffix names."""
    fig = fig6(log, title, steps)
    fmt = Path(path).suffix.lower().lstrip(".")
    try:
        write_output(path, lambda f: fig.savefig(f, format=fmt, dpi=110), option)
    finally:
        plt.close(fig)
