"""The scenario file format: typed dataclasses loaded with ``yaml_load_typed``.

A scenario names the robot and everything robot-specific (model file, floating
base, contact points, posture, joint groups), the controller's settings, the
pushes and the duration. Drake's own ``SimulatorConfig`` and
``MultibodyPlantConfig`` are nested as they are in Drake's hardware_sim.
"""

import dataclasses as dc
import math

from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.analysis import SimulatorConfig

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
from systems.allocation.allocator import ALLOCATION_METHODS

MAX_DURATION_S = 86_400.0  # one day
MAX_ANGLE = 2.0 * math.pi  # [rad]
COLLISION_MODES = ("contact_points", "model")
CONTACT_MODELS = ("point", "hydroelastic", "hydroelastic_with_fallback")
DISCRETE_CONTACT_APPROXIMATIONS = ("sap", "tamsi", "similar", "lagged", "")
PLOT_AXES = ("x", "y")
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
class ContactBody:
    """A body touching the ground (a foot) and its preset contact points."""

    # Label used in reports (e.g. "left_foot"); defaults to the body name.
    name: str = ""
    body: str = ""
    # Empty: the lowest points of the body's own box or sphere collision
    # geometry (hyon.model.feet.sole_points); a mesh sole needs explicit points.
    points: list[ContactPoint] = dc.field(default_factory=list)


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
class BalancerConfig:
    """Appendix D gains, per unit mass: f = m (kp e + kd edot)."""

    kp: float = nonnegative(50.0, 1.0e4, "1/s^2")
    kd: float = nonnegative(10.0, 1.0e3, "1/s")


@dc.dataclass
class TorqueServoConfig:
    """The hydraulic torque loops (see systems/plant/torque_servo.py)."""

    # First-order torque-loop bandwidth [Hz]; .inf for an ideal servo.
    bandwidth_hz: float = positive(50.0, math.inf, "Hz")
    # Transport delay of the command [control ticks].
    delay_ticks: int = nonnegative(0, 10_000)
    # Supply pressure [Pa] (the paper's robot: up to 21 MPa).
    supply_pressure: float = positive(21.0e6, 1.0e9, "Pa")
    # Standard deviation of the torque-sensor noise [N m].
    sensor_noise: float = nonnegative(0.0, 1.0e4, "N m")


@dc.dataclass
class ModelError:
    """Deliberate errors in the controller's own model of the robot."""

    # Every body's mass is multiplied by this (1.2 = the controller believes
    # the robot 20% heavier than it is).
    mass_scale: float = ranged(1.0, 0.01, 100.0)
    # Added to every body's CoM, in the body's frame [m].
    com_offset: list[float] = vector(lambda: [0.0, 0.0, 0.0], 3, 1.0, "m")


@dc.dataclass
class StateNoise:
    """Gaussian noise on the joint state the controller reads, resampled every
    control tick (the floating base is left exact)."""

    position: float = nonnegative(0.0, 1.0, "rad")
    velocity: float = nonnegative(0.0, 100.0, "rad/s")


@dc.dataclass
class SupportPhaseConfig:
    """From ``start`` on: the active contacts (P4), the contacts the CoM is
    aimed at, and the joints held by position servos (P7)."""

    start: float = nonnegative(0.0, MAX_DURATION_S, "s")
    # Contact labels (robot.contacts[].name) whose points are active; empty: all.
    active_contacts: list[str] = dc.field(default_factory=list)
    # Contact labels whose points' centre is the CoM target; empty: the active.
    com_target: list[str] = dc.field(default_factory=list)
    # Joints taken out of the contact task, held at these angles [rad].
    held_joints: dict[str, float] = ranged(low=-MAX_ANGLE, high=MAX_ANGLE, unit="rad",
                                           factory=dict)
    # Seconds over which the CoM target and held angles move from the previous
    # phase's values.
    ramp: float = nonnegative(0.0, MAX_DURATION_S, "s")


@dc.dataclass
class TrunkConfig:
    """The trunk-orientation term (systems/trunk_orientation.py): a rotational
    spring-damper on ``body``, gains per unit of that body's composite
    rotational inertia in the initial posture. Off: no system is added."""

    enabled: bool = False
    # The body whose orientation is held (e.g. the torso, or the base).
    body: str = ""
    kp: float = nonnegative(100.0, 1.0e4, "1/s^2")
    kd: float = nonnegative(20.0, 1.0e3, "1/s")


