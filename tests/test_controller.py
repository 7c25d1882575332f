"""The controller Diagram alone, on fixed inputs: no simulated plant, no
Simulator. Its output is the stages' pure numpy laws chained by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable

import systems.allocation.allocator
import systems.balancer
import systems.cop_clamp
import systems.torque_mapping
from hyon.model.loader import add_robot, finalize_robot
from hyon.sim.catalogue import TELEMETRY
from hyon.sim.controller import make_controller
from hyon.sim.support import point_allocation_settings
from systems.allocation.allocator import allocate
from systems.balancer import balancer_user_force, support_center
from systems.cop_clamp import desired_gaf_and_cop
from systems.kinematics import multi_contact_jacobian
from systems.torque_mapping import contact_torques
from tests.conftest import SCENARIOS, scenario

LAWS = ("balancer", "cop_clamp", "allocator", "torque_mapping")  # one call each per tick


@pytest.fixture(scope="module")
def stand():
    """The stand scenario's controller, and the robot as a bare (unsimulated)
    MultibodyPlant loads it."""
    sc = scenario("stand.yaml")
    plant = MultibodyPlant(0.0)
    instance = add_robot(plant, sc.robot, SCENARIOS, "stand.yaml")
    plant.Finalize()
    robot = finalize_robot(plant, sc.robot, instance, "stand.yaml", sc.controller)
    return sc, plant, robot, make_controller(sc, robot, SCENARIOS, "stand.yaml")


def standing_state(plant: MultibodyPlant) -> np.ndarray:
    """The initial posture, the CoM a little off the support centre and
    moving, so that every term of every law is non-zero."""
    x = plant.GetPositionsAndVelocities(plant.CreateDefaultContext()).copy()
    nq = plant.num_positions()
    x[4:6] += [0.01, -0.02]  # the floating base's x, y
    x[nq:] = np.random.default_rng(1).normal(scale=0.05, size=plant.num_velocities())
    return x


def test_controller_is_its_stages_laws_chained(stand):
    sc, plant, robot, controller = stand
    context = controller.CreateDefaultContext()
    x = standing_state(plant)
    controller.get_state_input_port().FixValue(context, x)

    # P1 by hand, on the plant's own context
    ctx = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(ctx, x)
    W, kV = plant.world_frame(), JacobianWrtVariable.kV
    p_WCm = plant.CalcCenterOfMassPositionInWorld(ctx)
    J_WCm = plant.CalcJacobianCenterOfMassTranslationalVelocity(ctx, kV, W, W)
    frames = [plant.GetBodyByName(c.body).body_frame() for c in robot.contact_sets]
    p_BS = [np.asarray(c.p_BS, dtype=float).T for c in robot.contact_sets]
    p_WS = np.concatenate([plant.CalcPointsPositions(ctx, f, p, W).T
                           for f, p in zip(frames, p_BS, strict=True)])
    J_WS = np.concatenate([plant.CalcJacobianTranslationalVelocity(ctx, kV, f, p, W, W)
                           for f, p in zip(frames, p_BS, strict=True)])
    v = x[plant.num_positions():]
    joints = [plant.GetJointByName(name) for name in robot.joint_names]
    q = np.array([x[j.position_start()] for j in joints])
    qdot = np.array([v[j.velocity_start()] for j in joints])
    J_S = multi_contact_jacobian(J_WS, J_WCm, np.array([j.velocity_start() for j in joints]))

    c = sc.controller
    mass = plant.CalcTotalMass(ctx)
    f_u = balancer_user_force(p_WCm, J_WCm @ v, support_center(p_WS), mass, c.balancer.kp,
                              c.balancer.kd)  # D.7, D.8
    f_P, r_P, _ = desired_gaf_and_cop(f_u, p_WCm, p_WS, mass, plant.gravity_field()
                                      .gravity_vector(), c.cop_margin)  # P3, D.6, D.9
    weights, fixed = point_allocation_settings(sc.robot, "stand.yaml")
    f_S, kind, _ = allocate(c.allocation, p_WS, f_P, r_P, c.friction_coefficient, weights,
                            fixed)  # P5
    tau = contact_torques(J_S, f_S.reshape(-1), q, qdot, robot.damping,
                          robot.posture_stiffness, robot.q0)  # (25)

    assert abs(f_u[1]) > 1.0 and np.abs(tau).max() > 1.0  # the case is not trivial
    out = {name: controller.GetOutputPort(name).Eval(context)
           for name in ("desired_torque", "com_target_weights", *TELEMETRY)}
    assert out["desired_torque"] == pytest.approx(tau, rel=1e-9, abs=1e-9)
    assert out["contact_forces"] == pytest.approx(f_S.reshape(-1), rel=1e-9, abs=1e-9)
    assert out["desired_cop"] == pytest.approx(r_P, rel=1e-9, abs=1e-12)
    assert np.all(out["faults"] == 0.0) and len(out["faults"]) == len(controller.fault_names)
    assert out["allocation_status"][0] == kind
    assert out["allocation_status"][2] == pytest.approx(f_S[:, 2].max())
    assert np.all(out["com_target_weights"] == 1.0)
    np.testing.assert_array_equal(out["desired_moment"], np.zeros(3))  # no trunk term
    assert controller.mass == pytest.approx(mass)


def test_every_output_costs_each_law_one_call(stand, monkeypatch):
    """The fault flags and the allocation status ride in the stages' main
    outputs: reading every port computes each law once."""
    _, plant, _, controller = stand
    calls = dict.fromkeys(LAWS, 0)

    def counting(law, stage: str):
        def counted(*args):
            calls[stage] += 1
            return law(*args)
        return counted

    for stage, module, name in (("balancer", systems.balancer, "balancer_user_force"),
                                ("cop_clamp", systems.cop_clamp, "clamp_signals"),
                                ("allocator", systems.allocation.allocator, "allocate"),
                                ("torque_mapping", systems.torque_mapping, "contact_torques")):
        monkeypatch.setattr(module, name, counting(getattr(module, name), stage))
    context = controller.CreateDefaultContext()
    controller.get_state_input_port().FixValue(context, standing_state(plant))
    for name in ("desired_torque", *TELEMETRY, "faults", "desired_torque"):
        controller.GetOutputPort(name).Eval(context)
    assert calls == dict.fromkeys(LAWS, 1)


def test_non_finite_state_is_flagged_and_the_command_stays_finite(stand):
    _, plant, _, controller = stand
    context = controller.CreateDefaultContext()
    x = standing_state(plant)
    x[-1] = math.nan
    controller.get_state_input_port().FixValue(context, x)
    for i in range(controller.num_output_ports()):
        assert np.all(np.isfinite(controller.get_output_port(i).Eval(context)))
    assert controller.get_faults_output_port().Eval(context)[0] == 1.0  # kinematics
