"""Generate the hyon_humanoid URDF model.

The model is a 34-joint, 93.7 kg, 1.58 m humanoid whose segment masses,
centre-of-mass locations and radii of gyration come from the male values of
de Leva (1996), "Adjustments to Zatsiorsky-Seluyanov's segment inertia
parameters", Journal of Biomechanics 29(9):1223-1230.  See docs/model.md for
the full description.

Usage::

    python models/generate_humanoid.py          # rewrite the URDF
    python models/generate_humanoid.py --check  # exit 1 if it is out of date
    python models/generate_humanoid.py --root torso --output FILE.urdf

``--root torso`` writes the same robot (bodies, inertias, geometry) with the
torso as the root link: the three torso joints run from the torso down to the
pelvis, from which the legs branch, as many MJCF humanoids are laid out.

Only the Python standard library and numpy are used.
"""

from __future__ import annotations

import argparse
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

OUTPUT_PATH = Path(__file__).resolve().parent / "hyon_humanoid" / "hyon_humanoid.urdf"
DRAKE_NS = "http://drake.mit.edu"

# ---------------------------------------------------------------------------
# Whole-body targets.
# ---------------------------------------------------------------------------
TOTAL_MASS = 93.7  # kg
STATURE = 1.58  # m, sole to top of head
HIP_HEIGHT = 0.82  # m, hip joint centres above the sole plane
ANKLE_HEIGHT = 0.08  # m, ankle joint axes above the sole plane
HIP_HALF_SPACING = 0.10  # m, |y| of each hip joint (feet 0.20 m apart)
SHOULDER_HALF_SPACING = 0.20  # m, |y| of each shoulder joint
SHOULDER_DROP = 0.035  # m, shoulder joints below the top of the trunk

# Sole rectangle, relative to the ankle joint axes (foot frame).
SOLE_X_BACK = -0.07
SOLE_X_FRONT = 0.15
SOLE_HALF_WIDTH = 0.05
FOOT_COM_HEIGHT = 0.035  # m, foot centre of mass above the sole plane
CONTACT_RADIUS = 0.005  # m, radius of the sole-corner contact spheres
FRICTION = 1.0  # static and dynamic Coulomb friction of the contact spheres

# ---------------------------------------------------------------------------
# de Leva (1996), male values.
#   mass: segment mass, percent of body mass
#   com: centre of mass, percent of segment length from the first endpoint
#   r_sag, r_trans, r_long: radii of gyration about the sagittal
#     (antero-posterior), transverse (medio-lateral) and longitudinal axes,
#     percent of segment length
#   length: mean segment length of the male sample, mm (stature 1741 mm)
# ---------------------------------------------------------------------------
DE_LEVA_STATURE_MM = 1741.0


@dataclass(frozen=True)
class Segment:
    endpoints: str
    mass: float
    com: float
    r_sag: float
    r_trans: float
    r_long: float
    length: float


DE_LEVA_MALE = {
    "head": Segment("VERT-MIDG", 6.94, 59.76, 36.2, 37.6, 31.2, 203.3),
    "upper_trunk": Segment("SUPR-XYPH", 15.96, 29.99, 71.6, 45.4, 65.9, 170.7),
    "middle_trunk": Segment("XYPH-OMPH", 16.33, 45.02, 48.2, 38.3, 46.8, 215.5),
    "lower_trunk": Segment("OMPH-MIDH", 11.17, 61.15, 61.5, 55.1, 58.7, 145.7),
    "upper_arm": Segment("SJC-EJC", 2.71, 57.72, 28.5, 26.9, 15.8, 281.7),
    "forearm": Segment("EJC-WJC", 1.62, 45.74, 27.6, 26.5, 12.1, 268.9),
    "hand": Segment("WJC-MET3", 0.61, 79.00, 62.8, 51.3, 40.1, 86.2),
    "thigh": Segment("HJC-KJC", 14.16, 40.95, 32.9, 32.9, 14.9, 422.2),
    "shank": Segment("KJC-LMAL", 4.33, 44.59, 25.5, 24.9, 10.3, 434.0),
    "foot": Segment("HEEL-TTIP", 1.37, 44.15, 25.7, 24.5, 12.4, 258.1),
}

# Number of times each table segment appears in the body.
SEGMENT_COUNT = {
    "head": 1,
    "upper_trunk": 1,
    "middle_trunk": 1,
    "lower_trunk": 1,
    "upper_arm": 2,
    "forearm": 2,
    "hand": 2,
    "thigh": 2,
    "shank": 2,
    "foot": 2,
}


def _mm(value: float) -> float:
    """Rounds a length in metres to the millimetre."""
    return round(value, 3)


