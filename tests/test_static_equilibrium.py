"""The stages against Drake itself: in a standing posture, the torques from
the stages and the contact forces they ask for satisfy the plant's full
floating-base static equilibrium, base rows included:

    g(q) + B tau + J_p^T lambda = 0,      lambda = -f_S (ground reactions)
"""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.multibody.tree import JacobianWrtVariable


def stage_torques_and_forces(station, plant_context):
    """Evaluates the stages one by one on their own contexts, with f_u = 0,
    no damping and no posture stiffness: the pure gravity-compensating map."""
    x = station.plant.GetPositionsAndVelocities(plant_context, station.robot.instance)
    kin = station.stage("kinematics")
    kin_ctx = kin.CreateDefaultContext()
    kin.get_state_input_port().FixValue(kin_ctx, x)
    com = kin.get_com_position_output_port().Eval(kin_ctx)
    p_WS = kin.get_contact_positions_output_port().Eval(kin_ctx)

    clamp = station.stage("cop_clamp")
    clamp_ctx = clamp.CreateDefaultContext()
    clamp.get_user_force_input_port().FixValue(clamp_ctx, np.zeros(3))
    clamp.get_com_position_input_port().FixValue(clamp_ctx, com)
    clamp.get_contact_positions_input_port().FixValue(clamp_ctx, p_WS)
    alpha = len(p_WS) // 3
    clamp.get_active_contacts_input_port().FixValue(clamp_ctx, np.ones(alpha))

    alloc = station.stage("allocator")
    alloc_ctx = alloc.CreateDefaultContext()
    alloc.get_desired_gaf_input_port().FixValue(
        alloc_ctx, clamp.get_desired_gaf_output_port().Eval(clamp_ctx))
    alloc.get_desired_cop_input_port().FixValue(
        alloc_ctx, clamp.get_desired_cop_output_port().Eval(clamp_ctx))
    alloc.get_contact_positions_input_port().FixValue(alloc_ctx, p_WS)
    alloc.get_active_contacts_input_port().FixValue(alloc_ctx, np.ones(alpha))
    f_S = alloc.get_contact_forces_output_port().Eval(alloc_ctx)

    mapping = station.stage("torque_mapping")
    map_ctx = mapping.CreateDefaultContext()
    n = kin.num_joints
    mapping.set_damping(map_ctx, np.zeros(n))
    mapping.set_posture_stiffness(map_ctx, np.zeros(n))
    mapping.get_contact_forces_input_port().FixValue(map_ctx, f_S)
    mapping.get_contact_jacobian_input_port().FixValue(
        map_ctx, kin.get_contact_jacobian_output_port().Eval(kin_ctx))
    mapping.get_joint_positions_input_port().FixValue(
        map_ctx, kin.get_joint_positions_output_port().Eval(kin_ctx))
    mapping.get_joint_velocities_input_port().FixValue(map_ctx, np.zeros(n))
    mapping.get_active_contacts_input_port().FixValue(map_ctx, np.ones(alpha))
    mapping.get_held_joints_input_port().FixValue(map_ctx, np.zeros(n))
    mapping.get_held_angles_input_port().FixValue(map_ctx, np.zeros(n))
    tau = mapping.get_desired_torque_output_port().Eval(map_ctx)
    return tau, f_S.reshape(-1, 3)


@pytest.mark.parametrize("posture", ["initial", "crouched_and_twisted"])
def test_stage_torques_hold_static_equilibrium(stand_station, posture):
    station = stand_station
    plant = station.plant
    context = plant.CreateDefaultContext()
    if posture == "crouched_and_twisted":
        # A different posture, feet still flat: deeper knee bend, torso and
        # arms moved, neck turned. Equilibrium must hold in any posture.
        for name, angle in {"l_hip_flexion": -0.4, "l_knee": 0.8, "l_ankle_flexion": -0.4,
                            "r_hip_flexion": -0.3, "r_knee": 0.6, "r_ankle_flexion": -0.3,
                            "torso_rotation": 0.2, "torso_flexion": 0.1,
                            "l_shoulder_flexion": -0.7, "neck_rotation": 0.4}.items():
            plant.GetJointByName(name).set_angle(context, angle)
    tau, f_S = stage_torques_and_forces(station, context)
    assert np.all(f_S[:, 2] < 0.0), "standing centrally, every point pushes"

    g = plant.CalcGravityGeneralizedForces(context)
    B = plant.MakeActuationMatrix()
    residual = g + B @ tau
    W = plant.world_frame()
    row = 0
    for contact in station.robot.contact_sets:
        frame = plant.GetBodyByName(contact.body).body_frame()
        J_p = plant.CalcJacobianTranslationalVelocity(
            context, JacobianWrtVariable.kV, frame, contact.p_BS.T, W, W)
        k = len(contact.p_BS)
        residual += J_p.T @ (-f_S[row:row + k].reshape(-1))
        row += k
    assert np.abs(residual).max() < 1e-9, np.abs(residual).max()
    # The ground reactions carry exactly the robot's weight.
    weight = station.mass * 9.81
    assert -f_S[:, 2].sum() == pytest.approx(weight, rel=1e-12)
