"""The scenario file format: typed dataclasses loaded with ``yaml_load_typed``.

A scenario names the robot and everything robot-specific (model file, floating
base, contact points, posture, joint groups), the controller's settings, the
pushes and the duration. Drake's own ``SimulatorConfig`` and
``MultibodyPlantConfig`` are nested as they are in Drake's hardware_sim.
"""


import dataclasses as dc

from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.analysis import SimulatorConfig


@dc.dataclass
class ContactPoint:
    """A preset contact point fixed on a contact body."""

    # Used for reports and visualisation, e.g. "front_outer".
    name: str = ""
    # Position of the point in the body frame [m].
    p_BS: list[float] = dc.field(default_factory=list)


@dc.dataclass
class ContactBody:
    """A body touching the ground (a foot) and its preset contact points."""

    # Label used in reports (e.g. "left_foot"); defaults to the body name.
    name: str = ""
    body: str = ""
    points: list[ContactPoint] = dc.field(default_factory=list)


@dc.dataclass
class JointGroup:
    """Joints sharing the controller's damping and posture stiffness."""

    joints: list[str] = dc.field(default_factory=list)
    # Damping injection D of eq (25) [N m s/rad].
    damping: float = 0.0
    # Weak stiffness toward the initial posture [N m/rad] (see torque_mapping).
    posture_stiffness: float = 0.0


@dc.dataclass
class Robot:
    # URDF or SDFormat file: a path relative to the scenario file, or a
    # package:// URL resolved through the package.xml files found upstream of
    # the scenario and in ``package_paths``.
    model: str = ""
    # Extra folders searched for package.xml files (relative to the scenario).
    package_paths: list[str] = dc.field(default_factory=list)
    # The body that floats freely (the base).
    floating_base: str = ""
    # "contact_points": drop the model's collision geometry and put a small
    # sphere at every contact point. "model": keep the model's own geometry.
    collision: str = "contact_points"
    contact_sphere_radius: float = 0.005
    contacts: list[ContactBody] = dc.field(default_factory=list)
    # Initial joint angles [rad] by joint name; unnamed joints start at 0.
    initial_posture: dict[str, float] = dc.field(default_factory=dict)
    # Base yaw [rad] and horizontal position [m]; its height is chosen so the
    # lowest contact geometry touches the ground.
    base_xy: list[float] = dc.field(default_factory=lambda: [0.0, 0.0])
    base_yaw: float = 0.0
    joint_groups: dict[str, JointGroup] = dc.field(default_factory=dict)
    # Effort limit [N m] of the actuators added when the model declares none.
    default_effort_limit: float = 200.0


@dc.dataclass
class Balancer:
    """Appendix D gains, per unit mass: f = m (kp e + kd edot)."""

    kp: float = 50.0  # [1/s^2]
    kd: float = 10.0  # [1/s]


@dc.dataclass
class TorqueServo:
    # First-order torque-loop bandwidth [Hz]; .inf for an ideal servo.
    bandwidth_hz: float = 50.0


@dc.dataclass
class Controller:
    # Control period [s] (the paper: 1 kHz, 500 Hz in its experiments).
    period: float = 0.001
    balancer: Balancer = dc.field(default_factory=Balancer)
    # Inward margin of the support polygon for the desired CoP [m] (D.9).
    cop_margin: float = 0.01
    # "pseudo_inverse" (eqs 22-24) or "feasible" (push-only, friction pyramid).
    allocation: str = "pseudo_inverse"
    friction_coefficient: float = 0.8
    torque_servo: TorqueServo = dc.field(default_factory=TorqueServo)


@dc.dataclass
class Push:
    """A constant force on a body for a while."""

    body: str = ""
    # Point of application in the body frame [m].
    p_BQ: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])
    # Force in the world frame [N].
    force: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])
    start: float = 0.0
    duration: float = 0.0


@dc.dataclass
class Ground:
    friction: float = 1.0


@dc.dataclass
class Report:
    # Samples per second of the logged signals behind the report.
    sample_period: float = 0.002
    # The first seconds, while the robot settles onto its contacts, are left
    # out of the force-tracking statistics.
    settle_time: float = 0.5
    # Fallen: CoM height below this fraction of its initial height, or the
    # floating base tilted more than ``fall_tilt`` [rad].
    fall_height_fraction: float = 0.8
    fall_tilt: float = 0.785


@dc.dataclass
class Scenario:
    """A simulated balance experiment."""

    # A scenario file (relative to this one) that this file's keys override.
    base_scenario: str = ""
    # Simulated time [s].
    duration: float = 10.0
    simulator_config: SimulatorConfig = dc.field(
        default_factory=lambda: SimulatorConfig(target_realtime_rate=0.0))
    plant_config: MultibodyPlantConfig = dc.field(
        default_factory=lambda: MultibodyPlantConfig(
            time_step=0.001, discrete_contact_approximation="sap", contact_model="point"))
    robot: Robot = dc.field(default_factory=Robot)
    controller: Controller = dc.field(default_factory=Controller)
    ground: Ground = dc.field(default_factory=Ground)
    pushes: list[Push] = dc.field(default_factory=list)
    report: Report = dc.field(default_factory=Report)


COLLISION_MODES = ("contact_points", "model")
CONTACT_MODELS = ("point", "hydroelastic", "hydroelastic_with_fallback")
DISCRETE_CONTACT_APPROXIMATIONS = ("sap", "tamsi", "similar", "lagged", "")




