"""A trunk-orientation term: a rotational spring-damper on one chosen body.

Beyond the paper (whose controller commands a force at the CoP and leaves
every moment to chance), after Ott, Roa and Hirzinger's balance control with
a trunk-orientation moment. The moment wanted on the chosen body B is

    M_B = -I_B (K_R e_R + K_W w_WB),     e_R = log(R_WB R_WB0^T)

with I_B the composite rotational inertia (B and every body outboard of it)
about its CoM in the initial posture, expressed in W, and the gains K_R
(1/s^2) and K_W (1/s) numeric parameters of the Context. In the GAF sign
convention (forces and moments the robot applies to the ground) the stage
puts out the desired ground-applied moment N = -M_B about the CoM.

What the contact forces can reach: with J_S = d(r_S - r_C)/dq the column of a
joint between the base and B is -J_C,j, so its contact torque is
-J_C,j^T f_P however f_P is distributed. The moment therefore reaches the
whole robot through the contact wrench (the CoP clamp shifts the CoP by
N's roll and pitch, the allocation's yaw row carries N_z) and the joints
between the base and B through B's angular-velocity Jacobian,

    tau_B = J_wB^T M_B = -J_wB^T N,

so that the bodies inboard of B receive the external moment and give it
through those joints to B: the net moment on them is zero.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable, ModelInstanceIndex
from pydrake.systems.framework import (
    BasicVector,
    InputPort,
    LeafSystem,
    OutputPort,
    ValueProducer,
)

from systems.leaf_utils import GainStage, all_finite, check_robot_only, declare_signals_output


def rotation_error(R_WB: np.ndarray, R_WB0: np.ndarray) -> np.ndarray:
    """e_R: the rotation vector (axis times angle, in W) taking R_WB0 to R_WB."""
    aa = RotationMatrix(R_WB @ R_WB0.T).ToAngleAxis()
    return aa.axis() * aa.angle()


def trunk_moment(R_WB: np.ndarray, R_WB0: np.ndarray, w_WB: np.ndarray, I_W: np.ndarray,
                 kp: float, kd: float) -> np.ndarray:
    """N = I_B (K_R e_R + K_W w_WB): the ground-applied moment (GAF sign) whose
    reaction -N on the robot turns B back to R_WB0 (module doc)."""
    return I_W @ (kp * rotation_error(R_WB, R_WB0) + kd * w_WB)


def trunk_joint_torques(J_wB: np.ndarray, N: np.ndarray) -> np.ndarray:
    """tau_B = -J_wB^T N: the joints between the base and B apply -N to B."""
    return -(J_wB.T @ N)


def composite_inertia(plant: MultibodyPlant, context, body_name: str,
                      instance: ModelInstanceIndex) -> np.ndarray:
    """The rotational inertia (3 x 3, in W, about their CoM) of ``body_name``
    and every body outboard of it, in ``context``'s configuration."""
    body = plant.GetBodyByName(body_name, instance)
    if body.is_floating_base_body():
        bodies = list(plant.GetBodyIndices(instance))
    else:
        joint = next(plant.get_joint(j) for j in plant.GetJointIndices(instance)
                     if plant.get_joint(j).child_body().index() == body.index())
        bodies = list(plant.GetBodiesKinematicallyAffectedBy([joint.index()]))
    W = plant.world_frame()
    M_WWo_W = plant.CalcSpatialInertia(context, W, bodies)
    M_WScm_W = M_WWo_W.Shift(M_WWo_W.get_com())
    return M_WScm_W.CalcRotationalInertia().CopyToFullMatrix3()


