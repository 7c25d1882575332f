"""What one sensor message costs ``hyon control``, with no second process
and no scheduler between: recorded sensor messages fed one by one to a
fresh controller process (hyon.hardware.controller_side).

    PYTHONPATH=$PWD .venv/bin/python benchmarks/controller_process_benchmark.py \
        [--scenario scenarios/hip_push.yaml] [--duration 1.0]

First runs the scenario split over ``memq://`` in lockstep (the station and
the controller in this process, ``controller.imu.body: pelvis``) and keeps
every sensor message the station sent. Then builds a fresh controller
process and hands it those messages in order, each followed by one
``ControllerLoop.poll``. Prints, after the first 100 messages, the CPU time
of each poll (the message decoded and put in, the command and telemetry
computed and sent, the controller's updates of the tick) and the answer's
wall time (the message in hand to the command sent) as hyon control
measures it: median, p90 and p99.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from pydrake.lcm import DrakeLcm

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hyon.hardware.controller_side import (  # noqa: E402
    ControllerLoop,
    make_controller_process,
)
from hyon.hardware.links import LinkOptions  # noqa: E402
from hyon.hardware.sim_run import run_station  # noqa: E402
from hyon.scenario.loading import read_scenario  # noqa: E402

OPTIONS = LinkOptions(url="memq://", lockstep=True, timeout=5.0, wait=30.0)
SKIPPED = 100  # messages left out of the figures: the start


def record(path: Path, text: str) -> list[bytes]:
    """Every sensor message of a lockstep split run of ``path``."""
    loaded = read_scenario(path, text)
    lcm = DrakeLcm("memq://")
    process = make_controller_process(loaded.scenario, path.parent, path.name, lcm, OPTIONS)
    messages: list[bytes] = []
    lcm.Subscribe(process.channels.sensors, lambda data: messages.append(bytes(data)))
    loop = ControllerLoop(process, lcm, OPTIONS)
    result = run_station(scenario=loaded.scenario, base_dir=path.parent, where=path.name,
                         lcm=lcm, options=OPTIONS, progress=False, idle=loop.poll)
    if result.report["fell"]:
        raise SystemExit(f"{path.name}: the recorded run fell; the benchmark needs one "
                         "that stands")
    return messages


def spread(values_s: list[float]) -> str:
    p50, p90, p99 = np.percentile(np.array(values_s) * 1e6, [50, 90, 99])
    return f"median {p50:7.1f} us, p90 {p90:7.1f}, p99 {p99:7.1f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "hip_push.yaml")
    parser.add_argument("--duration", type=float, default=1.0,
                        help="simulated seconds recorded (one message a control tick)")
    args = parser.parse_args()
    path = args.scenario.resolve()
    text = f"{{duration: {args.duration:g}, controller: {{imu: {{body: pelvis}}}}}}"
    messages = record(path, text)

    loaded = read_scenario(path, text)
    lcm = DrakeLcm("memq://")
    process = make_controller_process(loaded.scenario, path.parent, path.name, lcm, OPTIONS)
    loop = ControllerLoop(process, lcm, OPTIONS)
    cpu = []
    for data in messages:
        lcm.Publish(process.channels.sensors, data)
        start = time.thread_time()
        loop.poll(0)
        cpu.append(time.thread_time() - start)
    answers = list(loop.answer_s)
    print(f"{path.name}: {len(messages)} sensor messages, the first {SKIPPED} left out")
    print(f"  each poll, CPU        {spread(cpu[SKIPPED:])}")
    print(f"  each answer, wall     {spread(answers[SKIPPED:])}")


if __name__ == "__main__":
    main()