# ---------------------------------------------------------------------------
# Segment lengths (m).
# Legs fill the hip height; trunk, head and arms are de Leva's mean lengths
# scaled by the stature ratio; the neck takes up the remaining height.
# ---------------------------------------------------------------------------
STATURE_SCALE = STATURE / (DE_LEVA_STATURE_MM / 1000.0)
_LEG = HIP_HEIGHT - ANKLE_HEIGHT
_THIGH_SHARE = DE_LEVA_MALE["thigh"].length / (
    DE_LEVA_MALE["thigh"].length + DE_LEVA_MALE["shank"].length
)
THIGH_LENGTH = _mm(_LEG * _THIGH_SHARE)
SHANK_LENGTH = _mm(_LEG - THIGH_LENGTH)


def _scaled(segment: str) -> float:
    return _mm(DE_LEVA_MALE[segment].length / 1000.0 * STATURE_SCALE)


LOWER_TRUNK_LENGTH = _scaled("lower_trunk")
MIDDLE_TRUNK_LENGTH = _scaled("middle_trunk")
UPPER_TRUNK_LENGTH = _scaled("upper_trunk")
HEAD_LENGTH = _scaled("head")
UPPER_ARM_LENGTH = _scaled("upper_arm")
FOREARM_LENGTH = _scaled("forearm")
HAND_LENGTH = _scaled("hand")
FOOT_LENGTH = _mm(SOLE_X_FRONT - SOLE_X_BACK)

# Heights of the landmarks above the sole plane in the standing posture.
Z_HIP = HIP_HEIGHT
Z_KNEE = _mm(Z_HIP - THIGH_LENGTH)
Z_ANKLE = ANKLE_HEIGHT
Z_LUMBAR = _mm(Z_HIP + LOWER_TRUNK_LENGTH)  # omphalion level, torso joints
Z_XIPHOID = _mm(Z_LUMBAR + MIDDLE_TRUNK_LENGTH)
Z_NECK = _mm(Z_XIPHOID + UPPER_TRUNK_LENGTH)  # suprasternale level, neck joints
Z_VERTEX = STATURE
Z_SHOULDER = _mm(Z_NECK - SHOULDER_DROP)
Z_ELBOW = _mm(Z_SHOULDER - UPPER_ARM_LENGTH)
Z_WRIST = _mm(Z_ELBOW - FOREARM_LENGTH)

HEAD_RADIUS = 0.10  # visual cranium sphere; its top is the vertex
HAND_VISUAL_LENGTH = 0.16

# Intermediate bodies between the joints of a multi-axis joint group.
LINK_MASS = 0.2  # kg
LINK_GYRATION = 0.03  # m
WRIST_LINK_MASS = 0.05  # kg
WRIST_LINK_GYRATION = 0.02  # m

# ---------------------------------------------------------------------------
# Joint limits: (lower, upper) rad, velocity rad/s, effort N m, damping
# N m s/rad.  Sided entries are for the left side; the right side mirrors
# them through the sagittal plane.
# ---------------------------------------------------------------------------
JOINT_SPECS = {
    "torso_rotation": ((-0.8, 0.8), 4.0, 200.0, 0.5),
    "torso_adduction": ((-0.4, 0.4), 4.0, 200.0, 0.5),
    "torso_flexion": ((-0.4, 1.2), 4.0, 200.0, 0.5),
    "neck_rotation": ((-1.2, 1.2), 5.0, 25.0, 0.05),
    "neck_adduction": ((-0.5, 0.5), 5.0, 20.0, 0.05),
    "neck_flexion": ((-0.6, 0.9), 5.0, 30.0, 0.05),
    "shoulder_flexion": ((-3.0, 0.9), 6.0, 150.0, 0.2),
    "shoulder_adduction": ((-0.2, 2.8), 6.0, 150.0, 0.2),
    "shoulder_rotation": ((-1.2, 1.5), 6.0, 100.0, 0.2),
    "elbow": ((-2.5, 0.05), 6.0, 100.0, 0.2),
    "wrist_rotation": ((-1.5, 1.5), 8.0, 30.0, 0.05),
    "wrist_flexion": ((-1.0, 1.0), 8.0, 40.0, 0.05),
    "wrist_adduction": ((-1.0, 1.0), 8.0, 40.0, 0.05),
    "hip_rotation": ((-0.6, 0.8), 6.0, 200.0, 0.5),
    "hip_adduction": ((-0.4, 0.8), 6.0, 250.0, 0.5),
    "hip_flexion": ((-2.0, 0.5), 6.0, 300.0, 0.5),
    "knee": ((-0.05, 2.4), 6.0, 300.0, 0.5),
    "ankle_rotation": ((-0.4, 0.4), 6.0, 150.0, 0.5),
    "ankle_flexion": ((-0.6, 0.9), 6.0, 200.0, 0.5),
    "ankle_inversion": ((-0.45, 0.3), 6.0, 180.0, 0.5),
}

