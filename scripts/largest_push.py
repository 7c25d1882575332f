"""The largest push a scenario's robot recovers from with both feet down, by
bisection, per direction, and the recovery over a grid of impulses.

    python scripts/largest_push.py SCENARIO [--scenario-text YAML] [--body pelvis]
        [--directions y,x,-x] [--high 30] [--resolution 0.25] [--grid 2:15:1]

A push is a force on ``--body`` for 0.1 s from 0.5 s in a 3 s run; it is
recovered when the robot does not fall and every contact body's lowest
preset point stays within ``--lift`` (2 cm) of the ground throughout (the
report's ``contact_bodies.*.max_lift_m``; with ``--every-point``, every
preset point within it: ``max_point_lift_m``). Prints, per direction, the largest
impulse recovered [N s] and, with ``--grid``, the impulses of the grid that
were not. Each run is a ``hyon run`` of its own, ``--jobs`` at a time.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import yaml

AXES = {"x": (1.0, 0.0), "-x": (-1.0, 0.0), "y": (0.0, 1.0), "-y": (0.0, -1.0)}
PUSH_START, PUSH_DURATION, RUN = 0.5, 0.1, 3.0


def recovered(scenario: str, text: dict, body: str, direction: str, impulse: float,
              lift: float, folder: Path, key: str = "max_lift_m") -> tuple[bool, dict]:
    """One run: whether it recovered, and the figures that decided it."""
    ux, uy = AXES[direction]
    force = impulse / PUSH_DURATION
    layer = {**text, "duration": RUN, "pushes": [{
        "body": body, "p_BQ": [0.0, 0.0, 0.0], "force": [ux * force, uy * force, 0.0],
        "start": PUSH_START, "duration": PUSH_DURATION}]}
    report = folder / f"{direction}_{impulse:.4f}.json"
    subprocess.run([sys.executable, "-m", "hyon", "run", scenario, "--quiet",
                    "--scenario-text", yaml.safe_dump(layer, default_flow_style=True),
                    "--report", str(report)],
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    r = json.loads(report.read_text())
    lifts = {k: v[key] for k, v in r["contact_bodies"].items()}
    figures = {"fell": r["fell"], key: lifts,
               "max_com_error_m": r["max_com_horizontal_error_m"],
               "max_tilt_deg": {k: v["max_tilt_deg"] for k, v in r["contact_bodies"].items()}}
    return (not r["fell"] and max(lifts.values()) <= lift), figures


def bisect(run, high: float, resolution: float) -> float:
    """The largest impulse in [0, high] that ``run`` recovers, to ``resolution``
    (assuming recovery is monotonic: the grid checks it)."""
    low = 0.0
    if run(high)[0]:
        return high
    while high - low > resolution:
        mid = round((low + high) / 2.0 / resolution) * resolution
        if mid in (low, high):
            break
        low, high = (mid, high) if run(mid)[0] else (low, mid)
    return low


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scenario")
    parser.add_argument("--scenario-text", default="{}")
    parser.add_argument("--body", default="pelvis")
    parser.add_argument("--directions", default="y,x,-x")
    parser.add_argument("--high", type=float, default=30.0)
    parser.add_argument("--resolution", type=float, default=0.25)
    parser.add_argument("--lift", type=float, default=0.02)
    parser.add_argument("--every-point", action="store_true",
                        help="every preset point within --lift, not only the lowest")
    parser.add_argument("--grid", default="", help="START:STOP:STEP, sideways (y)")
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    text = yaml.safe_load(args.scenario_text) or {}
    with tempfile.TemporaryDirectory() as tmp, ThreadPoolExecutor(args.jobs) as pool:
        folder = Path(tmp)

        def run_in(direction: str):
            key = "max_point_lift_m" if args.every_point else "max_lift_m"
            return lambda impulse: recovered(args.scenario, text, args.body, direction,
                                             impulse, args.lift, folder, key)

        directions = args.directions.split(",")
        largest = pool.map(lambda d: bisect(run_in(d), args.high, args.resolution),
                           directions)
        for direction, impulse in zip(directions, largest, strict=True):
            print(f"{direction}: largest recovered {impulse:.2f} N s")
        if args.grid:
            start, stop, step = (float(x) for x in args.grid.split(":"))
            grid = [start + i * step for i in range(int(round((stop - start) / step)) + 1)]
            results = list(pool.map(run_in("y"), grid))
            failed = [(g, f) for g, (ok, f) in zip(grid, results, strict=True) if not ok]
            print(f"grid y {args.grid}: {len(grid) - len(failed)}/{len(grid)} recovered"
                  + "".join(f"\n  not at {g:g} N s: {f}" for g, f in failed))
    return 0


if __name__ == "__main__":
    sys.exit(main())
