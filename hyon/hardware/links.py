"""What crosses the wire between ``hyon sim --lcm`` (the station) and
``hyon control --lcm`` (the controller): the options, the channels and the
three messages' layouts (docs/hardware.md). Both ends build the layouts
from the same scenario, so they agree on every entry's name and place.
Also the one line each end says, and the quantiles of their wall timing."""

import math
import sys
from dataclasses import dataclass, fields, replace

import numpy as np
import yaml
from pydrake.common.yaml import yaml_load_typed
from pydrake.lcm import DrakeLcm

from hyon.model.loader import RobotInfo
from hyon.scenario.errors import ScenarioError, choices, key_error
from hyon.scenario.schema import Scenario
from hyon.sim.catalogue import fault_stages
from hyon.sim.station import SENSOR_PORTS
from systems.io.signals import SignalLayout

DEFAULT_URL = "udpm://239.255.76.67:7667?ttl=0"
URL_SCHEMES = ("udpm://", "memq://")
XYZ = ("x", "y", "z")
# The allocator's status entries (systems/allocation/allocator.py, Allocator):
# the allocation's kind, the closed form's and the commanded largest vertical GAF.
ALLOCATION_STATUS = ("kind", "closed_form_max_fz", "commanded_max_fz")


@dataclass
class LinkOptions:
    """The LCM settings of ``hyon sim`` and ``hyon control``: a
    ``--link-config`` YAML file of these keys, then the command line's."""

    url: str = DEFAULT_URL  # DrakeLcm's URL: udpm://ADDR:PORT?ttl=0, or memq:// in one process
    channel_prefix: str = ""  # the channels' prefix; empty: the robot's model instance name
    lockstep: bool = False  # the station waits for each tick's command
    realtime: bool = False  # the station paced to the wall clock
    timeout: float = 0.1  # [s] a message older than this, or silence this long, is a fault
    wait: float = 60.0  # [s, wall] how long either end waits for the other to start


def check_options(options: LinkOptions) -> LinkOptions:
    """The options, or a one-line error naming the option and its valid values."""
    if not options.url.startswith(URL_SCHEMES):
        raise ScenarioError(f"--lcm {options.url}: not an LCM URL; valid: "
                            f"udpm://ADDRESS:PORT?ttl=0 (two processes) or memq:// (one)")
    for name, value in (("timeout", options.timeout), ("wait", options.wait)):
        if not (math.isfinite(value) and value > 0.0):
            raise ScenarioError(f"--{name} {value:g}: must be a positive number of seconds")
    prefix = options.channel_prefix
    if prefix and not prefix.replace("_", "").replace("-", "").replace(".", "").isalnum():
        raise ScenarioError(f"--channel-prefix {prefix!r}: letters, digits, '_', '-' and "
                            "'.' only")
    return options


def load_options(config: str | None, given: dict) -> LinkOptions:
    """The options of the ``config`` YAML file (LinkOptions' keys, read by
    Drake's yaml_load_typed; None: the defaults), then the ``given`` ones
    that are not None (the command line's), checked."""
    options = LinkOptions()
    if config:
        try:
            options = yaml_load_typed(schema=LinkOptions, filename=config, defaults=options)
        except (RuntimeError, ValueError, TypeError, yaml.YAMLError) as e:
            raise ScenarioError(f"--link-config {config}: {' '.join(str(e).split())[:200]}; "
                                f"valid keys: {choices(f.name for f in fields(LinkOptions))}"
                                ) from None
    return check_options(replace(options, **{k: v for k, v in given.items() if v is not None}))


def open_lcm(options: LinkOptions) -> DrakeLcm:
    """Drake's LCM on the options' URL, or a one-line error."""
    try:
        return DrakeLcm(options.url)
    except RuntimeError as e:
        raise ScenarioError(f"--lcm {options.url}: cannot open it: "
                            f"{' '.join(str(e).split())[:200]}") from None


@dataclass(frozen=True)
class Channels:
    sensors: str
    command: str
    telemetry: str
    steps: str


def channels(options: LinkOptions, robot_name: str) -> Channels:
    """``<prefix>.sensors``, ``.command``, ``.telemetry`` and ``.steps``."""
    prefix = options.channel_prefix or robot_name
    return Channels(*(f"{prefix}.{name}" for name in ("sensors", "command", "telemetry",
                                                       "steps")))


def estimated(scenario: Scenario, where: str) -> Scenario:
    """The scenario with ``controller.state: estimated``: only the sensors
    cross the wire. It needs ``controller.imu.body``."""
    c = scenario.controller
    if not c.imu.body:
        raise ScenarioError(f"{where}: key 'controller.imu.body': the controller over LCM "
                            "reads the sensors only (controller.state: estimated), and they "
                            "need an IMU: give its body, e.g. pelvis")
    if c.sensing_delay_ticks:
        raise key_error(where, "controller.sensing_delay_ticks", "is for one process "
                        "(hyon run); over LCM the link itself reads the sensors a tick late")
    if c.state != "estimated":
        say(f"{where}: controller.state: estimated over LCM (the scenario's: {c.state})")
    return replace(scenario, controller=replace(c, state="estimated"))


def sensor_layout(robot: RobotInfo) -> SignalLayout:
    """The station's sensors, in SENSOR_PORTS order."""
    joints = tuple(robot.joint_names)
    entries = {"imu_attitude": ("w", "x", "y", "z"), "imu_angular_velocity": XYZ,
               "imu_linear_acceleration": XYZ}
    return SignalLayout.of([(name, entries.get(name, joints)) for name in SENSOR_PORTS])


def command_layout(robot: RobotInfo) -> SignalLayout:
    """The controller's desired joint torques, by joint name."""
    return SignalLayout.of([("desired_torque", robot.joint_names)])


def telemetry_layout(scenario: Scenario, robot: RobotInfo) -> SignalLayout:
    """The controller's telemetry (catalogue.TELEMETRY, the CoM target
    weights), its sensor link's fault and status, and the mass it believes in."""
    points = tuple(robot.point_labels)
    return SignalLayout.of([
        ("contact_forces", tuple(f"{p}.{a}" for p in points for a in XYZ)),
        ("desired_cop", XYZ), ("desired_moment", XYZ),
        ("allocation_status", ALLOCATION_STATUS),
        ("faults", tuple(fault_stages(scenario))),
        ("com_target_weights", points),
        ("sensor_link", ("fault", "status")),
        ("controller", ("mass_kg",)),
    ])


def say(line: str) -> None:
    """One line for people on standard error (a link's fault, its recovery)."""
    print(f"hyon: {line}", file=sys.stderr, flush=True)


def quantiles_ms(seconds) -> dict[str, float]:
    """p50, p99 and the largest of wall durations [s], in ms (NaN: none)."""
    if len(seconds) == 0:
        return {"p50": math.nan, "p99": math.nan, "max": math.nan}
    p50, p99, top = np.percentile(np.asarray(seconds) * 1e3, [50.0, 99.0, 100.0])
    return {"p50": float(p50), "p99": float(p99), "max": float(top)}