SOLE_CORNER_FRAMES = tuple(
    f"{side}_sole_{fb}_{io}"
    for side in ("l", "r")
    for fb in ("front", "back")
    for io in ("outer", "inner")
)

AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}

MATERIALS = {
    "hyon_shell": (0.88, 0.88, 0.9, 1.0),
    "hyon_accent": (0.16, 0.32, 0.62, 1.0),
    "hyon_dark": (0.22, 0.22, 0.25, 1.0),
}


# ---------------------------------------------------------------------------
# Model description.
# ---------------------------------------------------------------------------
@dataclass
class Visual:
    shape: str  # "box", "cylinder" or "sphere"
    size: tuple  # box (x, y, z); cylinder (radius, length); sphere (radius,)
    xyz: tuple
    material: str


@dataclass
class Body:
    name: str
    origin: np.ndarray  # frame origin in world, standing posture
    mass: float = 0.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))  # world
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))  # about com
    visuals: list = field(default_factory=list)


@dataclass
class Joint:
    name: str
    parent: str
    child: str
    axis: str
    lower: float
    upper: float
    velocity: float
    effort: float
    damping: float
    axis_sign: float = 1.0  # -1: the joint was reversed (parent and child swapped)


def _shift_matrix(d: np.ndarray) -> np.ndarray:
    """Parallel-axis term: inertia of a unit point mass at offset d."""
    return float(d @ d) * np.eye(3) - np.outer(d, d)


def _segment_inertia(segment: str, mass: float, length: float, axes: str) -> np.ndarray:
    """Principal inertia from the radii of gyration.

    ``axes`` names the link-frame axis carrying the sagittal, transverse and
    longitudinal radii of gyration, e.g. "xyz" for an upright segment.
    """
    row = DE_LEVA_MALE[segment]
    radii = {
        axes[0]: row.r_sag / 100.0 * length,
        axes[1]: row.r_trans / 100.0 * length,
        axes[2]: row.r_long / 100.0 * length,
    }
    return np.diag([mass * radii[a] ** 2 for a in "xyz"])


def _segment_masses() -> dict:
    """Table masses scaled to TOTAL_MASS, rounded to the milligram.

    The fractions are renormalised over the whole body, and the rounding
    residue goes to the largest segment so the total is exact.
    """
    total_fraction = sum(DE_LEVA_MALE[s].mass * n for s, n in SEGMENT_COUNT.items())
    total_mg = round(TOTAL_MASS * 1e6)
    masses_mg = {s: round(DE_LEVA_MALE[s].mass / total_fraction * total_mg) for s in SEGMENT_COUNT}
    largest = max(SEGMENT_COUNT, key=lambda s: masses_mg[s] * SEGMENT_COUNT[s])
    others = sum(m * SEGMENT_COUNT[s] for s, m in masses_mg.items() if s != largest)
    residue = total_mg - others
    assert residue % SEGMENT_COUNT[largest] == 0
    masses_mg[largest] = residue // SEGMENT_COUNT[largest]
    return {s: m / 1e6 for s, m in masses_mg.items()}


def _carry(donor: Body, links: list[Body]) -> None:
    """Moves the links' mass out of the donor.

    The donor keeps the mass, centre of mass and rotational inertia of the
    table segment when taken together with the links (standing posture).
    """
    total = donor.mass
    moment = donor.mass * donor.com
    inertia = donor.inertia.copy()  # about donor.com
    for link in links:
        total -= link.mass
        moment -= link.mass * link.com
    mass = round(total, 6)
    com = moment / mass
    for link in links:
        inertia -= link.inertia + link.mass * _shift_matrix(link.com - donor.com)
    inertia -= mass * _shift_matrix(com - donor.com)
    donor.mass, donor.com, donor.inertia = mass, com, inertia


def _link(name: str, origin: np.ndarray, mass: float, gyration: float) -> Body:
    return Body(
        name=name,
        origin=origin,
        mass=mass,
        com=origin.copy(),
        inertia=np.eye(3) * mass * gyration**2,
    )


def _mirror_limits(axis: str, lower: float, upper: float, side: str) -> tuple:
    """Mirrors left-side limits to the right side.

    Reflection through the sagittal (x-z) plane reverses rotations about x
    and z and keeps rotations about y.
    """
    if side == "r" and axis in "xz":
        return -upper, -lower
    return lower, upper


def _make_joint(
    name: str, spec_key: str, parent: str, child: str, axis: str, side: str = ""
) -> Joint:
    (lower, upper), velocity, effort, damping = JOINT_SPECS[spec_key]
    lower, upper = _mirror_limits(axis, lower, upper, side)
    return Joint(name, parent, child, axis, lower, upper, velocity, effort, damping)


