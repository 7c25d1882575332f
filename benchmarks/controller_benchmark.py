"""Cost of the controller against the physics it drives.

    PYTHONPATH=$PWD .venv/bin/python benchmarks/controller_benchmark.py \
        [--scenario scenarios/stand.yaml] [--duration 3] [--repeats 5]

Prints, from one run on this machine, wall seconds per simulated second of

- the floor: the scenario's plant, contacts and time step, held standing by a
  C++ joint PD (an ``AffineSystem`` from the robot state to the actuation,
  clamped at the stall torques by a ``Saturation``), no logs; the run fails
  unless the robot stood throughout;
- the full diagram exactly as ``hyon run --report`` builds and runs it
  (``hyon.sim.run.run``; its report's ``wall_time_s``), with the controller at
  1 ms and at 2 ms (the plant stays at the scenario's step);

and the ratios full / floor, each the median of ``--repeats`` runs with the
spread (min-max). The runs are interleaved (floor, 1 ms, 2 ms, floor, ...) so
that a load from other processes weighs on all of them alike. On a machine
shared with other work the wall time measures the load as much as the code,
so the same figures are also given in this process's CPU time: the floor's
around its simulation, the full diagram's as the difference between a run of
``--duration`` and one of ``--short`` simulated seconds (what both share,
building the diagram and the report's fixed part, cancels). Only hyon's
public entry points are used, so the script runs unchanged on older commits.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
from pydrake.multibody.plant import AddMultibodyPlant
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import AffineSystem, Saturation

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

try:  # the layout in folders
    from hyon.model.loader import add_robot, finalize_robot
    from hyon.scenario.loading import load_scenario
    from hyon.sim.run import run
    from hyon.sim.scene import add_ground
except ImportError:  # the modules side by side, before it
    from hyon.loading import load_scenario
    from hyon.robot import add_robot, finalize_robot
    from hyon.run import run
    from hyon.station import add_ground

# The floor's joint PD: stiff enough to hold the initial posture like a statue.
FLOOR_KP = 3000.0  # [N m/rad]
FLOOR_KD = 30.0  # [N m s/rad]
STOOD_HEIGHT_FRACTION = 0.9  # of the initial CoM height, at every check
CHECKS_PER_RUN = 20


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def floor_seconds(path: Path, duration: float) -> tuple[float, float]:
    """(wall, CPU) s per simulated s of the plant under a C++ joint PD; raises
    RuntimeError if the robot's CoM sank (it fell) at any check."""
    scenario = load_scenario(path, f"{{duration: {duration}}}")
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(scenario.plant_config, builder)
    instance = add_robot(plant, scenario.robot, path.parent, str(path),
                         friction=scenario.ground.friction)
    add_ground(plant, scenario.ground.friction, scenario.ground.steps)
    plant.Finalize()
    robot = finalize_robot(plant, scenario.robot, instance, str(path))
    n = len(robot.joint_names)
    nq = plant.num_positions(instance)
    nx = nq + plant.num_velocities(instance)
    # u = -K_P (q - q0) - K_D v on the actuated joints, from x = [q; v].
    in_state = plant.GetPositionsFromArray(instance, np.arange(plant.num_positions(),
                                                                dtype=float))
    row = {int(k): i for i, k in enumerate(in_state)}
    q_rows = [row[plant.GetJointByName(j, instance).position_start()]
              for j in robot.joint_names]
    D = np.zeros((n, nx))
    D[np.arange(n), q_rows] = -FLOOR_KP
    D[np.arange(n), robot.velocity_indices] = -FLOOR_KD
    pd = builder.AddNamedSystem("joint_pd", AffineSystem(
        np.zeros((0, 0)), np.zeros((0, nx)), np.zeros(0), np.zeros((n, 0)), D,
        FLOOR_KP * robot.q0))
    # Clamped at the actuators' stall torques, as the torque servo clamps: the
    # model's actuators have no effort limit of their own.
    clamp = builder.AddNamedSystem("stall_torque", Saturation(-robot.tau_max, robot.tau_max))
    builder.Connect(plant.get_state_output_port(instance), pd.get_input_port())
    builder.Connect(pd.get_output_port(), clamp.get_input_port())
    builder.Connect(clamp.get_output_port(), plant.get_actuation_input_port(instance))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    simulator.Initialize()
    plant_context = plant.GetMyContextFromRoot(simulator.get_context())

    def com_height() -> float:
        return float(plant.CalcCenterOfMassPositionInWorld(plant_context, [instance])[2])

    z0 = com_height()
    wall = cpu = 0.0
    for k in range(1, CHECKS_PER_RUN + 1):
        start, start_cpu = time.perf_counter(), time.process_time()
        simulator.AdvanceTo(duration * k / CHECKS_PER_RUN)
        wall += time.perf_counter() - start
        cpu += time.process_time() - start_cpu
        if com_height() < STOOD_HEIGHT_FRACTION * z0:
            raise RuntimeError(f"floor: the robot fell by t = {duration * k / CHECKS_PER_RUN}"
                               f" s (CoM {com_height():.3f} m, initially {z0:.3f} m)")
    return wall / duration, cpu / duration


