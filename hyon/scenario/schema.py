"""The scenario file format: typed dataclasses loaded with ``yaml_load_typed``.

A scenario names the robot and everything robot-specific (model file, floating
base, contact points, posture, joint groups), the controller's settings
(``hyon.scenario.controller_config``), the pushes and the duration. Drake's
own ``SimulatorConfig`` and ``MultibodyPlantConfig`` are nested as they are in
Drake's hardware_sim.
"""

import dataclasses as dc
import math

from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.analysis import SimulatorConfig

from hyon.scenario.controller_config import ControllerConfig
from hyon.scenario.limits import MAX_ANGLE, MAX_DURATION_S
from hyon.scenario.yaml_schema import (
    OneOf,
    Range,
    declare_checks,
    nonnegative,
    one_of,
    positive,
    ranged,
    vector,
)

COLLISION_MODES = ("contact_points", "model")
CONTACT_MODELS = ("point", "hydroelastic", "hydroelastic_with_fallback")
DISCRETE_CONTACT_APPROXIMATIONS = ("sap", "tamsi", "similar", "lagged", "")
PLOT_AXES = ("x", "y")
# The faces of a scene box, by the outward normal in the box's own frame.
FACE_SIDES = ("+x", "-x", "+y", "-y", "+z", "-z")
BASE_ANGLES = ("roll", "pitch", "yaw")


@dc.dataclass
class ContactPoint:
    """A preset contact point fixed on a contact body."""

    # Used for reports and visualisation, e.g. "front_outer".
    name: str = ""
    # Position of the point in the body frame [m].
    p_BS: list[float] = vector(list, 3, 100.0, "m")
    # Weight of the point in the allocator's weighted norm f^T W f (the
    # paper's W): a larger weight makes the point carry less.
    weight: float = positive(1.0, 1.0e6)
    # An explicitly given force on the ground [N, world] for this point; the
    # other points share the rest. Empty: distributed.
    force: list[float] = vector(list, (0, 3), 1.0e6, "N")


@dc.dataclass
class ContactFace:
    """The face of a scene box a contact presses on (a hand on a table top,
    a wall, a rail): its outward normal is each point's contact normal (the
    robot pushes against it, into the face) and its edges the axes of each
    point's friction pyramid."""

    # The ``scene.boxes`` entry, by name.
    box: str = ""
    # Which face, by its outward normal in the box's own frame.
    side: str = one_of("+z", FACE_SIDES)
    # The friction coefficient of the points' pyramids; none given:
    # ``controller.friction_coefficient``, the feet's.
    friction: float | None = nonnegative(None, 100.0)
    # The fraction of the weight the contact's points carry along their
    # normals together (the allocator's load share); none given: free, as
    # the least-norm forces share it.
    share: float | None = ranged(None, 0.0, 1.0)
    # The allocator's weight on the points' force across the face, relative
    # to the weight along the normal: large keeps the contact from pushing
    # sideways against the feet (docs/allocation.md, "Load shares").
    tangential_weight: float = positive(100.0, 1.0e6)


@dc.dataclass
class ContactBody:
    """A body touching the ground (a foot), or a scene face, and its preset
    contact points."""

    # Label used in reports (e.g. "left_foot"); defaults to the body name.
    name: str = ""
    body: str = ""
    # Empty: the lowest points of the body's own box or sphere collision
    # geometry (hyon.model.feet.sole_points); a mesh sole needs explicit points.
    points: list[ContactPoint] = dc.field(default_factory=list)
    # None: a foot on the ground (normal up, the pyramid along world x and y).
    face: ContactFace | None = None


@dc.dataclass
class HydraulicActuator:
    """The joint's hydraulic cylinder. With piston_area or moment_arm 0 the
    stall torque is the model's effort limit; with valve_flow 0 the speed is
    not limited."""

    piston_area: float = nonnegative(0.0, 1.0, "m^2")
    moment_arm: float = nonnegative(0.0, 10.0, "m")
    # Rated valve flow at full opening [m^3/s]: the no-load speed is Q / (A r).
    valve_flow: float = nonnegative(0.0, 1.0, "m^3/s")
    viscous_friction: float = nonnegative(0.0, 1.0e4, "N m s/rad")


@dc.dataclass
class JointGroup:
    """Joints sharing the controller's damping, posture stiffness and actuator."""

    joints: list[str] = dc.field(default_factory=list)
    # Damping injection D of eq (25) [N m s/rad].
    damping: float = nonnegative(0.0, 1.0e4, "N m s/rad")
    # Weak stiffness toward the initial posture [N m/rad] (see torque_mapping).
    posture_stiffness: float = nonnegative(0.0, 1.0e5, "N m/rad")
    actuator: HydraulicActuator = dc.field(default_factory=HydraulicActuator)
    # Local position servo (P7) used while a support phase holds the joint.
    # The damping is a discrete derivative gain acting through the servo's
    # delay and lag: on a light distal joint (a lifted foot's ankle) 10 N m s/rad
    # at 1 kHz already makes it chatter at the sampling rate.
    hold_stiffness: float = nonnegative(300.0, 1.0e6, "N m/rad")
    hold_damping: float = nonnegative(2.0, 1.0e4, "N m s/rad")
    # Effort limit of these joints' actuators [N m], overriding the model's own
    # (and the static-torque check); 0: the model's limit. A hydraulic
    # ``actuator`` sets the limit to its stall torque instead.
    effort_limit: float = nonnegative(0.0, 1.0e5, "N m")


