"""Small robot models the loading tests write, and helpers to build them.

A 20 kg URDF biped (trunk, per leg hip, knee and ankle pitch, a box sole)
with knobs for each defect the loader handles, and the same biped in MJCF.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import struct
import textwrap
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import yaml
from pydrake.geometry import Role

from hyon.scenario.loading import read_scenario
from hyon.sim.build import make_assembly

INERTIA = '<inertia ixx="{i}" iyy="{i}" izz="{i}" ixy="0" ixz="0" iyz="0"/>'


SOLE = (0.2, 0.1, 0.02)  # the box sole [m]


def link_xml(name: str, mass: float, inertia: float = 0.01, extra: str = "") -> str:
    return (f'<link name="{name}"><inertial><mass value="{mass}"/>'
            f'{INERTIA.format(i=inertia)}</inertial>{extra}</link>')


def joint_xml(name: str, parent: str, child: str, xyz: str, effort: float = 300.0,
           lower: float = -2.0, extra: str = "", kind: str = "revolute") -> str:
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}"/><axis xyz="0 1 0"/>'
            f'<limit lower="{lower}" upper="2" effort="{effort}" velocity="10"/>{extra}</joint>')


def biped_urdf(knee_effort: float = 300.0, hand: str = "", transmission: bool = False,
               mesh: str = "", knee_lower: float = -2.0, r_ankle_effort: float = 300.0) -> str:
    """A 20 kg planar-jointed biped: trunk, per leg hip, knee and ankle pitch
    and a box sole 0.6 m below the hip; ``hand`` is extra XML in the robot."""
    sx, sy, sz = SOLE
    foot = (f'<collision><origin xyz="0.03 0 -0.02"/><geometry><box size="{sx} {sy} {sz}"/>'
            "</geometry></collision>")
    visual = f'<visual><geometry><mesh filename="{mesh}"/></geometry></visual>' if mesh else ""
    parts = [link_xml("trunk", 10.0, 0.2, visual)]
    for side, y in (("l", 0.1), ("r", -0.1)):
        parts += [link_xml(f"{side}_thigh", 2.0), link_xml(f"{side}_shin", 2.0),
                  link_xml(f"{side}_foot", 1.0, 0.005, foot),
                  joint_xml(f"{side}_hip", "trunk", f"{side}_thigh", f"0 {y} -0.1"),
                  joint_xml(f"{side}_knee", f"{side}_thigh", f"{side}_shin", "0 0 -0.3",
                         effort=knee_effort, lower=knee_lower),
                  joint_xml(f"{side}_ankle", f"{side}_shin", f"{side}_foot", "0 0 -0.3",
                         effort=r_ankle_effort if side == "r" else 300.0)]
    if transmission:  # only the left hip declares its actuator
        parts.append('<transmission name="t"><type>transmission_interface/SimpleTransmission'
                     '</type><joint name="l_hip"><hardwareInterface>EffortJointInterface'
                     '</hardwareInterface></joint><actuator name="l_hip_motor"/></transmission>')
    return f'<?xml version="1.0"?>\n<robot name="biped">{"".join(parts)}{hand}</robot>\n'


def write_scenario(tmp_path, model: str = "biped.urdf", points: bool = False, **robot) -> str:
    corners = [{"p_BS": [x, y, -0.03]} for x in (0.13, -0.07) for y in (0.05, -0.05)]
    contacts = [{"name": side, "body": f"{side}_foot", **({"points": corners} if points else {})}
                for side in ("l", "r")]
    data = {"duration": 0.5, "robot": {"model": model, "floating_base": "trunk",
                                       "contacts": contacts,
                                       "initial_posture": {"l_knee": 0.2, "r_knee": 0.2,
                                                           "l_hip": -0.1, "r_hip": -0.1,
                                                           "l_ankle": -0.1, "r_ankle": -0.1},
                                       **robot}}
    path = tmp_path / "scenario.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


class _Collector(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.INFO)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.messages.append(record.getMessage())


@contextlib.contextmanager
def collected_notes() -> Iterator[list[str]]:
    """The loader's notes (logger hyon.model), whatever the CLI configured."""
    logger = logging.getLogger("hyon.model")
    handler, level = _Collector(), logger.level
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    try:
        yield handler.messages
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)


