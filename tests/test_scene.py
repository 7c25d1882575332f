"""The scene's static boxes (``scene.boxes``): welded to the world, colliding
with the contact spheres with their own friction, drawn, and refused in one
line when unnamed, named twice, or intersecting the robot at the start."""

from __future__ import annotations

import pytest
from pydrake.geometry import Role

from hyon.cli import main
from hyon.sim.run import run
from tests.conftest import SCENARIOS, scenario
from tests.robot_models import build

# uneven_ground.yaml's two steps, as scene boxes instead.
STEPS_AS_BOXES = ("{ground: {steps: []}, scene: {boxes: ["
                  "{name: front, center: [0.15, 0.15, 0.01], size: [0.3, 0.3, 0.02]},"
                  "{name: back, center: [-0.1, 0.2, 0.01], size: [0.2, 0.2, 0.02]}]}, "
                  "duration: 1.0}")


def test_boxes_carry_the_feet_as_the_ground_steps_do():
    def report(text: str) -> dict:
        return run(scenario=scenario("uneven_ground.yaml", text), base_dir=SCENARIOS,
                   where="uneven_ground.yaml", progress=False).report

    steps, boxes = report("{duration: 1.0}"), report(STEPS_AS_BOXES)
    assert not boxes["fell"]
    for foot in ("left_foot", "right_foot"):
        assert boxes["foot_force_z"][foot]["mean_measured_N"] == pytest.approx(
            steps["foot_force_z"][foot]["mean_measured_N"], abs=1e-6)
    assert boxes["max_com_horizontal_error_m"] == pytest.approx(
        steps["max_com_horizontal_error_m"], abs=1e-9)


def test_a_box_is_drawn_and_collides_with_its_own_friction():
    assembly = build(str(SCENARIOS / "stand.yaml"), "{scene: {boxes: [{name: table, center: "
                     "[0.8, 0, 0.4], size: [0.6, 1.0, 0.8], friction: 0.3}]}}")
    plant = assembly.plant
    inspector = assembly.station.GetSubsystemByName("scene_graph").model_inspector()
    world = plant.GetBodyFrameIdOrThrow(plant.world_body().index())
    roles = {}
    for role in (Role.kProximity, Role.kIllustration):
        for g in inspector.GetGeometries(world, role):
            roles.setdefault(inspector.GetName(g), set()).add(role)
    table = [name for name in roles if name.endswith("scene_table")]
    assert len(table) == 1 and roles[table[0]] == {Role.kProximity, Role.kIllustration}
    g = next(g for g in inspector.GetGeometries(world, Role.kProximity)
             if inspector.GetName(g).endswith("scene_table"))
    friction = inspector.GetProximityProperties(g).GetProperty("material", "coulomb_friction")
    assert friction.static_friction() == pytest.approx(0.3)


@pytest.mark.parametrize("boxes, words", [
    ("[{center: [0, 0, 0.9], size: [0.4, 0.4, 0.4], name: crate}]",
     "key 'scene.boxes[0]': box 'crate' holds the robot's"),
    ("[{center: [0.0, 0.1, 0.01], size: [0.4, 0.2, 0.03], name: plank}]",
     "box 'plank' holds the robot's contact point left_foot"),
    ("[{name: '', center: [2, 0, 0]}]", "key 'scene.boxes[0].name' is required"),
    ("[{name: a, center: [2, 0, 0]}, {name: a, center: [-2, 0, 0]}]",
     "key 'scene.boxes[1].name' gives 'a' to a second box"),
    ("[{name: a, size: [0.1, 0, 0.1]}]", "scene.boxes[0].size"),
])
def test_bad_boxes_are_one_line(tmp_path, capsys, boxes, words):
    report = tmp_path / "r.json"
    code = main(["run", str(SCENARIOS / "stand.yaml"), "--quiet", "--report", str(report),
                 "--scenario-text", f"{{scene: {{boxes: {boxes}}}}}"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("hyon: error: "), err
    assert words in err[0], err[0]
    assert not report.exists()
