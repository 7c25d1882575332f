"""Cost of a hand on the scene: the allocation per tick and the whole run.

    PYTHONPATH=$PWD .venv/bin/python benchmarks/face_contact_benchmark.py \
        [--scenario scenarios/lean_on_table.yaml] [--record 3] [--duration 3] [--repeats 3]

1. Records the allocator's inputs at every control tick of ``--record``
   simulated seconds of the scenario, then times the allocation of each tick
   in their order (``allocate_any_normals``, the whole wrench with the
   allocator's status figures): cold, and started from the last tick's
   active faces as the allocator does (``warm_start.py``). Prints the median
   and p90 microseconds per call (wall and this process's CPU, each call
   timed alone) and the largest difference of their forces.
2. Times the full diagram (``controller_benchmark.full_seconds``: CPU s per
   simulated s, the difference of a long and a short run) of the scenario
   and of the feet-only ``stand.yaml``, interleaved, and their ratio per round.
   Each measurement runs in a fresh process: pydrake keeps every Diagram it
   built alive (docs/sweeps.md), and a process that has built many runs
   slower and less evenly.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.controller_benchmark import cpu_model, spread  # noqa: E402
from hyon.scenario.loading import load_scenario  # noqa: E402
from hyon.sim.build import make_assembly  # noqa: E402
from systems.allocation.wrench.request import allocate_any_normals  # noqa: E402
from systems.allocation.wrench.whole_wrench import LoadShare  # noqa: E402

INPUTS = ("contact_positions", "desired_gaf", "desired_cop", "active_contacts",
          "com_position")


def record(path: Path, duration: float) -> tuple[object, list[dict]]:
    """(the allocator's law, its inputs at every control tick)."""
    scenario = load_scenario(path, f"{{duration: {duration}}}")
    assembly = make_assembly(scenario, path.resolve().parent, str(path))
    law = assembly.stage("allocator").law
    names = [n for n in (*INPUTS, "desired_moment", "face_shares") if law.HasInputPort(n)]
    if "com_position" not in names:
        raise SystemExit(f"{path}: no contact on a scene face (robot.contacts[i].face)")
    period = scenario.controller.period
    ticks: list[dict] = []

    def monitor(root_context) -> EventStatus:
        if len(ticks) <= round(root_context.get_time() / period):  # once per tick
            ctx = law.GetMyContextFromRoot(root_context)
            ticks.append({n: law.GetInputPort(n).Eval(ctx).copy() for n in names})
        return EventStatus.Succeeded()

    simulator = Simulator(assembly.diagram)
    simulator.set_monitor(monitor)
    simulator.AdvanceTo(duration)
    return law, ticks


def time_allocations(law, ticks: list[dict], warm: bool
                     ) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """(wall us, CPU us, forces) per tick, each call timed alone. The active
    set's settings (and their ``WarmWrench``) are built once per change of
    ``active_contacts``, as the law's cache entry builds them."""
    wall, cpu, forces = [], [], []
    faces, active, settings = None, None, None
    for tick in ticks:
        if active is None or not np.array_equal(tick["active_contacts"], active):
            active = tick["active_contacts"]
            settings = law.active_settings(active)
        index = slice(None) if settings.active.index is None else settings.active.index
        shares = settings.shares
        if "face_shares" in tick and shares:
            shares = tuple(LoadShare(s.points, float(tick["face_shares"][r]))
                           for s, r in zip(shares, settings.share_index, strict=True))
        args = (tick["contact_positions"].reshape(-1, 3)[index], settings.pyramids,
                tick["com_position"], tick["desired_gaf"], tick["desired_cop"],
                settings.weights, settings.fixed, tick.get("desired_moment"), shares,
                settings.tangential_weights)
        start, start_cpu = time.perf_counter(), time.process_time()
        f_S, *_, active_faces = allocate_any_normals(
            *args, settings.warm if warm else None, faces)
        wall.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
        faces = active_faces
        forces.append(f_S)
    return np.array(wall) * 1e6, np.array(cpu) * 1e6, forces


def fresh_full_seconds(path: Path, duration: float, short: float) -> float:
    """``full_seconds``' CPU s per simulated s, in a process of its own."""
    code = ("import sys; from pathlib import Path; "
            "from benchmarks.controller_benchmark import full_seconds; "
            f"print(full_seconds(Path({str(path)!r}), {duration!r}, {short!r}, 0.001)[1])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)}, check=False)
    if out.returncode != 0:
        lines = out.stderr.strip().splitlines() or ["(no output)"]
        raise SystemExit(f"{path.name}: the full-diagram run failed: {lines[-1]}")
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=str(ROOT / "scenarios" / "lean_on_table.yaml"))
    parser.add_argument("--record", type=float, default=3.0,
                        help="simulated seconds of ticks recorded")
    parser.add_argument("--duration", type=float, default=3.0,
                        help="simulated seconds per full-diagram run")
    parser.add_argument("--short", type=float, default=0.5)
    parser.add_argument("--repeats", type=int, default=3, help="full-diagram rounds")
    args = parser.parse_args()
    path = Path(args.scenario)
    print(f"machine: {cpu_model()}, {len(os.sched_getaffinity(0))} cores, load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}")

    law, ticks = record(path, args.record)
    print(f"\n{path.name}: the allocation over {len(ticks)} recorded ticks, us per call, "
          "median / p90")
    results = {}
    for warm in (False, True):
        wall, cpu, forces = time_allocations(law, ticks, warm)
        results[warm] = forces
        label = "from the last faces" if warm else "cold               "
        print(f"  {label}  wall {np.median(wall):6.0f} / {np.percentile(wall, 90):6.0f}"
              f"   CPU {np.median(cpu):6.0f} / {np.percentile(cpu, 90):6.0f}")
    diff = max(np.abs(a - b).max() for a, b in zip(results[False], results[True], strict=True))
    print(f"  largest force difference between them: {diff:.1e} N")

    stand = ROOT / "scenarios" / "stand.yaml"
    print(f"\nfull diagram, CPU s per simulated s ({args.repeats} interleaved rounds), "
          "median [min-max]")
    feet, face = [], []
    for _ in range(args.repeats):
        feet.append(fresh_full_seconds(stand, args.duration, args.short))
        face.append(fresh_full_seconds(path, args.duration, args.short))
    print(f"  stand.yaml        {spread(feet)}")
    print(f"  {path.name:<17} {spread(face)}")
    print(f"  ratio per round   {spread([a / b for a, b in zip(face, feet, strict=True)])}")


if __name__ == "__main__":
    main()
