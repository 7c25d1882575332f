"""Per-tick instructions and cache misses of a run, counted by Valgrind, so the
figures do not depend on what else the machine is doing.

    PYTHONPATH=$PWD .venv/bin/python benchmarks/tick_cache_profile.py \
        [--scenario scenarios/stand.yaml] [--period 0.001] [--ticks 40]

Needs ``valgrind`` (Debian's package). Builds the full diagram as ``hyon run``
does (``hyon.sim.run.make_simulation``), simulates 0.12 s uncounted, then counts
``--ticks`` plant steps under Callgrind with its cache model: instruction
and data caches of this machine, and a last level set to a 512 KB, 8-way
cache (one core's L2 on the AMD EPYC of docs/performance.md), so that a
"last-level miss" is a read from the shared L3 or memory. Prints, per plant
step, the instructions and last-level misses of the whole simulation, of the
plant's own step (``MultibodyPlant::CalcStepUnrestricted``), of the
controller (everything the servo's transport delay pulls at a control tick:
the five stages' laws, their Drake calls and the framework between them),
of the report's logs (``VectorLogSink::WriteToLog``: the contact monitor and
what the logs read) and of the rest (events, time, holds, the servo).
Takes about a minute.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
WARM_S = 0.12  # [s] simulated before counting
LAST_LEVEL = "524288,8,64"  # bytes, ways, line: one core's L2
PARTS = {  # name -> a function whose inclusive counts it is
    "whole simulation": "drake::systems::Simulator<double>::AdvanceTo(",
    "plant step": "drake::multibody::MultibodyPlant<double>::CalcStepUnrestricted(",
    "controller": "drake::systems::DiscreteTimeDelay<double>::SaveInputVectorToBuffer(",
    "report logs": "drake::systems::VectorLogSink<double>::WriteToLog(",
}
EVENTS = ("Ir", "I1mr", "D1mr", "D1mw", "ILmr", "DLmr", "DLmw")


def child(scenario: str, period: float, ticks: int) -> None:
    """Runs under Callgrind: simulates, counting only the ``ticks`` steps."""
    sys.path.insert(0, str(ROOT))
    from hyon.scenario.loading import load_scenario
    from hyon.sim.run import make_simulation

    path = Path(scenario)
    loaded = load_scenario(path, f"{{duration: 5, controller: {{period: {period}}}}}")
    _, simulator = make_simulation(loaded, path.resolve().parent, str(path))
    step = loaded.plant_config.time_step
    simulator.AdvanceTo(WARM_S)
    pid = str(os.getpid())
    subprocess.run(["callgrind_control", "-i", "on", pid], check=True, capture_output=True)
    simulator.AdvanceTo(WARM_S + ticks * step)
    subprocess.run(["callgrind_control", "-i", "off", pid], check=True, capture_output=True)


def inclusive_counts(profile: Path) -> dict[str, list[int]]:
    """Each part's inclusive counts (EVENTS order) from ``callgrind_annotate``."""
    text = subprocess.run(["callgrind_annotate", "--inclusive=yes", str(profile)],
                          check=True, capture_output=True, text=True).stdout
    shown = re.search(r"^Events shown:\s+(.*)$", text, re.MULTILINE).group(1).split()
    counts: dict[str, list[int]] = {}
    number = r"([\d,]+|\.)(?:\s+\(\s*[\d.]+%\))?"
    row = re.compile(r"^\s*" + r"\s+".join([number] * len(shown)) + r"\s+(.*)$")
    for line in text.splitlines():
        match = row.match(line)
        if not match:
            continue
        values = [0 if v == "." else int(v.replace(",", ""))
                  for v in match.groups()[:len(shown)]]
        for part, function in PARTS.items():
            if part not in counts and function in match.groups()[-1]:
                counts[part] = [values[shown.index(e)] for e in EVENTS]
    return counts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=str(ROOT / "scenarios" / "stand.yaml"))
    parser.add_argument("--period", type=float, default=0.001, help="control period [s]")
    parser.add_argument("--ticks", type=int, default=40, help="plant steps counted")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.scenario, args.period, args.ticks)
        return
    missing = [tool for tool in ("valgrind", "callgrind_control", "callgrind_annotate")
               if shutil.which(tool) is None]
    if missing:
        parser.error(f"{', '.join(missing)} not found: install Debian's valgrind package "
                     "(apt-get install valgrind)")
    if args.ticks < 1 or not args.period > 0.0:
        parser.error("--ticks must be at least 1 and --period positive")
    sys.path.insert(0, str(ROOT))
    from hyon.scenario.errors import ScenarioError
    from hyon.scenario.loading import load_scenario
    try:  # a bad scenario is said here, in one line, before Valgrind starts
        load_scenario(Path(args.scenario))
    except ScenarioError as e:
        parser.error(str(e))
    with tempfile.TemporaryDirectory() as folder:
        profile = Path(folder) / "callgrind.out"
        counted = subprocess.run(["valgrind", "--tool=callgrind", "--cache-sim=yes",
                                  f"--LL={LAST_LEVEL}", "--instr-atstart=no",
                                  f"--callgrind-out-file={profile}", sys.executable, __file__,
                                  "--child", "--scenario", args.scenario,
                                  "--period", str(args.period), "--ticks", str(args.ticks)],
                                 capture_output=True, text=True)
        if counted.returncode != 0:
            last = (counted.stderr.strip().splitlines() or ["no message"])[-1]
            sys.exit(f"tick_cache_profile: the counted run failed: {last}")
        counts = inclusive_counts(profile)
    whole = counts["whole simulation"]
    rest = [w - sum(counts.get(p, [0] * len(EVENTS))[i] for p in PARTS if p != "whole simulation")
            for i, w in enumerate(whole)]
    print(f"scenario: {Path(args.scenario).name}, control period {args.period * 1e3:g} ms, "
          f"{args.ticks} plant steps counted; per plant step:")
    print(f"  {'':18s} {'instructions':>13s} {'L1 misses':>10s} {'last-level misses':>18s}")
    for part, values in [*counts.items(), ("the rest", rest)]:
        ir, l1, ll = values[0], sum(values[1:4]), sum(values[4:7])
        print(f"  {part:18s} {ir / args.ticks:13,.0f} {l1 / args.ticks:10,.0f} "
              f"{ll / args.ticks:18,.0f}")


if __name__ == "__main__":
    main()