def full_run(path: Path, duration: float, period: float) -> tuple[float, float]:
    """(wall s per simulated s of ``hyon run``'s simulation, as its report
    gives it; CPU s of the whole call) with the controller at ``period``."""
    scenario = load_scenario(path, f"{{duration: {duration}, controller: {{period: {period}}}}}")
    start_cpu = time.process_time()
    result = run(scenario=scenario, base_dir=path.resolve().parent, where=str(path),
                 progress=False)
    cpu = time.process_time() - start_cpu
    if result.report["fell"]:
        raise RuntimeError(f"full diagram at {period} s: the robot fell "
                           f"({result.report['fall_reason']})")
    return result.report["wall_time_s"] / result.report["sim_time_s"], cpu


def full_seconds(path: Path, duration: float, short: float,
                 period: float) -> tuple[float, float]:
    """(wall, CPU) s per simulated s of the full diagram at ``period``."""
    wall, cpu_long = full_run(path, duration, period)
    _, cpu_short = full_run(path, short, period)
    return wall, (cpu_long - cpu_short) / (duration - short)


def spread(values: list[float]) -> str:
    return f"{np.median(values):.3f} [{min(values):.3f}-{max(values):.3f}]"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=str(ROOT / "scenarios" / "stand.yaml"))
    parser.add_argument("--duration", type=float, default=3.0,
                        help="simulated seconds per run")
    parser.add_argument("--short", type=float, default=0.5,
                        help="simulated seconds of the short run the CPU time subtracts")
    parser.add_argument("--repeats", type=int, default=5, help="runs of each (at least 3)")
    args = parser.parse_args()
    if args.repeats < 3:
        parser.error("--repeats must be at least 3")
    if not 0.0 < args.short < args.duration:
        parser.error("--short must be positive and below --duration")
    path = Path(args.scenario)

    print(f"machine: {cpu_model()}, {len(os.sched_getaffinity(0))} cores, "
          f"Python {platform.python_version()}, load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"scenario: {path.name}, {args.duration:g} s simulated per run, "
          f"{args.repeats} interleaved runs each")
    floor, full_1, full_2 = [], [], []
    for _ in range(args.repeats):
        floor.append(floor_seconds(path, args.duration))
        full_1.append(full_seconds(path, args.duration, args.short, 0.001))
        full_2.append(full_seconds(path, args.duration, args.short, 0.002))
    for k, clock in enumerate(("wall", "CPU")):
        f, a, b = ([run_[k] for run_ in runs] for runs in (floor, full_1, full_2))
        print(f"\n{clock} s per simulated s, median [min-max]")
        print(f"  floor (C++ joint PD, stood throughout)  {spread(f)}")
        print(f"  full diagram, controller at 1 ms        {spread(a)}")
        print(f"  full diagram, controller at 2 ms        {spread(b)}")
        # Ratios within each round (the same load), then their median and spread.
        print(f"x floor in {clock} time (per round), median [min-max]")
        print(f"  controller at 1 ms  {spread([x / y for x, y in zip(a, f, strict=True)])}")
        print(f"  controller at 2 ms  {spread([x / y for x, y in zip(b, f, strict=True)])}")


if __name__ == "__main__":
    main()
