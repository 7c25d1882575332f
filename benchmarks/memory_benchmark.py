"""Peak resident memory of `hyon run scenarios/stand.yaml --report` by run length.

    .venv/bin/python benchmarks/memory_benchmark.py                    # 10, 60, 600 s: ~15 min
    .venv/bin/python benchmarks/memory_benchmark.py --durations 10 60  # ~2 min

Each run is its own process, `hyon run` with `--report` and no `--log`, as
the command line runs it, and reports the kernel's high-water mark of its own
resident memory (VmHWM in /proc/self/status) after the run. The figure that
matters is how it grows with the simulated time: the target is under 300 MB
for 600 s.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "stand.yaml"
TARGET_MB = 300.0

# Runs `hyon run` in this process, then prints its own peak resident set (kB).
_RUN_AND_REPORT_PEAK = """
import sys
from hyon.cli import main
code = main(["run", sys.argv[1], "--quiet", "--report", sys.argv[2],
             "--scenario-text", "{duration: " + sys.argv[3] + "}"])
peak = next(line for line in open("/proc/self/status") if line.startswith("VmHWM:"))
print(int(peak.split()[1]), file=sys.stderr)
sys.exit(code)
"""


def peak_rss_mb(duration: float) -> tuple[float, float]:
    """Peak resident memory [MB] and wall time [s] of one run ``duration`` s long."""
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        done = subprocess.run(
            [sys.executable, "-c", _RUN_AND_REPORT_PEAK, str(SCENARIO),
             str(Path(tmp) / "report.json"), repr(float(duration))],
            check=True, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        wall = time.perf_counter() - start
    return int(done.stderr.strip().splitlines()[-1]) / 1024.0, wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--durations", type=float, nargs="+", default=[10.0, 60.0, 600.0],
                        help="simulated seconds of each run")
    args = parser.parse_args()
    print(f"peak resident memory of `hyon run {SCENARIO.relative_to(ROOT)} --report`, "
          "one process per run")
    print(f"  {'simulated [s]':>14}{'peak [MB]':>12}{'wall [s]':>10}")
    peaks = {}
    for duration in args.durations:
        peak, wall = peak_rss_mb(duration)
        peaks[duration] = peak
        print(f"  {duration:>14g}{peak:>12.1f}{wall:>10.0f}", flush=True)
    if len(peaks) > 1:
        (d0, p0), (d1, p1) = min(peaks.items()), max(peaks.items())
        print(f"growth: {1e3 * (p1 - p0) / (d1 - d0):.0f} kB per simulated second "
              f"between {d0:g} s and {d1:g} s")
    longest = max(peaks)
    if longest >= 600.0:
        verdict = "met" if peaks[longest] < TARGET_MB else "NOT met"
        print(f"target: under {TARGET_MB:.0f} MB for {longest:g} s: {verdict}")


if __name__ == "__main__":
    main()