def build_model() -> tuple[list[Body], list[Joint], dict]:
    """Returns the bodies (tree order), joints and sole frames."""
    masses = _segment_masses()
    bodies: list[Body] = []
    joints: list[Joint] = []

    def point(x: float, y: float, z: float) -> np.ndarray:
        return np.array([x, y, z], dtype=float)

    # Pelvis: lower trunk, from the omphalion (lumbar joints) to mid-hip.
    pelvis = Body("pelvis", point(0, 0, Z_HIP))
    pelvis.mass = masses["lower_trunk"]
    com_frac = DE_LEVA_MALE["lower_trunk"].com / 100.0
    pelvis.com = point(0, 0, Z_LUMBAR - com_frac * LOWER_TRUNK_LENGTH)
    pelvis.inertia = _segment_inertia("lower_trunk", pelvis.mass, LOWER_TRUNK_LENGTH, "xyz")
    pelvis.visuals = [
        Visual("box", (0.20, 0.30, 0.14), (0.0, 0.0, 0.05), "hyon_accent"),
    ]
    bodies.append(pelvis)

    # Torso: upper trunk (suprasternale to xiphion) plus middle trunk
    # (xiphion to omphalion), combined about their common centre of mass.
    lumbar = point(0, 0, Z_LUMBAR)
    upper_mass = masses["upper_trunk"]
    middle_mass = masses["middle_trunk"]
    upper_com = point(0, 0, Z_NECK - DE_LEVA_MALE["upper_trunk"].com / 100.0 * UPPER_TRUNK_LENGTH)
    middle_com = point(
        0, 0, Z_XIPHOID - DE_LEVA_MALE["middle_trunk"].com / 100.0 * MIDDLE_TRUNK_LENGTH
    )
    torso = Body("torso", lumbar.copy())
    torso.mass = upper_mass + middle_mass
    torso.com = (upper_mass * upper_com + middle_mass * middle_com) / torso.mass
    torso.inertia = (
        _segment_inertia("upper_trunk", upper_mass, UPPER_TRUNK_LENGTH, "xyz")
        + upper_mass * _shift_matrix(upper_com - torso.com)
        + _segment_inertia("middle_trunk", middle_mass, MIDDLE_TRUNK_LENGTH, "xyz")
        + middle_mass * _shift_matrix(middle_com - torso.com)
    )
    chest_height = 0.22
    top = Z_NECK - Z_LUMBAR
    torso.visuals = [
        Visual("box", (0.22, 0.34, chest_height), (0.0, 0.0, top - chest_height / 2), "hyon_shell"),
        Visual(
            "box",
            (0.18, 0.26, top - chest_height - 0.02),
            (0.0, 0.0, (top - chest_height + 0.02) / 2),
            "hyon_shell",
        ),
    ]
    torso_links = [
        _link("torso_link1", lumbar.copy(), LINK_MASS, LINK_GYRATION),
        _link("torso_link2", lumbar.copy(), LINK_MASS, LINK_GYRATION),
    ]
    torso_links[0].visuals = [Visual("sphere", (0.06,), (0.0, 0.0, 0.0), "hyon_dark")]
    bodies += [torso_links[0], torso_links[1], torso]
    joints += [
        _make_joint("torso_rotation", "torso_rotation", "pelvis", "torso_link1", "z"),
        _make_joint("torso_adduction", "torso_adduction", "torso_link1", "torso_link2", "x"),
        _make_joint("torso_flexion", "torso_flexion", "torso_link2", "torso", "y"),
    ]
    torso_donations = list(torso_links)

    # Neck and head (de Leva's head segment includes the neck).
    neck = point(0, 0, Z_NECK)
    neck_links = [
        _link("neck_link1", neck.copy(), LINK_MASS, LINK_GYRATION),
        _link("neck_link2", neck.copy(), LINK_MASS, LINK_GYRATION),
    ]
    neck_links[0].visuals = [Visual("sphere", (0.04,), (0.0, 0.0, 0.0), "hyon_dark")]
    head = Body("head", neck.copy())
    head.mass = masses["head"]
    head.com = point(0, 0, Z_VERTEX - DE_LEVA_MALE["head"].com / 100.0 * HEAD_LENGTH)
    head.inertia = _segment_inertia("head", head.mass, HEAD_LENGTH, "xyz")
    head_top = Z_VERTEX - Z_NECK
    head.visuals = [
        Visual("cylinder", (0.045, 0.10), (0.0, 0.0, 0.05), "hyon_dark"),
        Visual("sphere", (HEAD_RADIUS,), (0.0, 0.0, head_top - HEAD_RADIUS), "hyon_shell"),
        Visual(
            "box", (0.03, 0.14, 0.05), (0.085, 0.0, head_top - HEAD_RADIUS + 0.01), "hyon_accent"
        ),
    ]
    bodies += [neck_links[0], neck_links[1], head]
    joints += [
        _make_joint("neck_rotation", "neck_rotation", "torso", "neck_link1", "z"),
        _make_joint("neck_adduction", "neck_adduction", "neck_link1", "neck_link2", "x"),
        _make_joint("neck_flexion", "neck_flexion", "neck_link2", "head", "y"),
    ]
    torso_donations += neck_links

    sole_frames: dict = {}
    for side, sign in (("l", 1.0), ("r", -1.0)):
        # Arm.
        shoulder = point(0, sign * SHOULDER_HALF_SPACING, Z_SHOULDER)
        elbow = point(0, sign * SHOULDER_HALF_SPACING, Z_ELBOW)
        wrist = point(0, sign * SHOULDER_HALF_SPACING, Z_WRIST)
        shoulder_links = [
            _link(f"{side}_shoulder_link1", shoulder.copy(), LINK_MASS, LINK_GYRATION),
            _link(f"{side}_shoulder_link2", shoulder.copy(), LINK_MASS, LINK_GYRATION),
        ]
        shoulder_links[0].visuals = [Visual("sphere", (0.055,), (0.0, 0.0, 0.0), "hyon_dark")]
        torso_donations += shoulder_links

        upper_arm = Body(f"{side}_upper_arm", shoulder.copy())
        upper_arm.mass = masses["upper_arm"]
        upper_arm.com = shoulder - point(
            0, 0, DE_LEVA_MALE["upper_arm"].com / 100.0 * UPPER_ARM_LENGTH
        )
        upper_arm.inertia = _segment_inertia("upper_arm", upper_arm.mass, UPPER_ARM_LENGTH, "xyz")
        upper_arm.visuals = [
            Visual(
                "cylinder",
                (0.045, UPPER_ARM_LENGTH),
                (0.0, 0.0, -UPPER_ARM_LENGTH / 2),
                "hyon_shell",
            ),
        ]

        forearm = Body(f"{side}_forearm", elbow.copy())
        forearm.mass = masses["forearm"]
        forearm.com = elbow - point(0, 0, DE_LEVA_MALE["forearm"].com / 100.0 * FOREARM_LENGTH)
        forearm.inertia = _segment_inertia("forearm", forearm.mass, FOREARM_LENGTH, "xyz")
        forearm.visuals = [
            Visual("sphere", (0.045,), (0.0, 0.0, 0.0), "hyon_dark"),
            Visual(
                "cylinder", (0.04, FOREARM_LENGTH), (0.0, 0.0, -FOREARM_LENGTH / 2), "hyon_shell"
            ),
        ]

        wrist_links = [
            _link(f"{side}_wrist_link1", wrist.copy(), WRIST_LINK_MASS, WRIST_LINK_GYRATION),
            _link(f"{side}_wrist_link2", wrist.copy(), WRIST_LINK_MASS, WRIST_LINK_GYRATION),
        ]
        wrist_links[0].visuals = [Visual("sphere", (0.03,), (0.0, 0.0, 0.0), "hyon_dark")]
        _carry(forearm, wrist_links)

        hand = Body(f"{side}_hand", wrist.copy())
        hand.mass = masses["hand"]
        hand.com = wrist - point(0, 0, DE_LEVA_MALE["hand"].com / 100.0 * HAND_LENGTH)
        hand.inertia = _segment_inertia("hand", hand.mass, HAND_LENGTH, "xyz")
        hand.visuals = [
            Visual(
                "box",
                (0.08, 0.03, HAND_VISUAL_LENGTH),
                (0.0, 0.0, -HAND_VISUAL_LENGTH / 2),
                "hyon_dark",
            ),
        ]

        bodies += [shoulder_links[0], shoulder_links[1], upper_arm, forearm]
        bodies += [wrist_links[0], wrist_links[1], hand]
        p = f"{side}_"
        joints += [
            _make_joint(
                p + "shoulder_flexion", "shoulder_flexion", "torso", p + "shoulder_link1", "y", side
            ),
            _make_joint(
                p + "shoulder_adduction",
                "shoulder_adduction",
                p + "shoulder_link1",
                p + "shoulder_link2",
                "x",
                side,
            ),
            _make_joint(
                p + "shoulder_rotation",
                "shoulder_rotation",
                p + "shoulder_link2",
                p + "upper_arm",
                "z",
                side,
            ),
            _make_joint(p + "elbow", "elbow", p + "upper_arm", p + "forearm", "y", side),
            _make_joint(
                p + "wrist_rotation", "wrist_rotation", p + "forearm", p + "wrist_link1", "z", side
            ),
            _make_joint(
                p + "wrist_flexion",
                "wrist_flexion",
                p + "wrist_link1",
                p + "wrist_link2",
                "y",
                side,
            ),
            _make_joint(
                p + "wrist_adduction", "wrist_adduction", p + "wrist_link2", p + "hand", "x", side
            ),
        ]

    for side, sign in (("l", 1.0), ("r", -1.0)):
        # Leg.
        y = sign * HIP_HALF_SPACING
        hip = point(0, y, Z_HIP)
        knee = point(0, y, Z_KNEE)
        ankle = point(0, y, Z_ANKLE)
        hip_links = [
            _link(f"{side}_hip_link1", hip.copy(), LINK_MASS, LINK_GYRATION),
            _link(f"{side}_hip_link2", hip.copy(), LINK_MASS, LINK_GYRATION),
        ]
        hip_links[0].visuals = [Visual("sphere", (0.07,), (0.0, 0.0, 0.0), "hyon_dark")]

        thigh = Body(f"{side}_thigh", hip.copy())
        thigh.mass = masses["thigh"]
        thigh.com = hip - point(0, 0, DE_LEVA_MALE["thigh"].com / 100.0 * THIGH_LENGTH)
        thigh.inertia = _segment_inertia("thigh", thigh.mass, THIGH_LENGTH, "xyz")
        thigh.visuals = [
            Visual("cylinder", (0.065, THIGH_LENGTH), (0.0, 0.0, -THIGH_LENGTH / 2), "hyon_shell"),
        ]
        _carry(thigh, hip_links)

        shank = Body(f"{side}_shank", knee.copy())
        shank.mass = masses["shank"]
        shank.com = knee - point(0, 0, DE_LEVA_MALE["shank"].com / 100.0 * SHANK_LENGTH)
        shank.inertia = _segment_inertia("shank", shank.mass, SHANK_LENGTH, "xyz")
        shank.visuals = [
            Visual("sphere", (0.055,), (0.0, 0.0, 0.0), "hyon_dark"),
            Visual("cylinder", (0.05, SHANK_LENGTH), (0.0, 0.0, -SHANK_LENGTH / 2), "hyon_shell"),
        ]
        ankle_links = [
            _link(f"{side}_ankle_link1", ankle.copy(), LINK_MASS, LINK_GYRATION),
            _link(f"{side}_ankle_link2", ankle.copy(), LINK_MASS, LINK_GYRATION),
        ]
        ankle_links[0].visuals = [Visual("sphere", (0.045,), (0.0, 0.0, 0.0), "hyon_dark")]
        _carry(shank, ankle_links)

        # Foot: the long axis (heel to toe) is x, so the longitudinal radius
        # of gyration is about x and the sagittal one about z.
        foot = Body(f"{side}_foot", ankle.copy())
        foot.mass = masses["foot"]
        foot.com = ankle + point(
            SOLE_X_BACK + DE_LEVA_MALE["foot"].com / 100.0 * FOOT_LENGTH,
            0,
            FOOT_COM_HEIGHT - ANKLE_HEIGHT,
        )
        foot.inertia = _segment_inertia("foot", foot.mass, FOOT_LENGTH, "zyx")
        sole_centre_x = (SOLE_X_FRONT + SOLE_X_BACK) / 2
        sole_thickness = 0.02
        foot.visuals = [
            Visual(
                "box",
                (FOOT_LENGTH, 2 * SOLE_HALF_WIDTH, sole_thickness),
                (sole_centre_x, 0.0, -ANKLE_HEIGHT + sole_thickness / 2),
                "hyon_dark",
            ),
        ]
        bodies += [hip_links[0], hip_links[1], thigh, shank]
        bodies += [ankle_links[0], ankle_links[1], foot]
        p = f"{side}_"
        joints += [
            _make_joint(p + "hip_rotation", "hip_rotation", "pelvis", p + "hip_link1", "z", side),
            _make_joint(
                p + "hip_adduction", "hip_adduction", p + "hip_link1", p + "hip_link2", "x", side
            ),
            _make_joint(p + "hip_flexion", "hip_flexion", p + "hip_link2", p + "thigh", "y", side),
            _make_joint(p + "knee", "knee", p + "thigh", p + "shank", "y", side),
            _make_joint(
                p + "ankle_rotation", "ankle_rotation", p + "shank", p + "ankle_link1", "z", side
            ),
            _make_joint(
                p + "ankle_flexion",
                "ankle_flexion",
                p + "ankle_link1",
                p + "ankle_link2",
                "y",
                side,
            ),
            _make_joint(
                p + "ankle_inversion", "ankle_inversion", p + "ankle_link2", p + "foot", "x", side
            ),
        ]

        # Sole frames, in the foot frame.  Outer is away from the midline.
        z_sole = -ANKLE_HEIGHT
        sole_frames[f"{side}_sole"] = (f"{side}_foot", (sole_centre_x, 0.0, z_sole))
        for fb, x in (("front", SOLE_X_FRONT), ("back", SOLE_X_BACK)):
            for io, s in (("outer", sign), ("inner", -sign)):
                sole_frames[f"{side}_sole_{fb}_{io}"] = (
                    f"{side}_foot",
                    (x, s * SOLE_HALF_WIDTH, z_sole),
                )

    _carry(torso, torso_donations)
    _validate(bodies, joints)
    return bodies, joints, sole_frames


