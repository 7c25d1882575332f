"""Contact points from a foot's own collision geometry (hyon.model.feet)."""

from __future__ import annotations

import numpy as np
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.framework import DiagramBuilder

from hyon.model.feet import sole_points

FOOT_URDF = """<?xml version="1.0"?>
<robot name="feet">
  <link name="box_foot">
    {inertial}
    <collision><origin xyz="0.03 0 -0.04" rpy="0 0 0"/>
      <geometry><box size="0.2 0.1 0.02"/></geometry></collision>
  </link>
  <link name="sphere_foot">
    {inertial}
    {spheres}
    <collision><origin xyz="0 0 0.05"/><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <link name="mesh_foot">
    {inertial}
    <visual><geometry><box size="0.1 0.1 0.1"/></geometry></visual>
  </link>
</robot>
"""
INERTIAL = ('<inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01"'
            ' ixy="0" ixz="0" iyz="0"/></inertial>')
CORNERS = [(0.12, 0.03), (0.12, -0.03), (-0.05, 0.025), (-0.05, -0.025)]


def _plant(tmp_path):
    spheres = "".join(f'<collision><origin xyz="{x} {y} -0.03"/><geometry><sphere radius="0.005"/>'
                      "</geometry></collision>" for x, y in CORNERS)
    path = tmp_path / "feet.urdf"
    path.write_text(FOOT_URDF.format(spheres=spheres, inertial=INERTIAL))
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(MultibodyPlantConfig(time_step=0.001), builder)
    Parser(plant).AddModels(str(path))
    return plant, scene_graph.model_inspector()


def test_a_box_sole_gives_its_four_bottom_corners(tmp_path):
    plant, inspector = _plant(tmp_path)
    p_BS = sole_points(plant, plant.GetBodyByName("box_foot"), inspector)
    expected = np.array([[0.13, 0.05, -0.05], [0.13, -0.05, -0.05],
                         [-0.07, 0.05, -0.05], [-0.07, -0.05, -0.05]])
    np.testing.assert_allclose(p_BS, expected, atol=1e-12)


def test_corner_spheres_give_their_lowest_points_and_not_the_higher_sphere(tmp_path):
    plant, inspector = _plant(tmp_path)
    p_BS = sole_points(plant, plant.GetBodyByName("sphere_foot"), inspector)
    expected = np.array([[x, y, -0.035] for x, y in CORNERS])
    np.testing.assert_allclose(p_BS, expected, atol=1e-12)


def test_a_body_without_primitive_collision_gives_none(tmp_path):
    plant, inspector = _plant(tmp_path)
    assert sole_points(plant, plant.GetBodyByName("mesh_foot"), inspector) is None


def test_the_down_direction_picks_another_face(tmp_path):
    plant, inspector = _plant(tmp_path)
    p_BS = sole_points(plant, plant.GetBodyByName("box_foot"), inspector, down_B=[1.0, 0, 0])
    assert p_BS.shape == (4, 3)
    np.testing.assert_allclose(p_BS[:, 0], 0.13, atol=1e-12)
