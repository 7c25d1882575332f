"""The controller as its own Diagram: the catalogue's controller stages
(hyon.sim.catalogue) and the support sources.

Input ``state``, the robot state [q; v] as the controller reads it; output
``desired_torque`` for the torque servo, and telemetry: ``contact_forces``
f_S, ``desired_cop`` r_P, ``faults`` (the fault flag of each stage in the
diagram that has one, in the catalogue's order: ``fault_names``),
``allocation_status``, ``com_target_weights`` and ``desired_moment`` (the
trunk term's ground-applied moment N about the CoM plus the upper-body
strategy's N_u; zero when the trunk term is off); with stepping,
``step_markers``. It owns its own plant (the model it believes in), so it is
built and tested without the simulated one.

Built in the catalogue's order: kinematics, balancer, trunk term, CoP clamp,
upper-body strategy, allocator, torque mapping, the support sources and the
step; an optional stage that is off is not added.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Diagram, DiagramBuilder, InputPort, OutputPort
from pydrake.systems.primitives import Adder, ConstantVectorSource, Multiplexer

from hyon.model.checks.gains import TickGains, joint_inertias, note_tick_gains, tick_gains
from hyon.model.loader import RobotInfo, add_robot, finalize_robot
from hyon.scenario.controller_config import ControllerConfig
from hyon.scenario.errors import key_error
from hyon.scenario.names import unknown_name
from hyon.scenario.schema import Scenario
from hyon.sim.catalogue import controller_stages, fault_stages
from hyon.sim.stepping import STEP_KINEMATICS_PORTS, add_stepping
from hyon.sim.support import add_support_sources, point_allocation_settings
from systems.allocation.allocator import Allocator
from systems.balancer import Balancer
from systems.cop_clamp import CopClamp
from systems.kinematics import ContactKinematics
from systems.torque_mapping import TorqueMapping
from systems.trunk_orientation import TrunkOrientation
from systems.upper_body import UpperBodyStrategy, UpperBodyTorque


class Controller(Diagram):
    """The controller Diagram (module docstring); ``plant`` is its own model,
    ``mass`` the mass it believes in, ``stage(name)`` one of its stages,
    ``stage_names`` and ``fault_names`` the catalogue's stages it holds."""

    def __init__(self, scenario: Scenario, robot: RobotInfo, base_dir: Path, where: str):
        super().__init__()
        builder = DiagramBuilder()
        # The controller believes in its own copy of the model.
        plant = MultibodyPlant(0.0)
        instance = add_robot(plant, scenario.robot, base_dir, where, notes=False)
        plant.Finalize()
        finalize_robot(plant, scenario.robot, instance, where)
        gravity = plant.gravity_field().gravity_vector()

        c = scenario.controller
        check_upper_body(c, where)
        add = builder.AddNamedSystem
        connect = builder.Connect
        kinematics = add("kinematics", ContactKinematics(
            plant, instance, robot.contact_sets, c.model_error.mass_scale,
            np.array(c.model_error.com_offset)))
        mass, alpha = kinematics.total_mass, kinematics.num_contacts
        builder.ExportInput(kinematics.get_state_input_port(), "state")
        balancer = add("balancer", Balancer(mass, alpha, c.balancer.kp, c.balancer.kd))
        trunk = add_trunk_orientation(builder, c, plant, instance, where)
        cop_clamp = add("cop_clamp", CopClamp(mass, gravity, alpha, c.cop_margin,
                                              with_moment=trunk is not None))
        strategy = add("upper_body_strategy", UpperBodyStrategy(
            mass, gravity, c.upper_body.max_lean, c.upper_body.max_rate,
            c.upper_body.max_decel)) if c.upper_body.enabled else None
        weights, fixed = point_allocation_settings(scenario.robot, where)
        allocator = add("allocator", Allocator(alpha, c.allocation, c.friction_coefficient,
                                               weights, fixed, with_moment=trunk is not None))
        gains = checked_gains(plant, instance, robot, scenario)
        torque_mapping = add("torque_mapping", TorqueMapping(
            gains.damping, gains.stiffness, robot.q0, alpha, gains.hold_stiffness,
            gains.hold_damping, c.null_space_damping))
        support = add_support_sources(builder, scenario, robot, where, (plant, instance))

        for port in ("com_position", "com_velocity", "contact_positions"):
            connect(kinematics.GetOutputPort(port), balancer.GetInputPort(port))
        for port in ("com_position", "contact_positions"):
            connect(kinematics.GetOutputPort(port), cop_clamp.GetInputPort(port))
        connect(balancer.get_user_force_output_port(), cop_clamp.get_user_force_input_port())
        desired_gaf = cop_clamp.get_desired_gaf_output_port()
        desired_cop = cop_clamp.get_desired_cop_output_port()
        if strategy is not None:  # it takes over what D.9 cut
            connect(balancer.get_user_force_output_port(), strategy.get_user_force_input_port())
            connect(desired_gaf, strategy.get_clamped_gaf_input_port())
            connect(desired_cop, strategy.get_desired_cop_input_port())
            connect(cop_clamp.get_fault_output_port(), strategy.get_clamp_fault_input_port())
            connect(kinematics.get_com_position_output_port(),
                    strategy.get_com_position_input_port())
            connect(trunk.get_trunk_lean_output_port(), strategy.get_trunk_lean_input_port())
            desired_gaf = strategy.get_desired_gaf_output_port()
        stepping = add_stepping(builder, scenario, robot, (plant, instance), where)
        if stepping is not None:  # it overrides the support while a step is on
            for port in STEP_KINEMATICS_PORTS:
                connect(kinematics.GetOutputPort(port), stepping.GetInputPort(port))
            connect(support["active_contacts"],
                    stepping.get_support_active_contacts_input_port())
            connect(support["com_target_weights"],
                    stepping.get_support_com_target_weights_input_port())
            connect(desired_gaf, stepping.get_desired_gaf_input_port())  # the hold's CoP budget
            connect(desired_cop, stepping.get_desired_cop_input_port())
            support = {**support,
                       "active_contacts": stepping.get_active_contacts_output_port(),
                       "com_target_weights": stepping.get_com_target_weights_output_port()}
        connect(support["com_target_weights"], balancer.get_com_target_weights_input_port())
        connect(support["active_contacts"], cop_clamp.get_active_contacts_input_port())
        connect(support["active_contacts"], allocator.get_active_contacts_input_port())
        connect(kinematics.get_contact_positions_output_port(),
                allocator.get_contact_positions_input_port())
        connect(desired_gaf, allocator.get_desired_gaf_input_port())
        connect(desired_cop, allocator.get_desired_cop_input_port())
        for port in ("contact_jacobian", "joint_positions", "joint_velocities"):
            connect(kinematics.GetOutputPort(port), torque_mapping.GetInputPort(port))
        for port in ("active_contacts", "held_joints", "held_angles"):
            connect(support[port], torque_mapping.GetInputPort(port))
        connect(allocator.get_contact_forces_output_port(),
                torque_mapping.get_contact_forces_input_port())

        desired_moment = add_desired_moment(builder, trunk, strategy, cop_clamp, allocator)
        torques = [torque_mapping.get_desired_torque_output_port()]
        if stepping is not None:
            torques = [add_sum(builder, "swing_torque_sum",
                               [*torques, stepping.get_swing_torque_output_port()])]
        if trunk is not None:
            torques.append(trunk.get_trunk_torque_output_port())
        if strategy is not None:
            upper = add("upper_body_torque", UpperBodyTorque(len(robot.joint_names)))
            connect(trunk.get_trunk_jacobian_output_port(),
                    upper.get_trunk_jacobian_input_port())
            connect(strategy.get_strategy_moment_output_port(),
                    upper.get_strategy_moment_input_port())
            torques.append(upper.get_upper_body_torque_output_port())
        torque = torques[0] if len(torques) == 1 else add_sum(builder, "trunk_torque_sum",
                                                              torques)

        stages = {"kinematics": kinematics, "balancer": balancer, "trunk_orientation": trunk,
                  "cop_clamp": cop_clamp, "upper_body_strategy": strategy,
                  "allocator": allocator, "stepping": stepping,
                  "torque_mapping": torque_mapping}
        self.stage_names = [s.name for s in controller_stages(scenario)]
        self.fault_names = fault_stages(scenario)
        faults = add("faults", Multiplexer([1] * len(self.fault_names)))
        for i, name in enumerate(self.fault_names):
            connect(stages[name].get_fault_output_port(), faults.get_input_port(i))

        builder.ExportOutput(torque, "desired_torque")
        builder.ExportOutput(allocator.get_contact_forces_output_port(), "contact_forces")
        builder.ExportOutput(desired_cop, "desired_cop")
        builder.ExportOutput(faults.get_output_port(), "faults")
        builder.ExportOutput(allocator.get_allocation_status_output_port(), "allocation_status")
        builder.ExportOutput(support["com_target_weights"], "com_target_weights")
        builder.ExportOutput(desired_moment, "desired_moment")
        if stepping is not None:
            builder.ExportOutput(stepping.get_step_markers_output_port(), "step_markers")
        builder.BuildInto(self)
        self.set_name("controller")
        self.plant = plant
        self.mass = mass
        self.num_contacts = alpha
        self.contact_labels = list(robot.contact_labels)

    def stage(self, name: str):
        """One of ``stage_names``, by name."""
        return self.GetSubsystemByName(name)

    def get_state_input_port(self) -> InputPort:
        return self.GetInputPort("state")

    def get_desired_torque_output_port(self) -> OutputPort:
        return self.GetOutputPort("desired_torque")

    def get_contact_forces_output_port(self) -> OutputPort:
        return self.GetOutputPort("contact_forces")

    def get_desired_cop_output_port(self) -> OutputPort:
        return self.GetOutputPort("desired_cop")

    def get_faults_output_port(self) -> OutputPort:
        return self.GetOutputPort("faults")

    def get_allocation_status_output_port(self) -> OutputPort:
        return self.GetOutputPort("allocation_status")

    def get_com_target_weights_output_port(self) -> OutputPort:
        return self.GetOutputPort("com_target_weights")

    def get_desired_moment_output_port(self) -> OutputPort:
        return self.GetOutputPort("desired_moment")


