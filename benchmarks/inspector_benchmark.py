"""Cost of one publication of the live inspector (hyon.view.inspector) on the
stand scenario, live.

    .venv/bin/python benchmarks/inspector_benchmark.py [--repeats 50]

Before each publication the simulation advances one control tick, so the
time includes whatever the ports' evaluation computes afresh at that instant
(as in a live run, where a publication follows a simulator step). Printed:
the median wall time of ``Inspector.publish`` with nothing asked for, each
stage chosen alone, and every stage asked for, with the snapshot's size, and
what that costs a live run at one publication per 0.1 s of wall time.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import urllib.request
from pathlib import Path

from pydrake.systems.analysis import Simulator

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hyon.scenario.loading import load_scenario  # noqa: E402
from hyon.sim.station import make_station  # noqa: E402
from hyon.view.inspector import Inspector  # noqa: E402
from hyon.view.live import LiveOptions, Viewer, quiet_meshcat  # noqa: E402

SCENARIO = ROOT / "scenarios" / "stand.yaml"


def live_stand(duration: float):
    viewer = Viewer(quiet_meshcat(), live=True, inspector=Inspector(),
                    options=LiveOptions(realtime_rate=0.0, duration=duration))
    station = make_station(load_scenario(SCENARIO, "{}"), SCENARIO.parent, str(SCENARIO),
                           viewer=viewer)
    simulator = Simulator(station.diagram)
    viewer.prepare(simulator, station)
    simulator.Initialize()
    return viewer, simulator


def ask(inspector: Inspector, systems: list[str]) -> None:
    """What the page does: names the stages it shows in its request."""
    query = "&".join(f"system={s}" for s in systems)
    urllib.request.urlopen(f"{inspector.url}snapshot.json?{query}", timeout=10).read()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=50)
    args = parser.parse_args()

    viewer, simulator = live_stand(60.0)
    inspector, context = viewer.inspector, simulator.get_context()
    simulator.AdvanceTo(0.2)
    stages = [p["path"] for p in inspector.listing]
    cases = [("nothing asked for", []), *((f"{s} alone", [s]) for s in stages),
             ("every stage", stages)]
    for label, asked in cases:
        inspector.forget_requests()
        ask(inspector, asked)
        times = []
        for _ in range(args.repeats):
            simulator.AdvanceTo(context.get_time() + 0.001)
            start = time.perf_counter()
            inspector.publish(context, "running", "running", force=True)
            times.append(time.perf_counter() - start)
        cost = statistics.median(times)
        print(f"publish, {label:21s}: {1e3 * cost:6.3f} ms (min {1e3 * min(times):.3f}), "
              f"snapshot {len(inspector.snapshot) / 1e3:5.1f} kB, "
              f"{100 * cost / inspector.period:4.1f} % of a live run's wall time")
    inspector.close()


if __name__ == "__main__":
    main()
