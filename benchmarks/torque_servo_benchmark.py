"""Cost of the torque servo per control tick, in a running simulation.

    .venv/bin/python benchmarks/torque_servo_benchmark.py [--joints 34] [--module FILE]

A servo of ``--joints`` joints (delay 1 tick, 50 Hz, finite valve flow,
friction) sits in a Simulator between C++ sources (sine command and joint
velocities, Gaussian sensor noise) and a ZeroOrderHold that reads its torque
every 1 ms tick, as the plant does. Printed: the wall time per tick of that
diagram minus the same diagram with an Adder in place of the servo (best of
several runs). ``--module`` loads ``TorqueServo`` from another file, e.g. an
earlier version (``git show REV:systems/plant/torque_servo.py > old.py``).
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from pathlib import Path

import numpy as np
from pydrake.common import RandomDistribution
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Adder, RandomSource, Sine, ZeroOrderHold

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

PERIOD = 0.001


def load_servo_class(module: str | None):
    if module is None:
        from systems.plant.torque_servo import TorqueServo

        return TorqueServo
    spec = importlib.util.spec_from_file_location("servo_under_test", module)
    loaded = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(loaded)
    return loaded.TorqueServo


def build(n: int, servo_class=None) -> Diagram:
    rng = np.random.default_rng(0)
    builder = DiagramBuilder()
    command = builder.AddSystem(Sine(np.full(n, 150.0), rng.uniform(1, 5, n), np.zeros(n), True))
    qdot = builder.AddSystem(Sine(np.full(n, 10.0), rng.uniform(1, 5, n), np.ones(n), True))
    noise = builder.AddSystem(RandomSource(RandomDistribution.kGaussian, n, PERIOD))
    hold = builder.AddSystem(ZeroOrderHold(PERIOD, n))
    if servo_class is None:
        stand_in = builder.AddSystem(Adder(3, n))
        inputs = [stand_in.get_input_port(i) for i in range(3)]
        output = stand_in.get_output_port()
    else:
        servo = builder.AddSystem(servo_class(
            rng.uniform(25.0, 300.0, n), 50.0, PERIOD, 1, rng.uniform(8.0, 12.0, n),
            rng.uniform(0.02, 0.2, n)))
        inputs = [servo.get_desired_torque_input_port(), servo.get_joint_velocities_input_port(),
                  servo.get_sensor_noise_input_port()]
        output = servo.get_torque_output_port()
    for source, port in zip((command, qdot, noise), inputs, strict=True):
        builder.Connect(source.get_output_port(0), port)
    builder.Connect(output, hold.get_input_port())
    return builder.Build()


def seconds_per_tick(diagram_factory, ticks: int, repeats: int) -> float:
    best = []
    for _ in range(repeats):
        simulator = Simulator(diagram_factory())
        simulator.Initialize()
        simulator.AdvanceTo(100 * PERIOD)  # warm up
        start = time.perf_counter()
        simulator.AdvanceTo((100 + ticks) * PERIOD)
        best.append((time.perf_counter() - start) / ticks)
    return min(best)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--joints", type=int, default=34)
    parser.add_argument("--module", help="file defining TorqueServo (default: systems/)")
    parser.add_argument("--ticks", type=int, default=10000)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    servo_class = load_servo_class(args.module)
    base = seconds_per_tick(lambda: build(args.joints), args.ticks, args.repeats)
    full = seconds_per_tick(lambda: build(args.joints, servo_class), args.ticks, args.repeats)
    print(f"{args.joints}-joint servo: {1e6 * (full - base):.1f} us per tick "
          f"(diagram {1e6 * full:.1f} us, without the servo {1e6 * base:.1f} us)")


if __name__ == "__main__":
    main()
