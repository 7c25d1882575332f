"""The push-recovery map: the largest recovered push impulse per direction,
against the linear inverted pendulum's capture-point bound.

For a push that gives the CoM a horizontal velocity v in direction u, the
linear inverted pendulum (CoM height z, omega = sqrt(g / z)) can still be
stopped with the CoP on the support polygon's edge if its capture point
``x + v / omega`` stays inside the polygon, i.e. if ``v <= omega d(u)``,
where d(u) is the distance from the CoM's ground projection to the polygon's
edge along u. The impulse bound is therefore ``m omega d(u)`` [N s]. The
polygon is the convex hull of the preset contact points in the robot's
initial standing posture.

Axes besides the direction's are variants (e.g. a strategy off and on): each
variant's rows have its own model's bound, the figure a curve per variant
(over the first variant's bound), and a table gives each variant's change
against the first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hyon.measure.report import write_json
from hyon.outputs import check_output, plot_formats, write_output
from hyon.scenario.errors import ScenarioError
from hyon.scenario.schema import Scenario
from hyon.sweep.cli import (
    add_sweep_arguments,
    plan_text,
    prepare,
    run_sweep_for,
    summary_text,
    sweep_inputs,
)
from hyon.sweep.models import check_models
from hyon.sweep.spec import describe
from hyon.sweep.validation import read_task
from systems.contacts.region_clamp import RegionCopClamp
from systems.support_polygon import contains, convex_hull, ray_exit_fraction

DIRECTION_AXIS = "direction_deg"


@dataclass
class StandingGeometry:
    """The initial standing posture as the capture-point bound sees it."""

    mass: float  # [kg]
    gravity: float  # [m/s^2]
    com: np.ndarray  # p_WCm (3,)
    height: float  # CoM height above the mean contact-point height [m]
    hull: list[tuple[float, float]]  # support polygon, counter-clockwise

    @property
    def omega(self) -> float:
        return math.sqrt(self.gravity / self.height)

    def edge_distance(self, direction_deg: float) -> float:
        """Distance [m] from the CoM's ground projection to the polygon's edge."""
        if len(self.hull) < 3 or not contains(self.hull, self.com[:2]):
            return 0.0
        a = math.radians(direction_deg)
        reach = 2.0 * max(math.dist(p, self.com[:2]) for p in self.hull)
        u = (reach * math.cos(a), reach * math.sin(a))
        return reach * ray_exit_fraction(self.hull, self.com[:2], u)

    def bound(self, direction_deg: float) -> float:
        """Capture-point impulse bound m omega d [N s]."""
        return self.mass * self.omega * self.edge_distance(direction_deg)


def standing_geometry(scenario: Scenario, base_dir: Path, where: str) -> StandingGeometry:
    """Builds the assembly and reads its standing geometry (``geometry_of``)."""
    from hyon.sim.build import make_assembly

    return geometry_of(make_assembly(scenario, base_dir, where), where)


def geometry_of(assembly, where: str) -> StandingGeometry:
    """A built assembly's ``kinematics`` stage outputs in the default (initial
    standing) context. The height is the ground feet's (a contact on a scene
    face, a hand on a wall, is left out of it as the balancer leaves it out);
    the polygon is the one the CoP clamp holds the CoP in: with a face
    contact active and carrying load, the active contacts' static support
    region (systems.contacts.region_clamp), else the ground feet's hull (all
    contacts where none is a foot)."""
    context = assembly.diagram.CreateDefaultContext()
    kinematics = assembly.stage("kinematics")
    k_context = kinematics.GetMyContextFromRoot(context)
    com = np.array(kinematics.get_com_position_output_port().Eval(k_context))
    p_WS = np.array(kinematics.get_contact_positions_output_port().Eval(k_context))
    p_WS = p_WS.reshape(-1, 3)
    robot = assembly.robot
    if any(robot.on_face) and not all(robot.on_face):
        feet = np.repeat([not f for f in robot.on_face],
                         [len(np.reshape(c.p_BS, (-1, 3))) for c in robot.contact_sets])
        p_WS = p_WS[feet]
    gravity = float(np.linalg.norm(assembly.controller_plant.gravity_field().gravity_vector()))
    height = float(com[2] - p_WS[:, 2].mean())
    if not height > 0.0:
        raise ScenarioError(f"{where}: the CoM is not above the contact points "
                            f"(height {height:.3f} m): no capture-point bound")
    hull = convex_hull(p_WS[:, :2].tolist())
    clamp = assembly.stage("cop_clamp")
    if isinstance(clamp, RegionCopClamp):  # the region, or the feet's where no face loads
        hull = [tuple(p[:2]) for p in clamp.current_polygon(clamp.GetMyContextFromRoot(context))]
    return StandingGeometry(assembly.mass, gravity, com, height, hull)


@dataclass
class MapRow:
    direction_deg: float
    edge_distance_m: float
    bound_Ns: float
    largest_recovered_Ns: float | None
    smallest_fallen_Ns: float | None
    steps_at_largest: int | None = None  # steps taken there (stepping on), else None
    variant: str = ""  # the other axes' values ("" with the direction axis alone)

    @property
    def ratio(self) -> float | None:
        if self.largest_recovered_Ns is None or self.bound_Ns <= 0.0:
            return None
        return self.largest_recovered_Ns / self.bound_Ns


def map_rows(geometry: StandingGeometry | dict[str, StandingGeometry], searches: list[dict],
             axis: str = DIRECTION_AXIS, variant_axes: tuple[str, ...] = ()) -> list[MapRow]:
    """The map's rows from a search table; ``geometry`` by variant label
    (``variant_label``) when there are ``variant_axes``."""
    rows = []
    for s in searches:
        d = float(s[axis])
        label = variant_label({k: s[k] for k in variant_axes})
        g = geometry[label] if isinstance(geometry, dict) else geometry
        rows.append(MapRow(d, g.edge_distance(d), g.bound(d),
                           s["largest_recovered"], s["smallest_fallen"],
                           s.get("steps_at_largest"), label))
    order = {label: i for i, label in enumerate(variants(rows))}
    return sorted(rows, key=lambda r: (order[r.variant], r.direction_deg % 360.0))


def variant_label(values: dict) -> str:
    """The variant's axes and values ("" with the direction axis alone)."""
    return describe(values) if values else ""