def _validate(bodies: list[Body], joints: list[Joint]) -> None:
    total = sum(b.mass for b in bodies)
    if abs(total - TOTAL_MASS) > 1e-9:
        raise ValueError(f"total mass {total} != {TOTAL_MASS}")
    for body in bodies:
        inertia = _rounded_inertia(body.inertia)
        moments = np.linalg.eigvalsh(inertia)
        if body.mass <= 0 or moments.min() <= 0:
            raise ValueError(f"{body.name}: inertia is not positive definite")
        a, b, c = sorted(moments)
        if a + b < c * (1 + 1e-9):
            raise ValueError(f"{body.name}: inertia violates the triangle inequality")
    if len(joints) != 34:
        raise ValueError(f"expected 34 joints, got {len(joints)}")


# ---------------------------------------------------------------------------
# URDF output.
# ---------------------------------------------------------------------------
def _num(value: float, decimals: int = 6) -> str:
    text = f"{round(float(value), decimals):.{decimals}f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def _vec(values, decimals: int = 6) -> str:
    return " ".join(_num(v, decimals) for v in values)


def _inertia_num(value: float) -> str:
    text = f"{float(value):.8g}"
    return "0" if text in ("-0", "0") else text


def _rounded_inertia(inertia: np.ndarray) -> np.ndarray:
    return np.vectorize(lambda v: float(_inertia_num(v)))(inertia)


