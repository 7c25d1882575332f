"""Time the static support region per contact set.

    python benchmarks/support_region_benchmark.py [--sets N]

Contact sets of 2, 3 and 4 bodies of 4 points: (a) the scene's: two soles,
then a palm on a table top 0.82 m up in front, then a palm on a wall beside
(normal -y, 1.1 m up), each timed ``--sets`` times; (b) random sets as in
tests/test_support_region.py (two soles, palms on faces tilted up to 89 deg,
mu 0.2 to 1). Prints the median / p90 milliseconds per region, and the median
number of vertices (each costs about two LPs, one to find it and one to prove
an edge beside it).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from systems.allocation.wrench.whole_wrench import Pyramids, pyramids_from_normals  # noqa: E402
from systems.contacts.support_region import static_support_region  # noqa: E402
from tests.test_support_region import MASS, contact_set, feet  # noqa: E402


def _palm(centre: np.ndarray, n: np.ndarray, mu: float) -> tuple[np.ndarray, Pyramids]:
    pyramids = pyramids_from_normals(np.tile(n, (4, 1)), mu)
    t1, t2 = pyramids.t1_W[0], pyramids.t2_W[0]
    return np.array([centre + 0.04 * (sx * t1 + sy * t2) for sx in (1, -1)
                     for sy in (1, -1)]), pyramids


def scene_set(bodies: int) -> tuple[np.ndarray, Pyramids]:
    """The soles, a palm on a table, a palm on a wall: the first ``bodies``."""
    parts = [(feet(), pyramids_from_normals(np.tile([0.0, 0.0, 1.0], (8, 1)), 0.6)),
             _palm(np.array([0.45, 0.0, 0.82]), np.array([0.0, 0.0, 1.0]), 0.5),
             _palm(np.array([0.1, 0.55, 1.1]), np.array([0.0, -1.0, 0.0]), 0.5)]
    chosen = parts[:bodies - 1]
    return np.vstack([p for p, _ in chosen]), Pyramids(
        *(np.concatenate([getattr(y, f) for _, y in chosen]) for f in Pyramids._fields))


def _time(p: np.ndarray, pyramids: Pyramids) -> tuple[float, int]:
    start = time.perf_counter()
    vertices, _ = static_support_region(p, pyramids.n_W, pyramids.t1_W, pyramids.t2_W,
                                        pyramids.mu, MASS)
    return (time.perf_counter() - start) * 1e3, len(vertices)


def _stats(runs: list[tuple[float, int]]) -> str:
    times = [t for t, _ in runs]
    vertices = int(np.median([v for _, v in runs]))
    return f"{np.median(times):7.1f} / {np.percentile(times, 90):7.1f}  ({vertices:3d} vertices)"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sets", type=int, default=40)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    _time(*scene_set(2))  # the first call loads the solver
    print("milliseconds per region (median / p90)")
    print(f"{'bodies':>6} {'points':>6} {'scene':>34} {'random':>34}")
    for bodies in (2, 3, 4):
        scene = [_time(*scene_set(bodies)) for _ in range(args.sets)]
        random = [_time(*contact_set(rng, bodies)) for _ in range(args.sets)]
        print(f"{bodies:>6} {4 * bodies:>6} {_stats(scene):>34} {_stats(random):>34}")


if __name__ == "__main__":
    main()