@dc.dataclass
class Robot:
    # URDF, SDFormat or MJCF file: a path relative to the scenario file, or a
    # package:// URL resolved through ``packages``, the package.xml files
    # found upstream of the scenario and of the model, and ``package_paths``.
    model: str = ""
    # Package name -> folder, for the package:// URLs inside the model: a
    # folder relative to the scenario file, or an installed Python
    # distribution's files as dist://DISTRIBUTION/PATH, PATH relative to where
    # pip installed it, e.g. example-robot-data:
    # dist://example-robot-data/cmeel.prefix/share/example-robot-data
    packages: dict[str, str] = dc.field(default_factory=dict)
    # Extra folders searched for package.xml files (relative to the scenario).
    package_paths: list[str] = dc.field(default_factory=list)
    # Joints replaced by welds at their initial posture before the plant is
    # finalized: names or fnmatch patterns, e.g. ["*finger*", "*hand*"] (joints
    # the controller does not use, or links Drake cannot simulate).
    welds: list[str] = dc.field(default_factory=list)
    # The body that floats freely (the base).
    floating_base: str = ""
    # "contact_points": drop the model's collision geometry (URDF, SDFormat
    # or MJCF alike) and put a small sphere at every contact point. "model":
    # keep the model's own geometry. Either way geometry the model puts on the
    # world (an MJCF floor) is dropped: the ground is the scenario's.
    collision: str = one_of("contact_points", COLLISION_MODES)
    contact_sphere_radius: float = positive(0.005, 0.1, "m")
    contacts: list[ContactBody] = dc.field(default_factory=list)
    # Initial joint angles [rad] by joint name; unnamed joints start at 0.
    initial_posture: dict[str, float] = ranged(low=-MAX_ANGLE, high=MAX_ANGLE, unit="rad",
                                               factory=dict)
    # Base yaw [rad] and horizontal position [m]; its height is chosen so the
    # lowest contact geometry touches the ground.
    base_xy: list[float] = vector(lambda: [0.0, 0.0], 2, 1.0e3, "m")
    base_yaw: float = ranged(0.0, -MAX_ANGLE, MAX_ANGLE, unit="rad")
    joint_groups: dict[str, JointGroup] = dc.field(default_factory=dict)
    # Effort limit [N m] of the actuators of joints whose model gives none
    # (no limit, or effort="0").
    default_effort_limit: float = positive(200.0, 1.0e5, "N m")


@dc.dataclass
class Push:
    """A constant force on a body for a while."""

    body: str = ""
    # Point of application in the body frame [m].
    p_BQ: list[float] = vector(lambda: [0.0, 0.0, 0.0], 3, 10.0, "m")
    # Force in the world frame [N].
    force: list[float] = vector(lambda: [0.0, 0.0, 0.0], 3, 1.0e6, "N")
    start: float = nonnegative(0.0, MAX_DURATION_S, "s")
    # Required: a push without a duration is a mistake.
    duration: float = ranged(0.0, 0.0, MAX_DURATION_S, low_open=True, unit="s")


@dc.dataclass
class GroundStep:
    """A box on the ground (e.g. a step), registered for collision and visual."""

    # Centre of the box in the world frame [m].
    center: list[float] = vector(lambda: [0.0, 0.0, 0.01], 3, 1.0e3, "m")
    # Edge lengths [m].
    size: list[float] = ranged(low=0.0, high=100.0, low_open=True, unit="m", lengths=(3,),
                               factory=lambda: [0.1, 0.1, 0.02])


@dc.dataclass
class Trapdoor:
    """A platform on the ground that drops away at ``drop_time``: a foot
    standing on it loses its contact, unannounced to the controller."""

    # Centre of the platform's top face at rest, in the world frame [m].
    top_center: list[float] = vector(lambda: [0.0, 0.1, 0.02], 3, 1.0e3, "m")
    # Edge lengths [m].
    size: list[float] = ranged(low=0.0, high=100.0, low_open=True, unit="m", lengths=(3,),
                               factory=lambda: [0.3, 0.2, 0.02])
    drop_time: float = nonnegative(1.0, MAX_DURATION_S, "s")
    # How far it drops [m].
    depth: float = positive(0.02, 10.0, "m")


