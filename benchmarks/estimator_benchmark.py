"""Cost of one state-estimator tick against the kinematics stage's.

    PYTHONPATH=$PWD .venv/bin/python benchmarks/estimator_benchmark.py \
        [--scenario scenarios/stand.yaml] [--ticks 5000]

Each tick gives the estimator new inputs (the scenario's standing posture,
its joints perturbed by 1e-4 rad and moving, both feet in stance, the IMU
on the floating base), times one Eval of its ``state`` output (everything
it computes, in one call into Python) and then applies its update, so that
the discrete state changes every tick as it does in a run. The kinematics
stage (ContactKinematics) is timed alike on the same states, as the
reference of one Python stage of the controller. Prints the medians and the
10th and 90th percentiles in microseconds of wall time.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hyon.model.loader import add_robot, finalize_robot  # noqa: E402
from hyon.scenario.loading import load_scenario  # noqa: E402
from systems.estimation.estimator import StateEstimator  # noqa: E402
from systems.kinematics import ContactKinematics  # noqa: E402


def percentiles(seconds: list[float]) -> str:
    p10, p50, p90 = np.percentile(np.array(seconds) * 1e6, [10, 50, 90])
    return f"median {p50:6.1f} us  (p10 {p10:6.1f}, p90 {p90:6.1f})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "stand.yaml")
    parser.add_argument("--ticks", type=int, default=5000)
    args = parser.parse_args()
    scenario = load_scenario(args.scenario, "{}")
    plant = MultibodyPlant(0.0)
    instance = add_robot(plant, scenario.robot, args.scenario.parent, str(args.scenario),
                         notes=False)
    plant.Finalize()
    robot = finalize_robot(plant, scenario.robot, instance, str(args.scenario))
    period = scenario.controller.period
    base = scenario.robot.floating_base
    estimator = StateEstimator(plant, instance, base, base, RigidTransform(),
                               robot.contact_sets, period)
    kinematics = ContactKinematics(plant, instance, robot.contact_sets)
    est_context, kin_context = estimator.CreateDefaultContext(), kinematics.CreateDefaultContext()

    rng = np.random.default_rng(0)
    x0 = plant.GetPositionsAndVelocities(plant.CreateDefaultContext(), instance)
    n, nq = estimator.num_joints, plant.num_positions(instance)
    joints_q = [plant.GetJointByName(j, instance).position_start() for j in robot.joint_names]
    joints_v = [nq + plant.GetJointByName(j, instance).velocity_start()
                for j in robot.joint_names]
    g = plant.gravity_field().gravity_vector()
    fixed = {"imu_attitude": x0[:4], "imu_angular_velocity": np.zeros(3),
             "imu_linear_acceleration": -g, "stance_weights": np.ones(estimator.num_contacts)}
    for name, value in fixed.items():
        estimator.GetInputPort(name).FixValue(est_context, value)
    states = []
    for _ in range(64):
        x = x0.copy()
        x[joints_q] += rng.normal(scale=1e-4, size=n)
        x[joints_v] = rng.normal(scale=0.05, size=n)
        states.append(x)

    est_port = estimator.get_state_output_port()
    kin_port = kinematics.get_com_position_output_port()
    est_times, kin_times = [], []
    for k in range(args.ticks):
        x = states[k % len(states)]
        est_context.SetTime(k * period)
        estimator.get_joint_positions_input_port().FixValue(est_context, x[joints_q])
        estimator.get_joint_velocities_input_port().FixValue(est_context, x[joints_v])
        kinematics.get_state_input_port().FixValue(kin_context, x)
        start = time.perf_counter()
        est_port.Eval(est_context)
        est_times.append(time.perf_counter() - start)
        start = time.perf_counter()
        kin_port.Eval(kin_context)
        kin_times.append(time.perf_counter() - start)
        est_context.SetDiscreteState(estimator.EvalUniquePeriodicDiscreteUpdate(est_context))
    faults = estimator.get_fault_output_port().Eval(est_context)[0]
    print(f"{args.scenario.name}: {n} joints, {estimator.num_contacts} contact points, "
          f"{args.ticks} ticks (last fault flag {faults:g})")
    print(f"state estimator  {percentiles(est_times)}")
    print(f"kinematics       {percentiles(kin_times)}")


if __name__ == "__main__":
    main()