def _sub(parent: ET.Element, tag: str, **attrib: str) -> ET.Element:
    return ET.SubElement(parent, tag, attrib)


def _visual_element(link: ET.Element, visual: Visual) -> None:
    element = _sub(link, "visual")
    _sub(element, "origin", xyz=_vec(visual.xyz), rpy="0 0 0")
    geometry = _sub(element, "geometry")
    if visual.shape == "box":
        _sub(geometry, "box", size=_vec(visual.size))
    elif visual.shape == "cylinder":
        _sub(geometry, "cylinder", radius=_num(visual.size[0]), length=_num(visual.size[1]))
    elif visual.shape == "sphere":
        _sub(geometry, "sphere", radius=_num(visual.size[0]))
    else:
        raise ValueError(visual.shape)
    _sub(element, "material", name=visual.material)


def _link_element(robot: ET.Element, body: Body, contacts: list) -> None:
    link = _sub(robot, "link", name=body.name)
    inertial = _sub(link, "inertial")
    _sub(inertial, "origin", xyz=_vec(body.com - body.origin), rpy="0 0 0")
    _sub(inertial, "mass", value=_num(body.mass))
    i = body.inertia
    _sub(
        inertial,
        "inertia",
        ixx=_inertia_num(i[0, 0]),
        ixy=_inertia_num(i[0, 1]),
        ixz=_inertia_num(i[0, 2]),
        iyy=_inertia_num(i[1, 1]),
        iyz=_inertia_num(i[1, 2]),
        izz=_inertia_num(i[2, 2]),
    )
    for visual in body.visuals:
        _visual_element(link, visual)
    for name, xyz in contacts:
        collision = _sub(link, "collision", name=name)
        centre = (xyz[0], xyz[1], xyz[2] + CONTACT_RADIUS)
        _sub(collision, "origin", xyz=_vec(centre), rpy="0 0 0")
        _sub(_sub(collision, "geometry"), "sphere", radius=_num(CONTACT_RADIUS))
        props = _sub(collision, f"{{{DRAKE_NS}}}proximity_properties")
        _sub(props, f"{{{DRAKE_NS}}}mu_dynamic", value=_num(FRICTION))
        _sub(props, f"{{{DRAKE_NS}}}mu_static", value=_num(FRICTION))


