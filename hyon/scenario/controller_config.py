"""The controller's section of the scenario file (``controller:``):
``ControllerConfig`` and the dataclasses nested in it (the balancer's gains,
the torque servos, the controller's model error and state noise, the support
schedule, and the trunk, upper-body and stepping terms), loaded with
``yaml_load_typed`` as part of ``hyon.scenario.schema.Scenario``. They set
up the controller Diagram (``hyon.sim.controller``), apart from the sections
that describe the robot and its world (``hyon.scenario.schema``).
"""

import dataclasses as dc
import math

from hyon.scenario.limits import MAX_ANGLE, MAX_DURATION_S
from hyon.scenario.yaml_schema import nonnegative, one_of, positive, ranged, vector
from systems.allocation.allocator import ALLOCATION_METHODS


@dc.dataclass
class BalancerConfig:
    """Appendix D gains, per unit mass: f = m (kp e + kd edot)."""

    kp: float = nonnegative(50.0, 1.0e4, "1/s^2")
    kd: float = nonnegative(10.0, 1.0e3, "1/s")
    # kp's and kd's factors on the CoM's world x and y (K_P = kp diag(kp_scale),
    # K_D = kd diag(kd_scale)): a foot long fore and aft and a stance wide
    # sideways want different ones.
    kp_scale: list[float] = ranged(low=0.0, high=100.0, lengths=(2,),
                                   factory=lambda: [1.0, 1.0])
    kd_scale: list[float] = ranged(low=0.0, high=100.0, lengths=(2,),
                                   factory=lambda: [1.0, 1.0])
    # The CoM target moved off the target points' centre by this (world x, y)
    # [m]: past the feet while a hand on a face carries a share.
    target_offset: list[float] = vector(lambda: [0.0, 0.0], 2, 10.0, "m")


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
class ImuConfig:
    """An IMU in the station (hyon.sim.station) on ``body``: its attitude
    q_WI (the body's true orientation turned by the mounting, as an ideal
    attitude filter gives it, plus noise), Drake's Gyroscope and
    Accelerometer, each with noise resampled every control tick, the gyro
    with a constant bias. Empty ``body``: no IMU, nothing is added."""

    body: str = ""
    # The IMU frame's orientation in the body [rad], as the estimator knows it.
    mounting_rpy: list[float] = vector(lambda: [0.0, 0.0, 0.0], 3, MAX_ANGLE, "rad")
    # The true mounting's deviation from that [rad]: the station's alone.
    mounting_error_rpy: list[float] = vector(lambda: [0.0, 0.0, 0.0], 3, MAX_ANGLE, "rad")
    # Standard deviation of the attitude's error, a rotation vector in I [rad].
    attitude_noise: float = nonnegative(0.0, 1.0, "rad")
    # The gyro's constant bias, in I [rad/s], and its noise's standard deviation.
    gyro_bias: list[float] = vector(lambda: [0.0, 0.0, 0.0], 3, 10.0, "rad/s")
    gyro_noise: float = nonnegative(0.0, 10.0, "rad/s")
    accel_noise: float = nonnegative(0.0, 100.0, "m/s^2")


@dc.dataclass
class EstimatorConfig:
    """The state estimator (systems/estimation/estimator.py), with
    ``controller.state: estimated``."""

    # [m] the leg odometry's residual test: a foot farther off is dropped.
    residual_threshold: float = positive(0.01, 1.0, "m")
    # The gyro bias the estimator knows and subtracts, in I [rad/s].
    gyro_bias: list[float] = vector(lambda: [0.0, 0.0, 0.0], 3, 10.0, "rad/s")
    # [m/s] a stance point whose implied base velocity is farther than this
    # from the IMU's prediction is not pinned (a foot rocking on an edge): it
    # neither votes nor keeps its anchor until it agrees again.
    point_speed_limit: float = positive(0.1, 100.0, "m/s")


@dc.dataclass
class ReachConfig:
    """A hand brought onto its scene face (systems.contacts.reach), its
    contact switched on at arrival and its ``face.share`` ramped in; off by
    default (docs/contacts.md)."""

    enabled: bool = False
    # The face contact it brings, by its label (robot.contacts[i].name).
    contact: str = ""
    # Where the mean of the contact's points is to come to rest, on the face
    # (the points' centres: the face plus the contact spheres' radius) [m].
    point: list[float] = vector(lambda: [0.0, 0.0, 0.0], 3, 100.0, "m")
    stiffness: float = nonnegative(400.0, 1.0e6, "N/m")
    damping: float = nonnegative(40.0, 1.0e5, "N s/m")
    max_force: float = nonnegative(60.0, 1.0e4, "N")
    # The via point's height over the point, along the face's normal [m].
    clearance: float = nonnegative(0.05, 2.0, "m")
    tolerance: float = positive(0.01, 1.0, "m")
    speed_tolerance: float = positive(0.02, 10.0, "m/s")
    dwell: float = nonnegative(0.1, 10.0, "s")
    # The share's ramp in from arrival [s].
    ramp: float = nonnegative(0.5, 100.0, "s")
    start: float = nonnegative(0.0, MAX_DURATION_S, "s")


@dc.dataclass
class ControllerConfig:
    # Control period [s] (the paper: 1 kHz, 500 Hz in its experiments).
    period: float = positive(0.001, 1.0, "s")
    # Control ticks between the station's measurement and the controller's
    # reading of it in one process (a robot's sensing latency); over LCM
    # (`hyon sim`, `hyon control`) the link itself adds one, and this is refused.
    sensing_delay_ticks: int = nonnegative(0, 100)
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
    # A joint gain over what the control tick carries on the joint's inertia
    # (hyon/model/checks/gains.py): "note" keeps it and says so; "cap" lowers
    # it to the limit; "exact" applies every damping as the sampled damper with
    # the continuous one's decay per tick, (I/dt)(1 - exp(-D dt/I)), and caps
    # the stiffness.
    tick_gains: str = one_of("note", ("note", "cap", "exact"))
    # Active contacts and joints over time; empty: everything active throughout.
    support_schedule: list[SupportPhaseConfig] = dc.field(default_factory=list)
    state_noise: StateNoise = dc.field(default_factory=StateNoise)
    trunk: TrunkConfig = dc.field(default_factory=TrunkConfig)
    upper_body: UpperBodyConfig = dc.field(default_factory=UpperBodyConfig)
    stepping: SteppingConfig = dc.field(default_factory=SteppingConfig)
    # What the controller reads: "ground_truth", the simulated plant's state
    # (with state_noise); "estimated", the IMU and the encoders through the
    # state estimator (docs/estimation.md).
    state: str = one_of("ground_truth", ("ground_truth", "estimated"))
    imu: ImuConfig = dc.field(default_factory=ImuConfig)
    estimator: EstimatorConfig = dc.field(default_factory=EstimatorConfig)
    reach: ReachConfig = dc.field(default_factory=ReachConfig)
