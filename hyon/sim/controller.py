"""The controller as its own Diagram: the five stages and the support sources.

Input ``state``, the robot state [q; v] as the controller reads it; output
``desired_torque`` for the torque servo, and telemetry: ``contact_forces``
f_S, ``desired_cop`` r_P, ``faults`` (each of FAULT_STAGES' non-finite-input
flag, in that order), ``allocation_status``, ``com_target_weights`` and
``desired_moment`` (the trunk term's ground-applied moment N about the CoM
plus the upper-body strategy's N_u; zero when the trunk term is off). It owns
its own plant (the model it believes in), so it is built and tested without
the simulated one.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Diagram, DiagramBuilder, InputPort, OutputPort
from pydrake.systems.primitives import Adder, ConstantVectorSource, Multiplexer

from hyon.model.loader import RobotInfo, add_robot, finalize_robot
from hyon.scenario.errors import ScenarioError, located
from hyon.scenario.names import unknown_name
from hyon.scenario.schema import ControllerConfig, Scenario
from hyon.sim.stepping import add_stepping
from hyon.sim.support import add_support_sources, point_allocation_settings
from systems.allocation.allocator import Allocator
from systems.balancer import Balancer
from systems.cop_clamp import CopClamp
from systems.kinematics import ContactKinematics
from systems.torque_mapping import TorqueMapping
from systems.trunk_orientation import TrunkOrientation
from systems.upper_body import UpperBodyTorque

STAGE_NAMES = ("kinematics", "balancer", "cop_clamp", "allocator", "torque_mapping")
FAULT_STAGES = STAGE_NAMES
TELEMETRY = ("contact_forces", "desired_cop", "faults", "allocation_status",
             "com_target_weights", "desired_moment")


class Controller(Diagram):
    """The controller Diagram (module docstring); ``plant`` is its own model,
    ``mass`` the mass it believes in, ``stage(name)`` one of STAGE_NAMES."""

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
        add = builder.AddNamedSystem
        kinematics = add("kinematics", ContactKinematics(
            plant, instance, robot.contact_sets, c.model_error.mass_scale,
            np.array(c.model_error.com_offset)))
        mass = kinematics.total_mass
        alpha = kinematics.num_contacts
        balancer = add("balancer", Balancer(mass, alpha, c.balancer.kp, c.balancer.kd))
        cop_clamp = add("cop_clamp", CopClamp(mass, gravity, alpha, c.cop_margin,
                                              with_moment=c.trunk.enabled,
                                              lean_budget=_lean_budget(c, where)))
        weights, fixed = point_allocation_settings(scenario.robot, where)
        allocator = add("allocator", Allocator(alpha, c.allocation, c.friction_coefficient,
                                               weights, fixed, with_moment=c.trunk.enabled))
        torque_mapping = add("torque_mapping", TorqueMapping(
            robot.damping, robot.posture_stiffness, robot.q0, alpha, robot.hold_stiffness,
            robot.hold_damping, c.null_space_damping))
        support = add_support_sources(builder, scenario, robot, where)
        support, desired_torque = add_stepping(
            builder, scenario, robot, (plant, instance), kinematics, support,
            torque_mapping.get_desired_torque_output_port(), where)

        connect = builder.Connect
        for port in ("com_position", "com_velocity", "contact_positions"):
            connect(kinematics.GetOutputPort(port), balancer.GetInputPort(port))
        for port in ("com_position", "contact_positions"):
            connect(kinematics.GetOutputPort(port), cop_clamp.GetInputPort(port))
        connect(kinematics.get_contact_positions_output_port(),
                allocator.get_contact_positions_input_port())
        for port in ("contact_jacobian", "joint_positions", "joint_velocities"):
            connect(kinematics.GetOutputPort(port), torque_mapping.GetInputPort(port))
        connect(support["com_target_weights"], balancer.get_com_target_weights_input_port())
        connect(support["active_contacts"], cop_clamp.get_active_contacts_input_port())
        connect(support["active_contacts"], allocator.get_active_contacts_input_port())
        for port in ("active_contacts", "held_joints", "held_angles"):
            connect(support[port], torque_mapping.GetInputPort(port))
        connect(balancer.get_user_force_output_port(), cop_clamp.get_user_force_input_port())
        connect(cop_clamp.get_desired_gaf_output_port(), allocator.get_desired_gaf_input_port())
        connect(cop_clamp.get_desired_cop_output_port(), allocator.get_desired_cop_input_port())
        connect(allocator.get_contact_forces_output_port(),
                torque_mapping.get_contact_forces_input_port())

        stages = {"kinematics": kinematics, "balancer": balancer, "cop_clamp": cop_clamp,
                  "allocator": allocator, "torque_mapping": torque_mapping}
        faults = add("faults", Multiplexer([1] * len(FAULT_STAGES)))
        for i, name in enumerate(FAULT_STAGES):
            connect(stages[name].get_fault_output_port(), faults.get_input_port(i))

        builder.ExportInput(kinematics.get_state_input_port(), "state")
        # the step's swing torque (if stepping), then the trunk term's (if on)
        torque, moment = _add_trunk_orientation(builder, c, plant, instance, where,
                                                desired_torque)
        builder.ExportOutput(torque, "desired_torque")
        builder.ExportOutput(allocator.get_contact_forces_output_port(), "contact_forces")
        builder.ExportOutput(cop_clamp.get_desired_cop_output_port(), "desired_cop")
        builder.ExportOutput(faults.get_output_port(), "faults")
        builder.ExportOutput(allocator.get_allocation_status_output_port(), "allocation_status")
        builder.ExportOutput(support["com_target_weights"], "com_target_weights")
        builder.ExportOutput(moment, "desired_moment")
        if builder.HasSubsystemNamed("stepping"):
            builder.ExportOutput(builder.GetSubsystemByName("stepping")
                                 .get_step_markers_output_port(), "step_markers")
        builder.BuildInto(self)
        self.set_name("controller")
        self.plant = plant
        self.mass = mass
        self.num_contacts = alpha
        self.contact_labels = list(robot.contact_labels)

    def stage(self, name: str):
        """One of STAGE_NAMES, by name."""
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


def _lean_budget(c: ControllerConfig, where: str) -> tuple[float, float, float] | None:
    """The upper-body strategy's (max lean, max rate, max decel), None when off."""
    if not c.upper_body.enabled:
        return None
    if not c.trunk.enabled:
        raise ScenarioError(f"{located(where, 'controller.upper_body.enabled')}: "
                            "key 'controller.upper_body.enabled': the upper-body "
                            "strategy turns the trunk term's body; set controller.trunk "
                            "(enabled: true, body: ...)")
    return c.upper_body.max_lean, c.upper_body.max_rate, c.upper_body.max_decel


