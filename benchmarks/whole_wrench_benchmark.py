"""Time the whole-wrench allocation per call.

    python benchmarks/whole_wrench_benchmark.py [--problems N]

Random contact sets of 2, 3 and 4 bodies of 4 points (faces tilted up to
89 deg from up, mu 0.3 to 1, a CoM about 0.9 m up), as in
tests/test_whole_wrench.py: (a) wrenches produced by random forces inside the
pyramids (exact), (b) standing requests with horizontal forces up to 0.6 m g
and moments up to 0.05 m g x 1 m (exact, reduced or nearest), and, for
comparison, the exact problems through MathematicalProgram and Clarabel.
Prints median / p90 microseconds per call.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from systems.allocation.wrench.whole_wrench import WrenchStatus, whole_wrench_allocation  # noqa: E402
from tests.test_whole_wrench import (  # noqa: E402
    WEIGHT,
    contact_set,
    random_feasible_forces,
    reference_cost,
    wrench,
)


def _time(function, *args) -> tuple[float, object]:
    start = time.perf_counter()
    result = function(*args)
    return (time.perf_counter() - start) * 1e6, result


def _stats(times: list[float]) -> str:
    return f"{np.median(times):8.1f} / {np.percentile(times, 90):8.1f}" if times else "       -"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", type=int, default=200)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    print("per-call times in microseconds (median / p90)")
    print(f"{'bodies':>6} {'exact':>19} {'requests: exact':>19} {'reduced':>19} "
          f"{'nearest':>19} {'Clarabel (exact)':>19}")
    for bodies in (2, 3, 4):
        exact, clarabel = [], []
        by_status: dict[WrenchStatus, list[float]] = {s: [] for s in WrenchStatus}
        for _ in range(args.problems):
            p, pyr, p_WC = contact_set(rng, bodies)
            target = wrench(p, p_WC, random_feasible_forces(rng, pyr))
            w = np.ones(len(p))
            exact.append(_time(whole_wrench_allocation, p, pyr, p_WC, target[:3],
                               target[3:])[0])
            if len(clarabel) < 50:
                clarabel.append(_time(reference_cost, p, pyr, p_WC, target[:3], target[3:],
                                      w)[0])
            f_P = np.array([*rng.uniform(-0.6, 0.6, 2) * WEIGHT, -WEIGHT])
            N_C = rng.uniform(-0.05, 0.05, 3) * WEIGHT
            t, result = _time(whole_wrench_allocation, p, pyr, p_WC, f_P, N_C)
            by_status[result.status].append(t)
        counts = ", ".join(f"{s.name} {len(v)}" for s, v in by_status.items() if v)
        print(f"{bodies:>6} {_stats(exact):>19} {_stats(by_status[WrenchStatus.EXACT]):>19} "
              f"{_stats(by_status[WrenchStatus.REDUCED_HORIZONTAL]):>19} "
              f"{_stats(by_status[WrenchStatus.NEAREST_WRENCH]):>19} {_stats(clarabel):>19}"
              f"   ({counts})")


if __name__ == "__main__":
    main()