@dc.dataclass
class UpperBodyConfig:
    """The upper-body strategy (systems/upper_body.py): the horizontal force
    D.9 would cut becomes a moment about the CoM, produced by turning the
    trunk-orientation term's body within this lean budget. Needs the trunk
    term on."""

    enabled: bool = False
    max_lean: float = positive(0.3, math.pi / 2, "rad")
    max_rate: float = positive(2.0, 100.0, "rad/s")
    # The deceleration the reversed moment is counted on to stop the lean
    # with: the strategy brakes once the lean would otherwise overrun max_lean.
    max_decel: float = positive(20.0, 1.0e4, "rad/s^2")


@dc.dataclass
class SteppingConfig:
    """A capture-point step when a push is more than the support can hold
    (systems.stepping.stage); off by default."""

    enabled: bool = False
    # A step once the capture point is past the support polygon shrunk by this
    # [m]; negative: once it is more than -margin outside the polygon.
    margin: float = ranged(-0.03, -0.5, 1.0, unit="m")
    # Reach of the swing foot's centre from where it took off [m].
    max_step_length: float = positive(0.45, 2.0, "m")
    # Trigger to touch-down [s].
    swing_time: float = positive(0.2, 5.0, "s")
    # Steps per episode (from a trigger until the CoM error stays below
    # report.settle_tolerance with the capture point inside the support).
    max_steps: int = nonnegative(1, 100)
    # Trigger to the earliest touch-down [s].
    min_swing_time: float = positive(0.1, 5.0, "s")
    # The swing foot's centre lands at least this far outboard of the stance foot's [m].
    clearance: float = nonnegative(0.15, 2.0, "m")
    lift_height: float = nonnegative(0.06, 1.0, "m")
    # The landing point is re-planned until this long before touch-down [s].
    replan_before: float = nonnegative(0.1, 5.0, "s")
    # The swing foot's task-space spring-damper, per contact point.
    stiffness: float = nonnegative(6000.0, 1.0e6, "N/m")
    damping: float = nonnegative(100.0, 1.0e5, "N s/m")
    # "points": those springs on each point; "centre": on the footprint's
    # centre, the foot's orientation with its own gains [N m/rad], [N m s/rad].
    swing_law: str = one_of("points", ("points", "centre"))
    rotation_stiffness: float = nonnegative(300.0, 1.0e5, "N m/rad")
    rotation_damping: float = nonnegative(2.0, 1.0e4, "N m s/rad")
    # While a foot swings: a rotational spring-damper between the base and
    # the stance foot, through the stance leg's joints [N m/rad], [N m s/rad].
    stance_stiffness: float = nonnegative(300.0, 1.0e5, "N m/rad")
    stance_damping: float = nonnegative(60.0, 1.0e4, "N m s/rad")
    # "relative": the hold on the stance foot's turning relative to the base;
    # "base": on the base's turning in the world, its moment cut where the CoP
    # it adds would come closer than hold_margin to the stance foot's edge [m].
    stance_hold: str = one_of("relative", ("relative", "base"))
    hold_margin: float = nonnegative(0.01, 0.5, "m")
    # Touch-down: every swing point within this height of the stance foot's [m].
    touchdown_height: float = positive(0.004, 0.5, "m")


@dc.dataclass
class ControllerConfig:
    # Control period [s] (the paper: 1 kHz, 500 Hz in its experiments).
    period: float = positive(0.001, 1.0, "s")
    balancer: BalancerConfig = dc.field(default_factory=BalancerConfig)
    # Inward margin of the support polygon for the desired CoP [m] (D.9).
    cop_margin: float = nonnegative(0.01, 1.0, "m")
    # "pseudo_inverse" (eqs 22-24) or "feasible" (push-only, friction pyramid).
    allocation: str = one_of("feasible", ALLOCATION_METHODS)
    friction_coefficient: float = positive(0.8, 100.0)
    torque_servo: TorqueServoConfig = dc.field(default_factory=TorqueServoConfig)
    model_error: ModelError = dc.field(default_factory=ModelError)
    # Apply the joint-space damping only in the contact task's null space (26).
    null_space_damping: bool = False
    # Active contacts and joints over time; empty: everything active throughout.
    support_schedule: list[SupportPhaseConfig] = dc.field(default_factory=list)
    state_noise: StateNoise = dc.field(default_factory=StateNoise)
    trunk: TrunkConfig = dc.field(default_factory=TrunkConfig)
    upper_body: UpperBodyConfig = dc.field(default_factory=UpperBodyConfig)
    stepping: SteppingConfig = dc.field(default_factory=SteppingConfig)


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
