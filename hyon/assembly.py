"""The whole diagram of a run: the station and the controller, wired, with the
logs the report is rebuilt from.

The controller reads the station's measured robot state and commands its
torque servo. Its telemetry (contact forces, desired CoP, faults, allocation
status) is held from the last control tick by C++ ZeroOrderHolds, so logging
and drawing never make the controller compute them again at another instant.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Diagram, DiagramBuilder, OutputPort
from pydrake.systems.primitives import LogVectorOutput, VectorLogSink, ZeroOrderHold

from hyon.controller import FAULT_STAGES, STAGE_NAMES, Controller, make_controller
from hyon.live import Viewer
from hyon.monitor import MeasurementLogs, add_measurement_logs
from hyon.robot import RobotInfo
from hyon.scenario import Scenario
from hyon.station import Station, make_station

__all__ = ["FAULT_STAGES", "STAGE_NAMES", "Assembly", "make_assembly"]


@dataclass
class Assembly:
    diagram: Diagram
    station: Station
    controller: Controller
    plant: MultibodyPlant  # the simulated one
    robot: RobotInfo
    mass: float  # what the controller believes
    # What the report measures is rebuilt from (hyon.monitor.Measurements).
    measurement_logs: MeasurementLogs
    # Stages' non-finite-input flags, in FAULT_STAGES order.
    fault_log: VectorLogSink | None = None
    # The allocator's [kind, closed-form max f_z, commanded max f_z] per sample.
    allocation_log: VectorLogSink | None = None
    holds: list[ZeroOrderHold] = field(default_factory=list)

    @property
    def controller_plant(self) -> MultibodyPlant:
        return self.controller.plant

    def stage(self, name: str):
        """A controller stage (STAGE_NAMES), or the station's ``torque_servo``
        and ``pushes``."""
        if name in STAGE_NAMES:
            return self.controller.stage(name)
        return self.station.GetSubsystemByName(name)

    def latch_holds(self, root_context) -> None:
        """Starts every telemetry hold at its input's initial value, so the
        logs' first sample shows the controller's first tick rather than
        zeros (Drake's ZeroOrderHold::LatchInputPortToState, which pydrake
        does not bind)."""
        for hold in self.holds:
            context = hold.GetMyMutableContextFromRoot(root_context)
            context.SetDiscreteState(hold.get_input_port().Eval(context))


def make_assembly(scenario: Scenario, base_dir: Path, where: str,
                  viewer: Viewer | None = None) -> Assembly:
    """Builds the whole diagram. ``where`` names the scenario file in errors;
    ``viewer`` adds Meshcat (hyon.live)."""
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", make_station(scenario, base_dir, where, viewer))
    robot = station.robot
    controller = builder.AddNamedSystem("controller", make_controller(
        scenario, robot, base_dir, where))
    connect = builder.Connect
    connect(station.get_state_measured_output_port(), controller.get_state_input_port())
    connect(controller.get_desired_torque_output_port(),
            station.get_desired_torque_input_port())

    period = scenario.controller.period
    holds = []

    def sampled(port: OutputPort, name: str) -> OutputPort:
        hold = builder.AddNamedSystem(name, ZeroOrderHold(period, port.size()))
        connect(port, hold.get_input_port())
        holds.append(hold)
        return hold.get_output_port()

    contact_forces = sampled(controller.get_contact_forces_output_port(),
                             "sampled_contact_forces")
    desired_cop = sampled(controller.get_desired_cop_output_port(), "sampled_desired_cop")
    desired_moment = sampled(controller.get_desired_moment_output_port(),
                             "sampled_desired_moment")
    sample_period = scenario.report.sample_period
    measurement_logs = add_measurement_logs(
        builder, station.plant, robot, scenario.robot.floating_base, scenario.pushes,
        robot_state=station.get_state_output_port(),
        contact_results=station.get_contact_results_output_port(),
        contact_forces=contact_forces, desired_cop=desired_cop,
        torque=station.get_torque_output_port(),
        push_force=station.get_push_force_output_port(),
        com_target_weights=controller.get_com_target_weights_output_port(),
        desired_moment=desired_moment,
        period=sample_period)
    if viewer is not None:
        connect(contact_forces, station.GetInputPort("contact_forces"))
        connect(desired_cop, station.GetInputPort("desired_cop"))
        connect(desired_moment, station.GetInputPort("desired_moment"))
        if station.HasInputPort("step_markers"):
            connect(sampled(controller.GetOutputPort("step_markers"), "sampled_step_markers"),
                    station.GetInputPort("step_markers"))

    allocation_log = LogVectorOutput(
        sampled(controller.get_allocation_status_output_port(), "sampled_allocation_status"),
        builder, sample_period)
    allocation_log.set_name("allocation_log")
    fault_log = LogVectorOutput(sampled(controller.get_faults_output_port(), "sampled_faults"),
                                builder, sample_period)
    fault_log.set_name("fault_log")

    diagram = builder.Build()
    diagram.set_name(f"hyon: {Path(where).name}")
    return Assembly(diagram, station, controller, station.plant, robot, controller.mass,
                    measurement_logs, fault_log, allocation_log, holds)