def _add_trunk_orientation(builder: DiagramBuilder, c: ControllerConfig,
                           plant: MultibodyPlant, instance, where: str,
                           torque: OutputPort) -> tuple[OutputPort, OutputPort]:
    """With ``c.trunk.enabled``: the trunk-orientation stage, its moment into
    the CoP clamp and the allocator, its joint torques added to ``torque``
    (and, with the upper-body strategy, the strategy's). Returns the desired
    torque's port (``torque`` itself when off) and the desired moment's (N,
    plus N_u with the strategy; a constant zero when off)."""
    trunk = c.trunk
    if not trunk.enabled:
        zero = builder.AddNamedSystem("desired_moment", ConstantVectorSource(np.zeros(3)))
        return torque, zero.get_output_port()
    names = [plant.get_body(i).name() for i in plant.GetBodyIndices(instance)]
    if trunk.body not in names:
        raise unknown_name(where, "controller.trunk.body", "body", trunk.body, names)
    stage = builder.AddNamedSystem("trunk_orientation", TrunkOrientation(
        plant, instance, trunk.body, trunk.kp, trunk.kd))
    builder.ConnectInput("state", stage.get_state_input_port())
    for name in ("cop_clamp", "allocator"):
        builder.Connect(stage.get_desired_moment_output_port(),
                        builder.GetSubsystemByName(name).GetInputPort("desired_moment"))
    torques = [torque, stage.get_trunk_torque_output_port()]
    moment = stage.get_desired_moment_output_port()
    if c.upper_body.enabled:
        cop_clamp = builder.GetSubsystemByName("cop_clamp")
        builder.Connect(stage.get_trunk_lean_output_port(), cop_clamp.GetInputPort("trunk_lean"))
        upper = builder.AddNamedSystem("upper_body_torque", UpperBodyTorque(torque.size()))
        builder.Connect(stage.get_trunk_jacobian_output_port(),
                        upper.get_trunk_jacobian_input_port())
        builder.Connect(cop_clamp.GetOutputPort("strategy_moment"),
                        upper.get_strategy_moment_input_port())
        torques.append(upper.get_upper_body_torque_output_port())
        moments = builder.AddNamedSystem("desired_moment", Adder(2, 3))
        builder.Connect(moment, moments.get_input_port(0))
        builder.Connect(cop_clamp.GetOutputPort("strategy_moment"), moments.get_input_port(1))
        moment = moments.get_output_port()
    total = builder.AddNamedSystem("trunk_torque_sum", Adder(len(torques), torque.size()))
    for i, port in enumerate(torques):
        builder.Connect(port, total.get_input_port(i))
    return total.get_output_port(), moment


def make_controller(scenario: Scenario, robot: RobotInfo, base_dir: Path,
                    where: str) -> Controller:
    """The controller Diagram for ``scenario``'s robot (``robot``: as loaded
    into the simulated plant, actuator order). ``where`` names the scenario
    file in errors."""
    return Controller(scenario, robot, base_dir, where)
