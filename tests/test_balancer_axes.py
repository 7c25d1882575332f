"""The balancer's gains per world axis (controller.balancer.kp_scale,
kd_scale): K_P = kp diag(kp_scale), K_D = kd diag(kd_scale) in D.7-D.8, the
scalar law where the scales are one."""

from __future__ import annotations

import numpy as np
import pytest

from systems.balancer import Balancer, balancer_user_force

P_WCM = np.array([0.012, -0.007, 0.8])
V_WCM = np.array([0.3, -0.2, 0.01])
TARGET = np.array([0.002, 0.001])
MASS, KP, KD = 33.3, 50.0, 10.0


def test_unit_scale_is_the_scalar_law_bit_for_bit():
    e = P_WCM[:2] - TARGET
    scalar = MASS * (KP * e + KD * V_WCM[:2])
    f_u = balancer_user_force(P_WCM, V_WCM, TARGET, MASS, KP, KD, (1.0, 1.0, 1.0, 1.0))
    assert f_u.tolist() == [*scalar.tolist(), 0.0]
    assert f_u.tolist() == balancer_user_force(P_WCM, V_WCM, TARGET, MASS, KP, KD).tolist()


def test_each_axis_gets_its_own_gains():
    f_u = balancer_user_force(P_WCM, V_WCM, TARGET, MASS, KP, KD, (20.0, 2.0, 9.6, 0.5))
    e = P_WCM[:2] - TARGET
    assert f_u[0] == pytest.approx(MASS * (1000.0 * e[0] + 96.0 * V_WCM[0]), rel=1e-15)
    assert f_u[1] == pytest.approx(MASS * (100.0 * e[1] + 5.0 * V_WCM[1]), rel=1e-15)
    assert f_u[2] == 0.0


def test_the_stage_applies_the_scale_and_keeps_kd_live():
    points = np.array([[0.1, 0.1, 0.0], [0.1, -0.1, 0.0], [-0.1, 0.1, 0.0], [-0.1, -0.1, 0.0]])
    stage = Balancer(MASS, 4, KP, KD, scale=(20.0, 1.0, 9.6, 1.0))
    context = stage.CreateDefaultContext()
    stage.get_com_position_input_port().FixValue(context, P_WCM)
    stage.get_com_velocity_input_port().FixValue(context, V_WCM)
    stage.get_contact_positions_input_port().FixValue(context, points.reshape(-1))
    stage.GetInputPort("com_target_weights").FixValue(context, np.ones(4))
    center = points.mean(axis=0)[:2]
    f_u = stage.GetOutputPort("user_force").Eval(context)
    scale = (20.0, 1.0, 9.6, 1.0)
    np.testing.assert_allclose(
        f_u, balancer_user_force(P_WCM, V_WCM, center, MASS, KP, KD, scale), rtol=1e-14)
    stage.set_gains(context, KP, 2.0 * KD)  # the live slider scales both axes
    f_u = stage.GetOutputPort("user_force").Eval(context)
    np.testing.assert_allclose(
        f_u, balancer_user_force(P_WCM, V_WCM, center, MASS, KP, 2.0 * KD, scale), rtol=1e-14)