def variants(rows: list[MapRow]) -> list[str]:
    """The rows' variant labels, in the sweep's order."""
    return list(dict.fromkeys(r.variant for r in rows))


def markdown_table(rows: list[MapRow], geometry: StandingGeometry) -> str:
    """One table per variant, and with several a table of each one's largest
    recovered impulse and its change against the first's."""
    labels = variants(rows)
    lines = [
        f"m = {geometry.mass:.1f} kg, CoM height z = {geometry.height:.3f} m, "
        f"omega = sqrt(g / z) = {geometry.omega:.3f} 1/s",
    ]
    for label in labels:
        lines += ["", f"variant {label}:"] if len(labels) > 1 else [""]
        lines += _variant_table([r for r in rows if r.variant == label])
    if len(labels) > 1:
        lines += ["", _comparison_table(rows, labels)]
    return "\n".join(lines)


def _variant_table(rows: list[MapRow]) -> list[str]:
    lines = [
        "| direction | d to the edge [m] | bound m omega d [N s] | largest recovered [N s] "
        "| fell at [N s] | ratio |",
        "| ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    stepping = any(r.steps_at_largest is not None for r in rows)
    if stepping:  # the steps taken at the largest recovered impulse
        lines[0] += " steps there |"
        lines[1] += " ---: |"
    for r in rows:
        lines.append(
            f"| {r.direction_deg:g} deg | {r.edge_distance_m:.3f} | {r.bound_Ns:.1f} | "
            f"{_num(r.largest_recovered_Ns)} | {_num(r.smallest_fallen_Ns)} | "
            f"{'-' if r.ratio is None else f'{r.ratio:.2f}'} |"
            + (f" {'-' if r.steps_at_largest is None else r.steps_at_largest} |"
               if stepping else ""))
    return lines


def _comparison_table(rows: list[MapRow], labels: list[str]) -> str:
    """Largest recovered impulse per direction and variant, and each later
    variant's change against the first, in per cent."""
    by = {(r.variant, r.direction_deg): r.largest_recovered_Ns for r in rows}
    first, rest = labels[0], labels[1:]
    lines = ["| direction | " + " | ".join(f"{v} [N s]" for v in labels) + " | "
             + " | ".join(f"{v}: change" for v in rest) + " |",
             "| ---: |" + " ---: |" * (len(labels) + len(rest))]
    for d in dict.fromkeys(r.direction_deg for r in rows if r.variant == first):
        base = by.get((first, d))
        cells = [_num(by.get((v, d))) for v in labels]
        for v in rest:
            x = by.get((v, d))
            cells.append("-" if x is None or not base else f"{100.0 * (x / base - 1.0):+.1f} %")
        lines.append(f"| {d:g} deg | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _num(x: float | None) -> str:
    return "-" if x is None else f"{x:.1f}"


def plot_map(path: Path, rows: list[MapRow], geometry: StandingGeometry,
             title: str = "Push-recovery map") -> None:
    """Polar figure (top view, forward up, left to the left): the bound for
    every direction, 80 % of it, and the measured largest recovered impulse."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(6.4, 6.4), dpi=110)
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_zero_location("N")  # +x (forward) up; +y (left) to the left
    degrees = np.linspace(0.0, 360.0, 721)
    bound = np.array([geometry.bound(d) for d in degrees])
    theta = np.radians(degrees)
    ax.plot(theta, bound, color="0.2", lw=1.5, label="capture-point bound m omega d")
    ax.plot(theta, 0.8 * bound, color="0.5", lw=1.0, ls="--", label="80 % of the bound")
    labels = variants(rows)
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown"]
    for i, label in enumerate(labels):
        color = colors[i % len(colors)]
        name = f" ({label})" if len(labels) > 1 else ""
        done = [r for r in rows if r.variant == label and r.largest_recovered_Ns is not None]
        if done:
            t = np.radians([r.direction_deg for r in done] + [done[0].direction_deg])
            v = [r.largest_recovered_Ns for r in done] + [done[0].largest_recovered_Ns]
            ax.plot(t, v, color=color, marker="o", lw=1.5, label=f"largest recovered{name}")
        fallen = [r for r in rows if r.variant == label and r.smallest_fallen_Ns is not None]
        if fallen:
            ax.plot(np.radians([r.direction_deg for r in fallen]),
                    [r.smallest_fallen_Ns for r in fallen], ls="none", marker="x",
                    color="tab:red" if len(labels) == 1 else color,
                    label=f"smallest fallen{name}")
    ax.set_xticks(np.radians(np.arange(0, 360, 45)))
    ax.set_xticklabels(["forward +x", "45", "left +y", "135", "back", "225", "right",
                        "315"])
    ax.set_rlabel_position(202.5)
    ax.set_title(f"{title}\n[N s], pelvis push for 0.1 s", fontsize=10)
    # Variant labels (a list of contacts, say) are long: one column, and the
    # figure grown to hold the legend rather than cut it.
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=1 if len(labels) > 1
              else 2, fontsize=8, frameon=False)
    fig.tight_layout()
    fmt = Path(path).suffix.lower().lstrip(".") or "png"
    try:
        write_output(path, lambda f: fig.savefig(f, format=fmt, bbox_inches="tight"), "--png")
    finally:
        plt.close(fig)


def cmd_recovery_map(args) -> int:

    extra = ("recovery_map.json",) + (() if args.png is not None else ("recovery_map.png",))
    sweep, out = prepare(args, extra)
    axis = args.direction_axis
    if sweep.spec.search is None:
        raise ScenarioError(f"{sweep.path}: key 'search' is required for a recovery map")
    if axis not in sweep.axis_names:
        raise ScenarioError(f"{sweep.path}: key 'axes': a recovery map needs the direction "
                            f"axis {axis!r} (--direction-axis, degrees); got "
                            f"{sweep.axis_names}")
    index = sweep.axis_names.index(axis)
    if not all(isinstance(v, float | int) for v in sweep.axis_values[index]):
        raise ScenarioError(f"{sweep.path}: key 'axes[{index}].values': directions must be "
                            "numbers [deg]")
    variant_axes = tuple(n for n in sweep.axis_names if n != axis)
    png = Path(args.png) if args.png is not None else out / "recovery_map.png"
    if args.png is not None:
        check_output(args.png, "--png", plot_formats(), sweep_inputs(sweep), allow_empty=False)
    check_models(sweep)
    if args.dry_run:
        print(plan_text(sweep))
        return 0
    geometries = variant_geometries(sweep, axis, variant_axes)
    geometry = next(iter(geometries.values()))
    outcome = run_sweep_for(args, sweep, out)
    rows = map_rows(geometries, outcome.table.searches, axis, variant_axes)
    plot_map(png, rows, geometry, title=f"Push-recovery map: {sweep.path.name}")
    summary = {
        "spec": str(sweep.path), "mass_kg": geometry.mass, "com_height_m": geometry.height,
        "omega_per_s": geometry.omega, "support_polygon": geometry.hull,
        "directions": [{**r.__dict__, "ratio": r.ratio} for r in rows],
    }
    if variant_axes:
        summary["variants"] = {label: {"mass_kg": g.mass, "com_height_m": g.height,
                                       "omega_per_s": g.omega, "support_polygon": g.hull}
                               for label, g in geometries.items()}
    write_json(out / "recovery_map.json", summary, indent=1, option="--out")
    print(summary_text(outcome))
    print(markdown_table(rows, geometry))
    print(f"figure: {png}")
    return 0


def variant_geometries(sweep, axis: str, variant_axes: tuple[str, ...]
                       ) -> dict[str, StandingGeometry]:
    """Each variant's standing geometry, by label, in the sweep's order
    (a variant may change the model, hence its bound)."""
    search = sweep.spec.search
    geometries: dict[str, StandingGeometry] = {}
    for point in sweep.grid():
        label = variant_label({k: point[k] for k in variant_axes})
        if label in geometries:
            continue
        task = sweep.task({**point, search.name: search.lo})
        loaded = read_task(task)
        geometries[label] = standing_geometry(loaded.scenario, Path(task.scenario).parent,
                                              loaded.where)
    return geometries


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "recovery-map", help="run a push-recovery sweep and plot it against the "
        "capture-point bound")
    add_sweep_arguments(parser)
    parser.add_argument("--png", metavar="FILE.png",
                        help="the polar figure (default DIR/recovery_map.png)")
    parser.add_argument("--direction-axis", default=DIRECTION_AXIS, metavar="NAME",
                        help=f"the axis holding the push direction in degrees "
                        f"(default {DIRECTION_AXIS})")
    parser.set_defaults(func=cmd_recovery_map)
