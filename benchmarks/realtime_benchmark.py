"""The controller in its own process against the station paced to the wall
clock: ``hyon control`` and ``hyon sim --realtime`` over UDP multicast on
the loopback (docs/hardware.md), and how well the controller keeps up.

    PYTHONPATH=$PWD .venv/bin/python benchmarks/realtime_benchmark.py \
        [--scenario scenarios/hip_push.yaml] [--duration 60] [--port PORT]

Both run the scenario with ``controller.imu.body: pelvis`` for
``--duration`` simulated seconds (default 60; the push of hip_push.yaml
comes at 1 s), on ``udpm://239.255.76.67:PORT?ttl=0``, the port this
process's own unless given. Prints, from ``hyon control``, the controller's
answer to each sensor message (its compute: the message in hand to the
command sent, wall time) p50 and p99; from the station's
report (``lcm.wall_timing``), the command latency (its sensors sent to the
command of the same stamp received) p50 and p99, and the missed deadlines,
the control ticks t_{k+1} whose step ended before the command answering
t_k came, as a count and a fraction; and the load average before and
after, since the figures hold only for the machine as loaded. The target
on an idle 2-core machine: the answer's p99 under 1 ms and under 0.1 %
missed. Exits 1 if either process fails (its last line printed).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ANSWER = re.compile(r"answered (\d+) ticks .* p50 ([0-9.na]+) ms, p99 ([0-9.na]+) ms")
TARGET_P99_MS, TARGET_MISSED = 1.0, 0.001


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min) on {os.cpu_count()} cores"


def last_line(text: str) -> str:
    lines = [line for line in text.splitlines() if line.strip()]
    return lines[-1] if lines else "(no output)"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "hip_push.yaml")
    parser.add_argument("--duration", type=float, default=60.0,
                        help="simulated seconds (default 60)")
    parser.add_argument("--port", type=int, default=20000 + os.getpid() % 20000,
                        help="the UDP multicast port (default: one of this process's own)")
    args = parser.parse_args(argv)
    if not args.duration > 0.0:
        print(f"--duration {args.duration:g}: must be a positive number of seconds",
              file=sys.stderr)
        return 2
    if not 1024 <= args.port <= 65535:
        print(f"--port {args.port}: must be 1024 to 65535", file=sys.stderr)
        return 2
    if not args.scenario.is_file():
        print(f"--scenario {args.scenario}: no such file", file=sys.stderr)
        return 2
    url = f"udpm://239.255.76.67:{args.port}?ttl=0"
    text = f"{{duration: {args.duration:g}, controller: {{imu: {{body: pelvis}}}}}}"
    common = [str(args.scenario), "--scenario-text", text, "--lcm", url, "--quiet"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    hyon = [sys.executable, "-m", "hyon"]
    before = load()
    print(f"{args.scenario.name}, {args.duration:g} s simulated, {url}; {before}", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        report_path = Path(tmp) / "report.json"
        controller = subprocess.Popen([*hyon, "control", *common, "--wait", "30"],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                      text=True, env=env, cwd=tmp)
        try:
            sim = subprocess.run([*hyon, "sim", *common, "--realtime", "--report",
                                  str(report_path)], capture_output=True, text=True, env=env,
                                 cwd=tmp, timeout=20 * args.duration + 180)
            _, control_err = controller.communicate(timeout=120)
        finally:
            controller.kill()
        if sim.returncode != 0 or not report_path.is_file():
            print(f"hyon sim failed: {last_line(sim.stderr)}", file=sys.stderr)
            return 1
        report = json.loads(report_path.read_text())
    answer = ANSWER.search(control_err)
    if controller.returncode != 0 or answer is None:
        print(f"hyon control failed: {last_line(control_err)}", file=sys.stderr)
        return 1
    timing = report["lcm"]["wall_timing"]
    latency = timing["command_latency_ms"]
    ticks = round(report["sim_time_s"] / 0.001)  # the shipped scenarios' 1 ms control period
    p99 = float(answer.group(3))
    missed, fraction = timing["missed_deadlines"], timing["missed_fraction"]
    print(f"station: {report['sim_time_s']:.3f} s simulated in {report['wall_time_s']:.1f} s "
          f"wall (real-time factor {report['realtime_factor']:.3f}), "
          f"{'fell' if report['fell'] else 'stood'}")
    print(f"controller: answered {answer.group(1)} of about {ticks} ticks; each answer p50 "
          f"{float(answer.group(2)):.3f} ms, p99 {p99:.3f} ms")
    print(f"command latency: p50 {latency['p50']:.3f} ms, p99 {latency['p99']:.3f} ms, "
          f"max {latency['max']:.3f} ms ({timing['commands_timed']} commands)")
    print(f"missed deadlines: {missed} of {timing['deadline_ticks']} ticks "
          f"({100.0 * fraction:.3f} %)")
    print(f"target (idle 2-core machine): answer p99 < {TARGET_P99_MS:g} ms "
          f"{'met' if p99 < TARGET_P99_MS else 'NOT met'}, missed < {100 * TARGET_MISSED:g} % "
          f"{'met' if fraction < TARGET_MISSED else 'NOT met'}; after: {load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