@dc.dataclass
class SceneBox:
    """A static box welded to the world (a table, a wall, a rail): it collides
    with the robot's contact spheres and is drawn in Meshcat and the replay."""

    # Names it in messages, in Meshcat and in the contacts that press on it.
    name: str = ""
    # Edge lengths along the box's own x, y, z [m].
    size: list[float] = ranged(low=0.0, high=100.0, low_open=True, unit="m", lengths=(3,),
                               factory=lambda: [0.5, 0.5, 0.5])
    # Centre of the box in the world frame [m], and its roll, pitch, yaw [rad].
    center: list[float] = vector(lambda: [1.0, 0.0, 0.25], 3, 1.0e3, "m")
    rpy: list[float] = vector(lambda: [0.0, 0.0, 0.0], 3, MAX_ANGLE, "rad")
    friction: float = positive(1.0, 1.0e3)


@dc.dataclass
class Scene:
    """What stands around the robot besides the ground."""

    boxes: list[SceneBox] = dc.field(default_factory=list)


@dc.dataclass
class Ground:
    friction: float = positive(1.0, 1.0e3)
    # Extra boxes on the flat ground (uneven ground, appendix C).
    steps: list[GroundStep] = dc.field(default_factory=list)
    trapdoors: list[Trapdoor] = dc.field(default_factory=list)


@dc.dataclass
class Report:
    # Samples per second of the logged signals behind the report.
    sample_period: float = positive(0.002, 10.0, "s")
    # The first seconds, while the robot settles onto its contacts, are left
    # out of the force-tracking statistics.
    settle_time: float = nonnegative(0.5, MAX_DURATION_S, "s")
    # Fallen: CoM height below this fraction of its initial height, or the
    # floating base tilted more than ``fall_tilt`` [rad].
    fall_height_fraction: float = ranged(0.8, 0.0, 1.0)
    fall_tilt: float = positive(0.785, math.pi, "rad")
    # A push has settled once the CoM's horizontal error stays below this [m].
    settle_tolerance: float = positive(0.005, 10.0, "m")


@dc.dataclass
class Plot:
    """What the Fig. 6 style figure (``--plot``) shows, in the robot's names."""

    # Horizontal axis of the CoP / CoM panel: "x" or "y" (the paper: y).
    axis: str = one_of("y", PLOT_AXES)
    # Base angle beside the torso joints: "roll", "pitch" or "yaw".
    base_angle: str = one_of("roll", BASE_ANGLES)
    # Joints beside the base angle (the paper: torso flexion).
    torso_joints: list[str] = dc.field(default_factory=list)
    # Joints of the third panel (the paper: hip ab/adduction).
    hip_joints: list[str] = dc.field(default_factory=list)


@dc.dataclass
class Scenario:
    """A simulated balance experiment."""

    # A scenario file (relative to this one) that this file's keys override.
    base_scenario: str = ""
    # Seed of every random element (sensor noise); runs are reproducible.
    random_seed: int = ranged(0, 0, 2 ** 32, high_open=True)
    # Simulated time [s], at most a day.
    duration: float = positive(10.0, MAX_DURATION_S, "s")
    simulator_config: SimulatorConfig = dc.field(
        default_factory=lambda: SimulatorConfig(target_realtime_rate=0.0))
    plant_config: MultibodyPlantConfig = dc.field(
        default_factory=lambda: MultibodyPlantConfig(
            time_step=0.001, discrete_contact_approximation="sap", contact_model="point"))
    robot: Robot = dc.field(default_factory=Robot)
    controller: ControllerConfig = dc.field(default_factory=ControllerConfig)
    ground: Ground = dc.field(default_factory=Ground)
    scene: Scene = dc.field(default_factory=Scene)
    pushes: list[Push] = dc.field(default_factory=list)
    report: Report = dc.field(default_factory=Report)
    plot: Plot = dc.field(default_factory=Plot)


def _declare_drake_checks() -> None:
    from pydrake.systems.analysis import GetIntegrationSchemes

    declare_checks(SimulatorConfig, {
        "integration_scheme": OneOf(tuple(GetIntegrationSchemes())),
        "max_step_size": Range(0.0, 1.0, low_open=True, unit="s"),
        "accuracy": Range(0.0, 1.0, low_open=True),
        # Runs start at t = 0 (the schedules and reports count from there).
        "start_time": Range(0.0, 0.0, unit="s"),
        "target_realtime_rate": Range(0.0, 1.0e6),  # 0: as fast as possible
    })
    declare_checks(MultibodyPlantConfig, {
        "time_step": Range(0.0, 0.1, low_open=True, unit="s"),  # a discrete plant
        "penetration_allowance": Range(0.0, 1.0, low_open=True, unit="m"),
        "stiction_tolerance": Range(0.0, 1.0, low_open=True, unit="m/s"),
        "contact_model": OneOf(CONTACT_MODELS),
        "discrete_contact_approximation": OneOf(DISCRETE_CONTACT_APPROXIMATIONS),
        "sap_near_rigid_threshold": Range(0.0, 1.0e3),
        "contact_surface_representation": OneOf(("polygon", "triangle")),
    })


_declare_drake_checks()
