"""Cost of one CoP-clamp tick with a hand on a table: the feet's polygon
(systems.cop_clamp, the clamp before the region) against the static support
region (systems.contacts.region_clamp), the region stored in the Context, and
the region's own computation, which happens once per change of the active
set or the rounded shares.

    PYTHONPATH=$PWD .venv/bin/python benchmarks/region_clamp_benchmark.py [--ticks 2000]

lean_on_table.yaml's geometry (8 foot points, 4 hand points 0.43 m ahead,
0.83 m up, the hand's share 20 %); each tick a new CoM and user force, so the
law recomputes (as in a run). Prints median / p90 microseconds per tick.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from pydrake.systems.analysis import Simulator

from systems.allocation.wrench.whole_wrench import LoadShare, Pyramids
from systems.contacts.region_clamp import RegionCopClamp, support_polygon_of
from systems.cop_clamp import CopClamp

MASS, GRAVITY, MARGIN = 93.7, np.array([0.0, 0.0, -9.81]), 0.01
FEET = np.array([[x, y, 0.005] for y in (0.15, 0.05, -0.15, -0.05) for x in (0.117, -0.103)])
HAND = np.array([[x, y, 0.8306] for x in (0.397, 0.477) for y in (-0.215, -0.185)])
P_WS = np.vstack([FEET, HAND])
GROUND = np.array([True] * 8 + [False] * 4)
AXES = np.eye(3)[[2, 0, 1]]
PYRAMIDS = Pyramids(*(np.tile(a, (12, 1)) for a in AXES), np.full(12, 0.8))
SHARES = (LoadShare(tuple(range(8, 12)), 0.2),)


def per_tick(stage, ticks: int, rng: np.random.Generator) -> np.ndarray:
    context = stage.CreateDefaultContext()
    stage.GetInputPort("contact_positions").FixValue(context, P_WS.reshape(-1))
    stage.GetInputPort("active_contacts").FixValue(context, np.ones(12))
    stage.GetInputPort("user_force").FixValue(context, np.zeros(3))
    stage.GetInputPort("com_position").FixValue(context, np.array([0.02, 0.0, 0.88]))
    Simulator(stage, context).AdvanceTo(0.002)  # the region stored
    port, out = stage.GetOutputPort("desired_gaf"), []
    for _ in range(ticks):
        stage.GetInputPort("com_position").FixValue(
            context, np.r_[rng.normal(0.02, 0.01, 2), 0.88])
        stage.GetInputPort("user_force").FixValue(context, np.r_[rng.normal(0, 40, 2), 0.0])
        start = time.perf_counter()
        port.Eval(context)
        out.append(time.perf_counter() - start)
    return 1e6 * np.array(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--ticks", type=int, default=2000)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    stages = {"feet's polygon": CopClamp(MASS, GRAVITY, 12, MARGIN, ground=GROUND),
              "support region (stored)": RegionCopClamp(MASS, GRAVITY, 12, MARGIN, GROUND,
                                                        PYRAMIDS, SHARES, 0.001)}
    for name, stage in stages.items():
        t = per_tick(stage, args.ticks, rng)
        print(f"{name}: {np.median(t):.1f} / {np.percentile(t, 90):.1f} us per tick")
    times = []
    for k in range(20):
        start = time.perf_counter()
        support_polygon_of(P_WS, np.ones(12), GROUND, PYRAMIDS, SHARES, [0.2 + 0.01 * (k % 2)],
                           0.01)
        times.append(time.perf_counter() - start)
    print(f"the region itself: {1e3 * np.median(times):.1f} / "
          f"{1e3 * np.percentile(times, 90):.1f} ms, once per change")


if __name__ == "__main__":
    main()