def check_upper_body(c: ControllerConfig, where: str) -> None:
    """The upper-body strategy turns the trunk term's body: it needs the term."""
    if c.upper_body.enabled and not c.trunk.enabled:
        key = "controller.upper_body.enabled"
        raise key_error(where, key, "the upper-body strategy turns the trunk term's body; "
                        "set controller.trunk (enabled: true, body: ...)")


def add_trunk_orientation(builder: DiagramBuilder, c: ControllerConfig, plant: MultibodyPlant,
                          instance, where: str) -> TrunkOrientation | None:
    """With ``c.trunk.enabled``: the trunk-orientation stage, reading the state."""
    trunk = c.trunk
    if not trunk.enabled:
        return None
    names = [plant.get_body(i).name() for i in plant.GetBodyIndices(instance)]
    if trunk.body not in names:
        raise unknown_name(where, "controller.trunk.body", "body", trunk.body, names)
    stage = builder.AddNamedSystem("trunk_orientation", TrunkOrientation(
        plant, instance, trunk.body, trunk.kp, trunk.kd))
    builder.ConnectInput("state", stage.get_state_input_port())
    return stage


def add_desired_moment(builder: DiagramBuilder, trunk: TrunkOrientation | None,
                       strategy: UpperBodyStrategy | None, cop_clamp: CopClamp,
                       allocator: Allocator) -> OutputPort:
    """The trunk term's moment N into the CoP clamp and the allocator; returns
    the moment the telemetry shows: N, plus N_u with the strategy (a
    constant zero without the trunk term)."""
    if trunk is None:
        return builder.AddNamedSystem("desired_moment", ConstantVectorSource(
            np.zeros(3))).get_output_port()
    N = trunk.get_desired_moment_output_port()
    builder.Connect(N, cop_clamp.GetInputPort("desired_moment"))
    builder.Connect(N, allocator.GetInputPort("desired_moment"))
    if strategy is None:
        return N
    return add_sum(builder, "desired_moment", [N, strategy.get_strategy_moment_output_port()])


