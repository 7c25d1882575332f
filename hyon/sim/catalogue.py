"""The stage catalogue: every stage of the controller and of the station, once.

The controller Diagram makes the controller's stages in this order (each
part by its function in hyon.sim.stages, named as here), leaves out an
optional stage that its scenario key switches off, and wires each input port
a part reads to the signal it names: the output of the last part in the
diagram that provides that signal, the reader itself left aside (so the
upper-body strategy reads the CoP clamp's desired GAF and every later reader
the strategy's). The support sources provide the schedule's four signals
first (SUPPORT_SIGNALS). The joint torques the parts provide
(TORQUE_SIGNALS) are summed into ``desired_torque``.

The ``faults`` vector holds the fault flag of every stage in the diagram
that has one, in this order; the assembly holds and logs ``TELEMETRY``; the
inspector lists the stages by these names; and docs/architecture.md's table
is this one. tests/test_catalogue.py checks that they agree.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from hyon.scenario.schema import Scenario
from hyon.sim import stages as make
from hyon.sim.station import SENSOR_PORTS
from hyon.sim.support import ramped_face_contacts


@dataclass(frozen=True)
class Part:
    """One system of a stage: its name in the Diagram, the function that makes
    it, the signals its input ports read (port: signal; a port the system
    does not declare is left out) and the signals its outputs provide
    (signal: port)."""

    name: str
    make: Callable
    reads: dict[str, str] = field(default_factory=dict)
    provides: dict[str, str] = field(default_factory=dict)


def _same(*names: str) -> dict[str, str]:
    """Ports and signals of the same names."""
    return {name: name for name in names}


@dataclass(frozen=True)
class Stage:
    name: str  # the system's name in its Diagram
    side: str  # "controller" or "station"
    # What it does, with the paper's numbers: the inspector's and the docs' line.
    role: str
    # The outputs of its Diagram (controller or station) that carry what it
    # gives the logs and the viewer.
    telemetry: tuple[str, ...] = ()
    fault: bool = True  # has a ``fault`` output (non-finite input, safe output)
    # The scenario's key whose ``enabled`` switches an optional stage.
    config_key: str = ""
    # With a value, the key itself switches it: on when it has this value.
    config_value: str = ""
    # Its systems in the controller Diagram, its own first (named as the stage).
    parts: tuple[Part, ...] = ()
    # In place of a key: whether the scenario has the stage.
    switch: Callable[[Scenario], bool] | None = None

    @property
    def optional(self) -> bool:
        return bool(self.config_key) or self.switch is not None

    def enabled(self, scenario: Scenario) -> bool:
        """Whether ``scenario`` has this stage in its diagram."""
        if not self.optional:
            return True
        if self.switch is not None:
            return self.switch(scenario)
        config = scenario
        for part in self.config_key.split("."):
            config = getattr(config, part)
        if self.config_value:
            return config == self.config_value
        return bool(config.enabled)


STATE = _same("state")  # the controller Diagram's input, or the estimator's
COM = _same("com_position", "com_velocity", "contact_positions")
JOINTS = _same("contact_jacobian", "joint_positions", "joint_velocities")

STAGES = (
    Stage("state_estimator", "controller",
          "the robot state from the IMU, the encoders and the feet in stance",
          config_key="controller.state", config_value="estimated", parts=(
              Part("state_estimator", make.state_estimator, {
                  **_same("imu_attitude", "imu_angular_velocity", "imu_linear_acceleration"),
                  "joint_positions": "encoder_positions",
                  "joint_velocities": "encoder_velocities",
                  "stance_weights": "held_active_contacts"}, STATE),
              # The stance a tick late: the step's active contacts depend on the state.
              Part("stance_hold", make.stance_hold, {"u": "active_contacts"},
                   {"held_active_contacts": "y"}),
              Part("measured_torque", make.measured_torque, {"u": "measured_torque"},
                   {"measured_torque": "y"}))),
    Stage("share_ramps", "controller",
          "a face contact's share ramped in and out as the support phases add or drop it",
          fault=False, switch=lambda scenario: bool(ramped_face_contacts(scenario)), parts=(
              Part("share_ramps", make.share_ramps,
                   {"support_active_contacts": "active_contacts"},
                   _same("active_contacts", "load_share")),)),
    Stage("kinematics", "controller", "P1: CoM, contact points and J_S", parts=(
        Part("kinematics", make.kinematics, STATE, {**COM, **JOINTS}),)),
    Stage("balancer", "controller", "appendix D (D.7-D.8): the user force f_u", parts=(
        Part("balancer", make.balancer, {**COM, **_same("com_target_weights")},
             _same("user_force")),)),
    Stage("trunk_orientation", "controller",
          "a rotational spring-damper on the trunk: its moment N and joint torques",
          telemetry=("desired_moment",), config_key="controller.trunk", parts=(
              Part("trunk_orientation", make.trunk_orientation, STATE, _same(
                  "desired_moment", "trunk_torque", "trunk_lean", "trunk_jacobian")),)),
    Stage("cop_clamp", "controller", "P3, D.6, D.9: the desired GAF f_P and CoP r_P",
          telemetry=("desired_cop",), parts=(
              Part("cop_clamp", make.cop_clamp, {**_same(
                  "user_force", "com_position", "contact_positions", "active_contacts",
                  "desired_moment"), "face_shares": "load_share"},
                  {**_same("desired_gaf", "desired_cop"), "clamp_fault": "fault"}),)),
    Stage("upper_body_strategy", "controller",
          "past the CoP bound: part of the cut force kept, its moment N_u by the trunk",
          telemetry=("desired_moment",), config_key="controller.upper_body", parts=(
              Part("upper_body_strategy", make.upper_body_strategy, {
                  **_same("user_force", "desired_cop", "clamp_fault", "com_position",
                          "trunk_lean"), "clamped_gaf": "desired_gaf"},
                  _same("desired_gaf", "strategy_moment")),
              Part("upper_body_torque", make.upper_body_torque,
                   _same("trunk_jacobian", "strategy_moment"), _same("upper_body_torque")))),
    Stage("allocator", "controller", "P5 (eqs 22-24): the contact forces f_S",
          telemetry=("contact_forces", "allocation_status"), parts=(
              Part("allocator", make.allocator, {**_same(
                  "desired_gaf", "desired_cop", "contact_positions", "active_contacts",
                  "desired_moment", "com_position"), "face_shares": "load_share"},
                  _same("contact_forces", "allocation_status")),)),
    Stage("stepping", "controller",
          "P4: a capture-point step, the swing foot by a spring-damper",
          telemetry=("step_markers",), fault=False, config_key="controller.stepping", parts=(
              Part("stepping", make.stepping, {
                  **COM, **JOINTS, **_same("desired_gaf", "desired_cop"),
                  "support_active_contacts": "active_contacts",
                  "support_com_target_weights": "com_target_weights"},
                  _same("active_contacts", "com_target_weights", "swing_torque",
                        "step_markers")),)),
    Stage("reach", "controller",
          "a hand onto its scene face: its contact on at arrival, its share ramped in",
          config_key="controller.reach", parts=(
              Part("reach", make.reach, _same("hand_position", "hand_velocity",
                                              "hand_jacobian"),
                   _same("reach_torque", "load_share", "arrived")),
              Part("reach_hand", make.reach_hand, {**COM, **JOINTS},
                   _same("hand_position", "hand_velocity", "hand_jacobian")),
              Part("reach_contacts", make.reach_contacts,
                   {"support_active_contacts": "active_contacts", "arrived": "arrived"},
                   _same("active_contacts")))),
    Stage("torque_mapping", "controller", "P6 (eq 25): tau = J_S^T f_S - D qdot", parts=(
        Part("torque_mapping", make.torque_mapping, {
            **JOINTS, **_same("active_contacts", "held_joints", "held_angles",
                              "contact_forces")}, {"joint_torque": "desired_torque"}),)),
    Stage("torque_servo", "station", "the hydraulic torque loop", fault=False),
    Stage("pushes", "station", "the scenario's scheduled pushes", telemetry=("push_force",),
          fault=False),
)

# The signals the controller Diagram takes as its inputs, of the same names,
# where no part provides them: the robot state, or the station's sensors.
DIAGRAM_INPUTS = ("state", *SENSOR_PORTS)

# What the support sources provide (hyon.sim.support), before every stage.
SUPPORT_SIGNALS = ("active_contacts", "com_target_weights", "held_joints", "held_angles")
# The joint torques summed into the controller's ``desired_torque``, in this
# order: the torque mapping's (eq 25), the swing foot's, the trunk term's and
# the upper-body strategy's.
TORQUE_SIGNALS = ("joint_torque", "swing_torque", "trunk_torque", "upper_body_torque",
                  "reach_torque")

# The controller's outputs that the run holds from the last control tick,
# in the hold's order: the stages' telemetry, the moment the CoP carries
# (the trunk term's N plus the strategy's N_u; zero without the trunk term)
# and the fault flags.
TELEMETRY = ("contact_forces", "desired_cop", "desired_moment", "allocation_status", "faults")


def stage(name: str) -> Stage:
    """The catalogue's entry ``name``."""
    found = {s.name: s for s in STAGES}
    if name not in found:
        raise KeyError(f"no stage {name!r}; the stages: {', '.join(found)}")
    return found[name]


def controller_stages(scenario: Scenario) -> list[Stage]:
    """The controller's stages in ``scenario``'s diagram, in order."""
    return [s for s in STAGES if s.side == "controller" and s.enabled(scenario)]


def fault_stages(scenario: Scenario) -> list[str]:
    """The names of the ``faults`` vector's entries, in order."""
    return [s.name for s in controller_stages(scenario) if s.fault]


def stage_names(side: str | None = None) -> tuple[str, ...]:
    """Every stage's name (of one ``side``), optional ones included."""
    return tuple(s.name for s in STAGES if side in (None, s.side))