def _joint_element(robot: ET.Element, joint: Joint, origins: dict) -> None:
    element = _sub(robot, "joint", name=joint.name, type="revolute")
    _sub(element, "parent", link=joint.parent)
    _sub(element, "child", link=joint.child)
    _sub(element, "origin", xyz=_vec(origins[joint.child] - origins[joint.parent]), rpy="0 0 0")
    _sub(element, "axis", xyz=_vec(joint.axis_sign * np.array(AXES[joint.axis])))
    _sub(
        element,
        "limit",
        lower=_num(joint.lower),
        upper=_num(joint.upper),
        velocity=_num(joint.velocity),
        effort=_num(joint.effort),
    )
    _sub(element, "dynamics", damping=_num(joint.damping))


def _transmission_element(robot: ET.Element, joint: Joint) -> None:
    element = _sub(robot, "transmission", name=f"{joint.name}_transmission")
    _sub(element, "type").text = "transmission_interface/SimpleTransmission"
    joint_el = _sub(element, "joint", name=joint.name)
    _sub(joint_el, "hardwareInterface").text = "EffortJointInterface"
    actuator = _sub(element, "actuator", name=f"{joint.name}_actuator")
    _sub(actuator, "mechanicalReduction").text = "1"


def reroot(bodies: list[Body], joints: list[Joint], root: str) -> list[Body]:
    """Makes ``root`` the root link: each joint on the path from the old root
    to it is reversed (parent and child swapped, axis negated so the joint's
    angle means the same rotation). Returns the bodies with ``root`` first."""
    by_child = {j.child: j for j in joints}
    origins = {b.name: b.origin for b in bodies}
    body = root
    while body in by_child:
        joint = by_child[body]
        body = joint.parent
        # A URDF joint turns about an axis through its child's frame origin:
        # the reversed joint's child (the old parent) must lie on that line.
        offset = origins[joint.parent] - origins[joint.child]
        if np.linalg.norm(np.cross(AXES[joint.axis], offset)) > 1e-12:
            raise ValueError(f"--root {root}: joint {joint.name} cannot be reversed in URDF "
                             f"({joint.parent} is off its axis)")
        joint.parent, joint.child = joint.child, joint.parent
        joint.axis_sign = -joint.axis_sign
    return sorted(bodies, key=lambda b: b.name != root)


