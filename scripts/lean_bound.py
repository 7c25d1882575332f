"""The most a lean budget can add to the recovered push impulse.

    python scripts/lean_bound.py SCENARIO.yaml JOINT [JOINT ...] [--lean RAD] [--rate RAD_S]

With the CoP held at the support's edge, the linear inverted pendulum with a
rate of change of angular momentum L about the CoM (pitch or roll) is

    xddot = omega^2 (x - p) - Ldot / (m h),     omega^2 = g / h

and it can still be stopped while its capture point x + xdot / omega,
against the edge p, stays within

    int_0^inf e^(-omega t) Ldot / (m h omega) dt = (I omega / (m h)) int_0^inf e^(-omega t) theta dt

for L = I thetadot, theta(0) = 0 (two integrations by parts): a lean theta(t)
of a body with the effective centroidal inertia I. The impulse m omega times
that is largest for the lean taken at once and held until the robot is
recovered (and given back later with the CoP off the edge):
I omega^3 theta_max / g; at most max_rate fast (a ramp over T = theta_max /
max_rate) it is that times (1 - e^-x (1 + x)) / x + e^-x, x = omega T.

For each JOINT (a revolute joint of the scenario's robot) the body turned is
everything outboard of it; for ~JOINT,JOINT,... (e.g. both hips' pitch
joints) everything not outboard of any of them, turned about the first's axis
through their mean position; with m_B its mass, d its CoM's distance from the
joint's axis, I_a its rotational inertia about its CoM along the axis, all in
the initial posture, and the rest of the robot left free to move so that the
CoM stays put, I = I_a + m_B (m - m_B) / m d^2. The CoM height h is the
recovery map's (the CoM over the mean contact-point height). Prints, per
joint, I, the bound at once and with the rate limit, in N s.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
from pydrake.multibody.tree import BodyIndex

from hyon.commands.recovery_map import geometry_of
from hyon.scenario.errors import ScenarioError
from hyon.scenario.loading import load_scenario
from hyon.sim.build import make_assembly


def ramp_factor(x: float) -> float:
    """(omega int e^(-omega t) theta dt) / theta_max for a ramp over x / omega, then held."""
    return (1.0 - math.exp(-x) * (1.0 + x)) / x + math.exp(-x) if x > 0.0 else 1.0


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("scenario")
    parser.add_argument("joints", nargs="+")
    parser.add_argument("--lean", type=float, default=0.3, help="max lean [rad]")
    parser.add_argument("--rate", type=float, default=2.0, help="max lean rate [rad/s]")
    args = parser.parse_args(argv)
    if not (0.0 < args.lean < math.inf and 0.0 < args.rate < math.inf):
        print(f"lean_bound: --lean ({args.lean}) and --rate ({args.rate}) must be positive "
              "and finite", file=sys.stderr)
        return 2

    try:
        scenario = load_scenario(args.scenario)
        base_dir = Path(args.scenario).resolve().parent
        station = make_assembly(scenario, base_dir, args.scenario)
        geometry = geometry_of(station, args.scenario)
    except ScenarioError as error:
        print(f"lean_bound: {error}", file=sys.stderr)
        return 2
    plant = station.controller_plant
    revolute = sorted(plant.get_joint(j).name() for j in plant.GetJointIndices()
                      if plant.get_joint(j).type_name() == "revolute")
    unknown = [n for a in args.joints for n in a.lstrip("~").split(",") if n not in revolute]
    if unknown:
        print(f"lean_bound: {unknown[0]!r} is not a revolute joint of {args.scenario}; "
              f"valid: {', '.join(revolute)}", file=sys.stderr)
        return 2
    omega, g = geometry.omega, geometry.gravity
    context = plant.CreateDefaultContext()
    W = plant.world_frame()
    m = geometry.mass
    print(f"m = {m:.1f} kg, h = {geometry.height:.3f} m, omega = {omega:.3f} 1/s, "
          f"lean {args.lean} rad at most {args.rate} rad/s")
    everything = {BodyIndex(i) for i in range(plant.num_bodies())} - {
        plant.world_body().index()}
    for name in args.joints:
        joints = [plant.GetJointByName(n) for n in name.lstrip("~").split(",")]
        outboard = set(plant.GetBodiesKinematicallyAffectedBy([j.index() for j in joints]))
        bodies = sorted(everything - outboard) if name.startswith("~") else sorted(outboard)
        joint = joints[0]
        M = plant.CalcSpatialInertia(context, W, bodies)
        m_B, p_WBcm = M.get_mass(), M.get_com()
        I_cm = M.Shift(p_WBcm).CalcRotationalInertia().CopyToFullMatrix3()
        X_WJ = joint.frame_on_parent().CalcPoseInWorld(context)
        a = X_WJ.rotation().matrix() @ joint.revolute_axis()
        pivot = np.mean([j.frame_on_parent().CalcPoseInWorld(context).translation()
                         for j in joints], axis=0)
        r = p_WBcm - pivot
        d2 = float(r @ r - (r @ a) ** 2)
        I_eff = float(a @ I_cm @ a) + m_B * (m - m_B) / m * d2
        at_once = I_eff * omega ** 3 * args.lean / g
        ramped = at_once * ramp_factor(omega * args.lean / args.rate)
        print(f"{name}: outboard {m_B:.1f} kg, d = {math.sqrt(d2):.3f} m, "
              f"I_a = {float(a @ I_cm @ a):.2f}, I = {I_eff:.2f} kg m^2; "
              f"bound {at_once:.2f} N s at once, {ramped:.2f} N s at {args.rate} rad/s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
