"""Where a control tick's time goes: the controller and the plant step, apart
and interleaved.

    PYTHONPATH=$PWD .venv/bin/python benchmarks/tick_breakdown.py \
        [--scenario scenarios/stand.yaml] [--samples 200] [--rounds 5]

Builds the full diagram as ``hyon run`` does (``hyon.sim.build.make_simulation``),
simulates it with the controller at 2 ms and records, at ``--samples`` ticks,
the controller's input (the measured robot state) and the simulated plant's
state. Then, per round, in this process's CPU time per call:

- **controller alone**: the controller Diagram fed the recorded inputs one
  after the other (a fixed input port value, then ``desired_torque``
  evaluated: the five stages' laws, once each);
- **plant step alone**: the simulated plant's discrete step at each recorded
  state (``CalcForcedUnrestrictedUpdate``, after setting the state, so that
  nothing is cached), with its inputs: the torque servo's output (with the
  valve limit and friction) and the pushes;
- **interleaved**: the two alternating, controller then plant step, as in a
  simulation with the controller period equal to the plant step.

The difference between "interleaved" and the sum of the two alone is what
they cost each other (caches, branch predictors) beyond their own work.
Prints the median over ``--rounds`` rounds and the spread (min-max).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hyon.scenario.loading import load_scenario  # noqa: E402
from hyon.sim.build import make_simulation  # noqa: E402

START_S = 0.5  # [s] simulated before the first recorded tick
PERIOD_S = 0.002  # [s] the controller period of the recorded run


def spread(values: list[float]) -> str:
    return f"{np.median(values):6.1f} [{min(values):.1f}-{max(values):.1f}]"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=str(ROOT / "scenarios" / "stand.yaml"))
    parser.add_argument("--samples", type=int, default=200, help="recorded ticks")
    parser.add_argument("--rounds", type=int, default=5, help="rounds of each measurement")
    args = parser.parse_args()
    path = Path(args.scenario)
    duration = START_S + PERIOD_S * (args.samples + 1)
    scenario = load_scenario(path, f"{{duration: {duration}, controller: {{period: {PERIOD_S}}}}}")
    assembly, simulator = make_simulation(scenario, path.resolve().parent, str(path))
    root = simulator.get_mutable_context()
    controller, plant = assembly.controller, assembly.plant
    state_in = controller.get_state_input_port()
    inputs, plant_states = [], []
    for k in range(args.samples):
        simulator.AdvanceTo(START_S + PERIOD_S * k)
        inputs.append(state_in.Eval(controller.GetMyContextFromRoot(root)).copy())
        plant_states.append(plant.GetPositionsAndVelocities(
            plant.GetMyContextFromRoot(root)).copy())

    controller_context = controller.CreateDefaultContext()
    torque = controller.get_desired_torque_output_port()
    plant_context = plant.GetMyMutableContextFromRoot(root)
    scratch = plant.CreateDefaultContext()
    next_state = scratch.get_mutable_state()

    def tick(k: int) -> None:
        state_in.FixValue(controller_context, inputs[k])
        torque.Eval(controller_context)

    def step(k: int) -> None:
        plant.SetPositionsAndVelocities(plant_context, plant_states[k])
        plant.CalcForcedUnrestrictedUpdate(plant_context, next_state)

    def both(k: int) -> None:
        tick(k)
        step(k)

    def per_call(fn) -> float:
        start = time.process_time()
        for k in range(args.samples):
            fn(k)
        return (time.process_time() - start) / args.samples * 1e6

    results: dict[str, list[float]] = {"controller alone": [], "plant step alone": [],
                                       "interleaved": []}
    per_call(both)  # warm up
    for _ in range(args.rounds):
        results["controller alone"].append(per_call(tick))
        results["plant step alone"].append(per_call(step))
        results["interleaved"].append(per_call(both))
    print(f"scenario: {path.name}, {args.samples} recorded ticks from t = {START_S} s, "
          f"{args.rounds} rounds")
    print("CPU us per call, median [min-max]")
    for name, values in results.items():
        print(f"  {name:18s} {spread(values)}")
    extra = [c - a - b for a, b, c in zip(*results.values(), strict=True)]
    print(f"  {'interleaved - sum':18s} {spread(extra)}")


if __name__ == "__main__":
    main()