def generate_urdf(root: str = "pelvis") -> str:
    """Returns the text of hyon_humanoid.urdf, or with another ``root`` link
    the same robot rooted there."""
    bodies, joints, sole_frames = build_model()
    names = [b.name for b in bodies]
    if root not in names:
        raise ValueError(f"--root {root}: no such link; links: {', '.join(names)}")
    bodies = reroot(bodies, joints, root)
    ET.register_namespace("drake", DRAKE_NS)
    name = "hyon_humanoid" if root == "pelvis" else f"hyon_humanoid_{root}_root"
    robot = ET.Element("robot", {"name": name})
    robot.append(
        ET.Comment(" Generated by models/generate_humanoid.py; edit the generator, not this file. ")
    )
    for name, rgba in MATERIALS.items():
        material = _sub(robot, "material", name=name)
        _sub(material, "color", rgba=_vec(rgba, 3))

    contacts: dict = {}
    for name, (link, xyz) in sole_frames.items():
        if name in SOLE_CORNER_FRAMES:
            contacts.setdefault(link, []).append((f"{name}_contact", xyz))

    origins = {b.name: b.origin for b in bodies}
    joint_by_child = {j.child: j for j in joints}
    for body in bodies:
        _link_element(robot, body, contacts.get(body.name, []))
        if body.name in joint_by_child:
            _joint_element(robot, joint_by_child[body.name], origins)
    for name, (link, xyz) in sole_frames.items():
        _sub(robot, "frame", name=name, link=link, xyz=_vec(xyz), rpy="0 0 0")
    for joint in joints:
        _transmission_element(robot, joint)

    ET.indent(robot, space="  ")
    text = ET.tostring(robot, encoding="unicode")
    return '<?xml version="1.0"?>\n' + text + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--check",
        action="store_true",
        help="exit with status 1 if the committed URDF differs from the generated one",
    )
    parser.add_argument("--root", default="pelvis", help="the root link (default: pelvis, the "
                        "shipped model); another root needs --output")
    parser.add_argument("--output", type=Path, help="the file to write (default: the shipped URDF)")
    args = parser.parse_args(argv)
    if args.root != "pelvis" and (args.output is None or args.check):
        parser.error("--root other than pelvis writes another model: give --output, not --check")
    try:
        text = generate_urdf(args.root)
    except ValueError as error:
        parser.error(str(error))
    if args.output is not None:
        args.output.write_text(text)
        print(f"wrote {args.output}")
        return 0
    if args.check:
        current = OUTPUT_PATH.read_text() if OUTPUT_PATH.exists() else None
        if current != text:
            print(f"{OUTPUT_PATH} is out of date; run models/generate_humanoid.py", file=sys.stderr)
            return 1
        print(f"{OUTPUT_PATH} is up to date")
        return 0
    OUTPUT_PATH.parent.mkdir(parents=True, exist_ok=True)
    OUTPUT_PATH.write_text(text)
    print(f"wrote {OUTPUT_PATH}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
