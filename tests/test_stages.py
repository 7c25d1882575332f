"""Each stage as a LeafSystem: inputs fixed on named ports, outputs evaluated
on named ports, compared with physics or with the stage's law."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from systems.balancer import Balancer
from systems.cop_clamp import CopClamp
from systems.plant.pushes import PushSchedule, PushSource
from tests.conftest import fixed, out

MASS = 93.7
G = np.array([0.0, 0.0, -9.81])
# Two 0.22 x 0.10 m feet, centres 0.2 m apart, soles at z = 0.
FEET = np.array([[x, y, 0.0] for y0 in (0.1, -0.1) for x in (0.15, -0.07)
                 for y in (y0 + 0.05, y0 - 0.05)])


def test_balancer_restores_toward_support_center():
    balancer = Balancer(MASS, len(FEET), kp=50.0, kd=10.0)
    center_x = FEET[:, 0].mean()
    ctx = fixed(balancer, com_position=[center_x, 0.02, 0.9], com_velocity=[0.0, 0.1, 0.0],
                contact_positions=FEET.reshape(-1), com_target_weights=np.ones(8))
    f_u = out(balancer, ctx, "user_force")
    # The robot pushes the ground toward the offset; the reaction on the CoM,
    # -f_u, restores: -f_u = -m (kp e + kd edot)   (D.7, D.8).
    assert f_u == pytest.approx([0.0, MASS * (50.0 * 0.02 + 10.0 * 0.1), 0.0], abs=1e-9)
    # aimed at the right foot (y = -0.1), the same CoM is 0.12 m to its left
    balancer.GetInputPort("com_target_weights").FixValue(ctx, [0.0] * 4 + [1.0] * 4)
    assert out(balancer, ctx, "user_force")[1] == pytest.approx(MASS * (50 * 0.12 + 10 * 0.1))
    balancer.set_gains(ctx, 0.0, 0.0)
    assert np.all(out(balancer, ctx, "user_force") == 0.0)


def test_cop_clamp_gravity_compensation_and_zmp_shift():
    clamp = CopClamp(MASS, G, len(FEET), margin=0.0)
    h = 0.9
    f_u = np.array([0.0, 20.0, 0.0])
    ctx = fixed(clamp, user_force=f_u, com_position=[0.04, 0.0, h],
                contact_positions=FEET.reshape(-1), active_contacts=np.ones(8))
    f_P = out(clamp, ctx, "desired_gaf")
    r_P = out(clamp, ctx, "desired_cop")
    assert f_P == pytest.approx(f_u + MASS * G)  # P3
    # D.6: the reaction -f_P passes through the CoM from the CoP.
    lever = np.array([0.04, 0.0, h]) - r_P
    assert np.cross(lever, -f_P) == pytest.approx(np.zeros(3), abs=1e-9)
    assert r_P[1] == pytest.approx(h * 20.0 / (MASS * 9.81))


def test_cop_clamp_scales_horizontal_force_back_to_the_boundary():
    clamp = CopClamp(MASS, G, len(FEET), margin=0.01)
    h = 0.9
    ctx = fixed(clamp, user_force=[0.0, 500.0, 0.0], com_position=[0.04, 0.05, h],
                contact_positions=FEET.reshape(-1), active_contacts=np.ones(8))
    f_P = out(clamp, ctx, "desired_gaf")
    r_P = out(clamp, ctx, "desired_cop")
    assert r_P[1] == pytest.approx(0.15 - 0.01)  # the shrunk left edge
    assert 0.0 < f_P[1] < 500.0  # D.9: reduced, same direction
    lever = np.array([0.04, 0.05, h]) - r_P
    assert np.cross(lever, -f_P) == pytest.approx(np.zeros(3), abs=1e-9)


def test_cop_clamp_com_outside_support_projects_and_drops_horizontal_force():
    clamp = CopClamp(MASS, G, len(FEET), margin=0.0)
    ctx = fixed(clamp, user_force=[0.0, 50.0, 0.0], com_position=[0.04, 0.3, 0.9],
                contact_positions=FEET.reshape(-1), active_contacts=np.ones(8))
    assert out(clamp, ctx, "desired_cop")[:2] == pytest.approx([0.04, 0.15])
    assert out(clamp, ctx, "desired_gaf")[:2] == pytest.approx([0.0, 0.0])


def test_allocator_reproduces_gaf_and_cop(stand_station):
    allocator = stand_station.stage("allocator")
    f_P = np.array([10.0, -5.0, -MASS * 9.81])
    r_P = np.array([0.05, 0.03, 0.0])
    ctx = fixed(allocator, desired_gaf=f_P, desired_cop=r_P,
                contact_positions=FEET.reshape(-1), active_contacts=np.ones(8))
    f_S = out(allocator, ctx, "contact_forces").reshape(-1, 3)
    assert f_S.sum(axis=0) == pytest.approx(f_P)
    assert (FEET[:, :2] * f_S[:, 2:]).sum(axis=0) / f_P[2] == pytest.approx(r_P[:2])


def test_torque_mapping_is_eq_25(stand_station):
    mapping = stand_station.stage("torque_mapping")
    n = len(stand_station.robot.q0)
    alpha = len(stand_station.robot.point_labels)
    rng = np.random.default_rng(0)
    J_S = rng.normal(size=(3 * alpha, n))
    f_S = rng.normal(size=3 * alpha)
    q = stand_station.robot.q0 + rng.normal(scale=0.1, size=n)
    qdot = rng.normal(size=n)
    ctx = fixed(mapping, contact_forces=f_S, contact_jacobian=J_S.reshape(-1), joint_positions=q,
                joint_velocities=qdot, active_contacts=np.ones(alpha),
                held_joints=np.zeros(n), held_angles=np.zeros(n))
    D = stand_station.robot.damping
    K = stand_station.robot.posture_stiffness
    expected = J_S.T @ f_S - D * qdot - K * (q - stand_station.robot.q0)
    assert out(mapping, ctx, "desired_torque") == pytest.approx(expected, abs=1e-12)
    # a held joint (P7) leaves the contact task for its local position servo
    held = np.zeros(n)
    held[5] = 1.0
    mapping.GetInputPort("held_joints").FixValue(ctx, held)
    mapping.GetInputPort("held_angles").FixValue(ctx, np.full(n, 0.3))
    tau = out(mapping, ctx, "desired_torque")
    kp, kd = stand_station.robot.hold_stiffness[5], stand_station.robot.hold_damping[5]
    assert tau[5] == pytest.approx(-kp * (q[5] - 0.3) - kd * qdot[5])
    assert np.delete(tau, 5) == pytest.approx(np.delete(expected, 5), abs=1e-12)


def test_pushes_are_active_only_in_their_window(stand_station):
    body = stand_station.plant.GetBodyByName("pelvis").index()
    pushes = PushSource([PushSchedule(body, np.array([0.0, 0.0, 0.1]),
                                      np.array([0.0, 40.0, 0.0]), 1.0, 0.5)], time_step=0.001)
    simulator = Simulator(pushes)
    simulator.Initialize()
    ctx = simulator.get_context()
    for t, active in [(0.99, False), (1.0, True), (1.49, True), (1.5, False)]:
        # what a plant step at t reads: the state after the events at t
        simulator.AdvanceTo(t + 1e-9)
        forces = out(pushes, ctx, "spatial_forces")
        assert len(forces) == int(active)
        assert out(pushes, ctx, "push_force") == pytest.approx([0, 40.0 * active, 0])
        if active:
            assert forces[0].body_index == body
            assert forces[0].F_Bq_W.translational() == pytest.approx([0.0, 40.0, 0.0])
            assert forces[0].p_BoBq_B == pytest.approx([0.0, 0.0, 0.1])


def test_kinematics_jacobian_matches_finite_differences(stand_station):
    """J_S = d(r_S - r_C)/dq on the joint columns (P1)."""
    kin = stand_station.stage("kinematics")
    plant = stand_station.plant
    context = plant.CreateDefaultContext()
    x = plant.GetPositionsAndVelocities(context).copy()
    ctx = fixed(kin, state=x)
    J_S = out(kin, ctx, "contact_jacobian").reshape(3 * len(stand_station.robot.point_labels), -1)
    nq = plant.num_positions()

    def relative_points(x_):
        c = fixed(kin, state=x_)
        p = out(kin, c, "contact_positions").reshape(-1, 3)
        return (p - out(kin, c, "com_position")).reshape(-1)

    eps = 1e-6
    for j, name in enumerate(stand_station.robot.joint_names):
        joint = plant.GetJointByName(name)
        xp, xm = x.copy(), x.copy()
        xp[joint.position_start()] += eps
        xm[joint.position_start()] -= eps
        column = (relative_points(xp) - relative_points(xm)) / (2 * eps)
        assert J_S[:, j] == pytest.approx(column, abs=1e-7), name
    # and the joint velocities come out in actuator order
    v = np.zeros(plant.num_velocities())
    v[plant.GetJointByName(stand_station.robot.joint_names[3]).velocity_start()] = 1.5
    c = fixed(kin, state=np.concatenate([x[:nq], v]))
    assert out(kin, c, "joint_velocities")[3] == 1.5


def test_support_digests_are_not_recomputed_as_time_advances(stand_station):
    """The stages digest their support-phase inputs (active set, CoM target
    weights, held joints) once per change of those inputs; a source whose
    output depended on time would make them recompute every tick."""
    diagram = stand_station.diagram
    context = diagram.CreateDefaultContext()
    digests = {"balancer": "normalised_target_weights", "cop_clamp": "active_set",
               "allocator": "active_settings", "torque_mapping": "held_split"}
    entries = {}
    for stage, description in digests.items():
        system = stand_station.stage(stage).law
        entries[stage] = next(entry for entry in _cache_entries(system)
                              if entry.description() == description)
    torque = stand_station.stage("torque_mapping").get_desired_torque_output_port()
    torque.Eval(stand_station.stage("torque_mapping").GetMyContextFromRoot(context))
    context.SetTime(0.5)
    for stage, entry in entries.items():
        system_context = stand_station.stage(stage).law.GetMyContextFromRoot(context)
        assert not entry.is_out_of_date(system_context), stage


def _cache_entries(system):
    from pydrake.systems.framework import CacheIndex
    i = 0
    while True:
        try:
            yield system.get_cache_entry(CacheIndex(i))
        except (IndexError, RuntimeError):
            return
        i += 1