def add_sum(builder: DiagramBuilder, name: str, ports: list[OutputPort]) -> OutputPort:
    """A C++ Adder of ``ports``, in their order."""
    adder = builder.AddNamedSystem(name, Adder(len(ports), ports[0].size()))
    for i, port in enumerate(ports):
        builder.Connect(port, adder.get_input_port(i))
    return adder.get_output_port()


def checked_gains(plant: MultibodyPlant, instance, robot: RobotInfo, scenario: Scenario
                  ) -> TickGains:
    """The joint gains the torque mapping applies: the scenario's, checked
    against what the control tick carries on the controller's own model
    (hyon.model.checks.gains), with a note for each one over its limit."""
    inertia = joint_inertias(plant, instance, robot.joint_names)
    gains = tick_gains(inertia, robot.joint_names, scenario.robot, robot.damping,
                       robot.posture_stiffness, robot.hold_damping, robot.hold_stiffness,
                       robot.friction, scenario.controller,
                       scenario.plant_config.time_step)
    note_tick_gains(gains, inertia, robot.joint_names, scenario.controller)
    return gains


def make_controller(scenario: Scenario, robot: RobotInfo, base_dir: Path,
                    where: str) -> Controller:
    """The controller Diagram for ``scenario``'s robot (``robot``: as loaded
    into the simulated plant, actuator order). ``where`` names the scenario
    file in errors."""
    return Controller(scenario, robot, base_dir, where)
