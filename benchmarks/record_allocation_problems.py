"""Record the allocator's inputs at every control tick of the push scenarios.

    .venv/bin/python benchmarks/record_allocation_problems.py -o out/push_ticks.npz
    .venv/bin/python benchmarks/allocation_benchmark.py --problems out/push_ticks.npz

Writes ``p_xy (N, k, 2)``, ``f_P (N, 3)`` and ``r_P (N, 2)``: the contact
points, desired GAF and desired CoP the allocator saw while the robot was
pushed, for ``allocation_benchmark.py --problems``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hyon.scenario.loading import load_scenario  # noqa: E402
from hyon.sim.build import make_assembly  # noqa: E402

PUSH_SCENARIOS = ("hip_push.yaml", "torso_push.yaml", "sustained_push.yaml")


def record(name: str) -> tuple[list, list, list]:
    scenario = load_scenario(ROOT / "scenarios" / name)
    station = make_assembly(scenario, ROOT / "scenarios", name)
    allocator = station.stage("allocator")
    simulator = Simulator(station.diagram)
    p_xy, f_P, r_P = [], [], []

    def monitor(root_context):
        ctx = allocator.GetMyContextFromRoot(root_context)
        p_xy.append(allocator.GetInputPort("contact_positions").Eval(ctx).reshape(-1, 3)[:, :2])
        f_P.append(allocator.GetInputPort("desired_gaf").Eval(ctx).copy())
        r_P.append(allocator.GetInputPort("desired_cop").Eval(ctx)[:2].copy())
        return EventStatus.Succeeded()

    simulator.set_monitor(monitor)
    simulator.AdvanceTo(scenario.duration)
    return p_xy, f_P, r_P


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", default="out/push_ticks.npz")
    args = parser.parse_args()
    everything = ([], [], [])
    for name in PUSH_SCENARIOS:
        if (ROOT / "scenarios" / name).is_file():
            for store, values in zip(everything, record(name), strict=True):
                store.extend(values)
    out = Path(args.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez(out, p_xy=np.array(everything[0]), f_P=np.array(everything[1]),
             r_P=np.array(everything[2]))
    print(f"{len(everything[1])} ticks -> {out}")


if __name__ == "__main__":
    main()
