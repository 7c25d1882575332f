"""Bring your own robot: everything robot-specific comes from the scenario.

- the shipped URDF rewritten as a user might have it: collision meshes Drake
  cannot load and no actuators declared;
- a different, smaller biped written in SDFormat, with its own names;
- nothing in systems/ names a body or joint of the shipped model.
"""

from __future__ import annotations

import re
import textwrap
from pathlib import Path

import yaml

from hyon.scenario.loading import load_scenario
from hyon.sim.run import run
from tests.conftest import ROOT, SCENARIOS

SHIPPED_URDF = ROOT / "models" / "hyon_humanoid" / "hyon_humanoid.urdf"


def user_urdf(tmp_path: Path) -> Path:
    """The shipped model with unloadable collision meshes and no transmissions."""
    text = SHIPPED_URDF.read_text()
    text = re.sub(r"<collision[^>]*>.*?</collision>",
                  '<collision><geometry><mesh filename="meshes/missing_foot.dae"/>'
                  "</geometry></collision>", text, flags=re.S)
    text = re.sub(r"<transmission[^>]*>.*?</transmission>", "", text, flags=re.S)
    assert "<transmission" not in text and "missing_foot.dae" in text
    path = tmp_path / "user_robot.urdf"
    path.write_text(text)
    return path


def test_user_urdf_with_bad_collision_meshes_and_no_actuators(tmp_path):
    model = user_urdf(tmp_path)
    scenario = load_scenario(SCENARIOS / "stand.yaml",
                             yaml.safe_dump({"duration": 1.5, "robot": {"model": str(model)}}))
    result = run(scenario=scenario, base_dir=tmp_path, where="user", progress=False)
    plant = result.assembly.plant
    assert plant.num_actuators() == 34  # one added per joint
    assert not result.report["fell"]
    assert result.report["max_com_horizontal_error_m"] < 0.005


def _link(name: str, mass: float, size: tuple[float, float, float], z: float) -> str:
    x, y, h = size
    ixx, iyy, izz = (mass / 12 * (y * y + h * h), mass / 12 * (x * x + h * h),
                     mass / 12 * (x * x + y * y))
    return f"""
    <link name="{name}">
      <pose>0 0 {z} 0 0 0</pose>
      <inertial><mass>{mass}</mass>
        <inertia><ixx>{ixx}</ixx><iyy>{iyy}</iyy><izz>{izz}</izz>
          <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>
      <visual name="v"><geometry><box><size>{x} {y} {h}</size></box></geometry></visual>
    </link>"""


def _joint(name: str, parent: str, child: str, axis: str) -> str:
    return f"""
    <joint name="{name}" type="revolute">
      <parent>{parent}</parent><child>{child}</child>
      <axis><xyz>{axis}</xyz><limit><lower>-2</lower><upper>2</upper>
        <effort>300</effort><velocity>8</velocity></limit></axis>
    </joint>"""


def small_biped_sdf() -> str:
    """A 12-joint biped: trunk, and per leg hip (3), knee, ankle (2)."""
    parts = [_link("trunk", 30.0, (0.25, 0.35, 0.5), 1.0)]
    for side, y in (("left", 0.1), ("right", -0.1)):
        chain = [(f"{side}_hip_yaw_link", 0.3, (0.05, 0.05, 0.05), 0.75, "0 0 1"),
                 (f"{side}_hip_roll_link", 0.3, (0.05, 0.05, 0.05), 0.75, "1 0 0"),
                 (f"{side}_thigh", 6.0, (0.1, 0.1, 0.35), 0.58, "0 1 0"),
                 (f"{side}_shin", 3.0, (0.08, 0.08, 0.35), 0.23, "0 1 0"),
                 (f"{side}_ankle_link", 0.3, (0.05, 0.05, 0.05), 0.06, "0 1 0"),
                 (f"{side}_sole_plate", 1.0, (0.2, 0.1, 0.02), 0.02, "1 0 0")]
        parent = "trunk"
        for name, mass, size, z, axis in chain:
            link = _link(name, mass, size, z).replace(f"<pose>0 0 {z}", f"<pose>0 {y} {z}")
            joint = _joint(f"{name}_joint", parent, name, axis)
            # joints sit at the child's frame origin (hip at 0.75, knee at
            # 0.40 m, ankle at 0.06 m), expressed by a joint pose
            if name.endswith("thigh"):
                joint = joint.replace("<parent>", "<pose>0 0 0.17 0 0 0</pose><parent>")
            if name.endswith("shin"):
                joint = joint.replace("<parent>", "<pose>0 0 0.17 0 0 0</pose><parent>")
            parts += [link, joint]
            parent = name
    body = "".join(parts)
    return f'<?xml version="1.0"?>\n<sdf version="1.9"><model name="small_biped">{body}' \
           "</model></sdf>\n"


def test_a_different_biped_in_sdformat_stands(tmp_path):
    (tmp_path / "small_biped.sdf").write_text(small_biped_sdf())
    corners = [{"name": f"c{i}", "p_BS": [x, y, -0.01]}
               for i, (x, y) in enumerate([(0.1, 0.05), (0.1, -0.05), (-0.1, 0.05),
                                           (-0.1, -0.05)])]
    legs = [f"{s}_{n}_joint" for s in ("left", "right")
            for n in ("hip_yaw_link", "hip_roll_link", "thigh", "shin", "ankle_link",
                      "sole_plate")]
    (tmp_path / "biped.yaml").write_text(textwrap.dedent(f"""
        duration: 2.0
        robot:
          model: small_biped.sdf
          floating_base: trunk
          contacts:
            - {{name: left, body: left_sole_plate, points: {corners}}}
            - {{name: right, body: right_sole_plate, points: {corners}}}
          initial_posture: {{left_thigh_joint: -0.1, left_shin_joint: 0.2,
                             left_ankle_link_joint: -0.1, right_thigh_joint: -0.1,
                             right_shin_joint: 0.2, right_ankle_link_joint: -0.1}}
          joint_groups:
            legs: {{joints: {legs}, damping: 1.0, posture_stiffness: 50.0}}
        """))
    scenario = load_scenario(tmp_path / "biped.yaml")
    result = run(scenario=scenario, base_dir=tmp_path, where="biped.yaml", progress=False)
    report = result.report
    assert result.assembly.plant.num_actuators() == 12
    assert not report["fell"]
    assert report["final_com_horizontal_error_m"] < 0.002  # balanced over its feet
    assert abs(report["mass_kg"] - 51.8) < 1e-9
    weight = report["mass_kg"] * 9.81
    total = sum(f["mean_measured_N"] for f in report["foot_force_z"].values())
    assert abs(total - weight) < 0.01 * weight


def test_systems_name_no_part_of_the_shipped_model():
    names = set(re.findall(r'(?:link|joint|frame) name="([^"]+)"', SHIPPED_URDF.read_text()))
    assert len(names) > 60
    for source in (ROOT / "systems").rglob("*.py"):
        text = source.read_text()
        for name in names:
            assert not re.search(rf"\b{re.escape(name)}\b", text), (source.name, name)