class TrunkOrientationLaw(LeafSystem):
    """The law: input ``state`` [q; v] of the robot; output ``signals`` =
    [N (3); tau_B (n); e_R (3); w_WB (3); J_wB (3 n, row-major); fault (1)].
    Parameters: the gains [K_R (1/s^2), K_W (1/s)]. The controller plant's Context
    lives in a cache entry."""

    def __init__(self, plant: MultibodyPlant, instance: ModelInstanceIndex, body_name: str,
                 kp: float, kd: float):
        super().__init__()
        check_robot_only(plant, instance)
        self._plant = plant
        plant_context = plant.CreateDefaultContext()  # the initial posture
        self._body = plant.GetBodyByName(body_name, instance)
        self.R_WB0 = self._body.EvalPoseInWorld(plant_context).rotation().matrix()
        self.I_W = composite_inertia(plant, plant_context, body_name, instance)
        joints = [plant.get_joint_actuator(i).joint()
                  for i in plant.GetJointActuatorIndices(instance)]
        self._v_index = np.array([j.velocity_start() for j in joints], dtype=int)
        n = len(joints)
        self.num_joints = n
        self.gains_index = self.DeclareNumericParameter(BasicVector([kp, kd]))
        nx = plant.num_positions(instance) + plant.num_velocities(instance)
        self._state = self.DeclareVectorInputPort("state", nx)
        self._plant_context = self.DeclareCacheEntry(
            description="controller_plant_context",
            value_producer=ValueProducer(allocate=AbstractValue.Make(plant_context).Clone,
                                         calc=lambda context, value: None),
            prerequisites_of_calc={self.nothing_ticket()})
        size = 3 + n + 6 + 3 * n + 1
        self._safe = np.zeros(size)
        self._safe[-1] = 1.0  # no moment, no torque; fault
        declare_signals_output(self, size, self._calc)

    def _calc(self, context) -> np.ndarray:
        x = self._state.Eval(context)
        if not all_finite(x):
            return self._safe
        plant, W = self._plant, self._plant.world_frame()
        ctx = self._plant_context.Eval(context)
        plant.SetPositionsAndVelocities(ctx, x)
        R_WB = self._body.EvalPoseInWorld(ctx).rotation().matrix()
        w_WB = self._body.EvalSpatialVelocityInWorld(ctx).rotational()
        J_wB = plant.CalcJacobianAngularVelocity(
            ctx, JacobianWrtVariable.kV, self._body.body_frame(), W, W)[:, self._v_index]
        kp, kd = context.get_numeric_parameter(self.gains_index).value()
        e_R = rotation_error(R_WB, self.R_WB0)
        N = self.I_W @ (kp * e_R + kd * w_WB)  # trunk_moment, e_R computed once
        return np.concatenate([N, trunk_joint_torques(J_wB, N), e_R, w_WB, J_wB.reshape(-1),
                               [0.0]])


class TrunkOrientation(GainStage):
    """Input ``state``; outputs ``desired_moment`` N (3, ground-applied, about
    the CoM), ``trunk_torque`` tau_B (n, actuator order), ``trunk_lean``
    [e_R; w_WB] (6), ``trunk_jacobian`` J_wB (3 x n row-major) and ``fault``. The
    gains are numeric parameters of the law's Context (``get_gains``,
    ``set_gains``); ``kp``, ``kd`` are in 1/s^2 and 1/s, scaled by the
    body's composite rotational inertia ``I_W``."""

    def __init__(self, plant: MultibodyPlant, instance: ModelInstanceIndex, body_name: str,
                 kp: float, kd: float):
        law = TrunkOrientationLaw(plant, instance, body_name, kp, kd)
        n = law.num_joints
        super().__init__("trunk_orientation_law", law,
                         {"desired_moment": 3, "trunk_torque": n, "trunk_lean": 6,
                          "trunk_jacobian": 3 * n, "fault": 1})
        self.I_W = law.I_W
        self.R_WB0 = law.R_WB0

    def get_state_input_port(self) -> InputPort:
        return self.GetInputPort("state")

    def get_desired_moment_output_port(self) -> OutputPort:
        return self.GetOutputPort("desired_moment")

    def get_trunk_torque_output_port(self) -> OutputPort:
        return self.GetOutputPort("trunk_torque")

    def get_trunk_lean_output_port(self) -> OutputPort:
        return self.GetOutputPort("trunk_lean")

    def get_trunk_jacobian_output_port(self) -> OutputPort:
        return self.GetOutputPort("trunk_jacobian")

    def get_fault_output_port(self) -> OutputPort:
        return self.GetOutputPort("fault")