def build(scenario_path: str, text: str = "{}"):
    loaded = read_scenario(scenario_path, text)
    return make_assembly(loaded.scenario, Path(scenario_path).parent, loaded.where)


def proximity_count(station) -> int:
    query = station.station.GetSubsystemByName("scene_graph").model_inspector()
    return len(query.GetAllGeometryIds(Role.kProximity))


MJCF = textwrap.dedent("""\
    <mujoco model="mj_biped">
      <include file="parts/defaults.xml"/>
      <worldbody>
        <geom name="floor" type="plane" size="5 5 0.1"/>
        <body name="trunk" pos="0 0 0.75">
          <freejoint/>
          <geom type="box" size="0.1 0.15 0.15" mass="10"/>
          {legs}
        </body>
      </worldbody>
      <actuator>{motors}</actuator>
    </mujoco>
    """)


LEG = """
      <body name="{s}_thigh" pos="0 {y} -0.15">
        <joint name="{s}_hip" axis="0 1 0" range="-2 2"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.03" mass="2"/>
        <body name="{s}_shin" pos="0 0 -0.3">
          <joint name="{s}_knee" axis="0 1 0" range="-2 2"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.25" size="0.03" mass="2"/>
          <body name="{s}_foot" pos="0 0 -0.28">
            <joint name="{s}_ankle" axis="0 1 0" range="-2 2"/>
            <geom type="box" pos="0.03 0 -0.01" size="0.1 0.05 0.01" mass="1"/>
          </body>
        </body>
      </body>"""


def mjcf_biped(tmp_path, gear: float) -> None:
    legs = "".join(LEG.format(s=s, y=y) for s, y in (("l", 0.1), ("r", -0.1)))
    motors = "".join(f'<motor joint="{s}_{j}" ctrlrange="-1 1" gear="{gear}"/>'
                     for s in "lr" for j in ("hip", "knee", "ankle"))
    (tmp_path / "parts").mkdir(exist_ok=True)
    (tmp_path / "parts" / "defaults.xml").write_text(
        '<mujoco><compiler angle="radian"/></mujoco>')
    (tmp_path / "mj_biped.xml").write_text(MJCF.format(legs=legs, motors=motors))


def box_stl(path, size, binary: bool = True) -> None:
    """A closed, outward-facing box mesh as STL."""
    half = np.array(size) / 2
    corners = {c: half * np.array(c) for c in itertools.product((-1, 1), repeat=3)}
    triangles = []
    for axis in range(3):
        for sign in (-1, 1):
            face = [c for c in corners if c[axis] == sign]
            a, b, c, d = sorted(face, key=lambda c: np.arctan2(
                *np.delete(np.array(c, float), axis)[::-1]))
            for tri in ((a, b, c), (a, c, d)):
                p = [corners[v] for v in tri]
                if np.dot(np.cross(p[1] - p[0], p[2] - p[0]), np.eye(3)[axis] * sign) < 0:
                    p = p[::-1]
                triangles.append(p)
    if binary:
        data = b"\0" * 80 + struct.pack("<I", len(triangles))
        for tri in triangles:
            data += struct.pack("<3f", 0, 0, 0) + b"".join(struct.pack("<3f", *v) for v in tri)
            data += b"\0\0"
        path.write_bytes(data)
    else:
        facets = "".join("facet normal 0 0 0\nouter loop\n" + "".join(
            f"vertex {x} {y} {z}\n" for x, y, z in tri) + "endloop\nendfacet\n"
            for tri in triangles)
        path.write_text(f"solid box\n{facets}endsolid box\n")
