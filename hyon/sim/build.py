"""The whole diagram of a run: the station and the controller, wired, with the
logs the report is rebuilt from.

The controller reads the station's measured robot state and commands its
torque servo. Its telemetry (contact forces, desired CoP, faults, allocation
status, desired moment) is held from the last control tick by one C++
ZeroOrderHold, so logging and drawing never make the controller compute them
again at another instant.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Diagram, DiagramBuilder, OutputPort
from pydrake.systems.primitives import Demultiplexer, Multiplexer, ZeroOrderHold

from hyon.measure.monitor import MeasurementLogs, add_measurement_logs
from hyon.model.loader import RobotInfo
from hyon.scenario.schema import Scenario
from hyon.sim.controller import FAULT_STAGES, STAGE_NAMES, Controller, make_controller
from hyon.sim.station import Station, make_station
from hyon.view.live import Viewer

__all__ = ["FAULT_STAGES", "STAGE_NAMES", "TELEMETRY", "Assembly", "make_assembly"]

# The controller's telemetry ports that the logs and the viewer read, held.
TELEMETRY = ("contact_forces", "desired_cop", "desired_moment", "allocation_status", "faults")


@dataclass
class Assembly:
    diagram: Diagram
    station: Station
    controller: Controller
    plant: MultibodyPlant  # the simulated one
    robot: RobotInfo
    mass: float  # what the controller believes
    # What the report measures is rebuilt from (hyon.measure.monitor.Measurements).
    measurement_logs: MeasurementLogs
    # The holds of the controller's outputs: the telemetry's (TELEMETRY), and
    # the step markers' when they are drawn.
    holds: list[ZeroOrderHold]
    # The controller's telemetry, held from the last control tick.
    telemetry: dict[str, OutputPort]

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
        """Starts every hold at its input's initial value, so the logs' first
        sample shows the controller's first tick rather than zeros (Drake's
        ZeroOrderHold::LatchInputPortToState, which pydrake does not bind)."""
        for hold in self.holds:
            context = hold.GetMyMutableContextFromRoot(root_context)
            context.SetDiscreteState(hold.get_input_port().Eval(context))


def make_assembly(scenario: Scenario, base_dir: Path, where: str,
                  viewer: Viewer | None = None) -> Assembly:
    """Builds the whole diagram. ``where`` names the scenario file in errors;
    ``viewer`` adds Meshcat (hyon.view.live)."""
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", make_station(scenario, base_dir, where, viewer))
    robot = station.robot
    controller = builder.AddNamedSystem("controller", make_controller(
        scenario, robot, base_dir, where))
    connect = builder.Connect
    connect(station.get_state_measured_output_port(), controller.get_state_input_port())
    connect(controller.get_desired_torque_output_port(),
            station.get_desired_torque_input_port())

    # One hold samples all the telemetry at the control tick; a Demultiplexer
    # hands its parts to the logs and the viewer.
    telemetry_ports = [getattr(controller, f"get_{name}_output_port")() for name in TELEMETRY]
    sizes = [port.size() for port in telemetry_ports]
    telemetry = builder.AddNamedSystem("telemetry", Multiplexer(sizes))
    for i, port in enumerate(telemetry_ports):
        connect(port, telemetry.get_input_port(i))
    hold = builder.AddNamedSystem("sampled_telemetry", ZeroOrderHold(
        scenario.controller.period, sum(sizes)))
    connect(telemetry.get_output_port(), hold.get_input_port())
    split = builder.AddNamedSystem("sampled_telemetry_parts", Demultiplexer(sizes))
    connect(hold.get_output_port(), split.get_input_port())
    sampled = {name: split.get_output_port(i) for i, name in enumerate(TELEMETRY)}
    holds = [hold]
    measurement_logs = add_measurement_logs(
        builder, station.plant, robot, scenario.robot.floating_base, scenario.pushes,
        robot_state=station.get_state_output_port(),
        contact_results=station.get_contact_results_output_port(),
        contact_forces=sampled["contact_forces"], desired_cop=sampled["desired_cop"],
        torque=station.get_torque_output_port(),
        push_force=station.get_push_force_output_port(),
        com_target_weights=controller.get_com_target_weights_output_port(),
        desired_moment=sampled["desired_moment"],
        allocation_status=sampled["allocation_status"], faults=sampled["faults"],
        period=scenario.report.sample_period)
    if viewer is not None:
        for name in ("contact_forces", "desired_cop", "desired_moment"):
            connect(sampled[name], station.GetInputPort(name))
        if station.HasInputPort("step_markers"):  # drawn only: a hold of its own
            markers = controller.GetOutputPort("step_markers")
            marker_hold = builder.AddNamedSystem("sampled_step_markers", ZeroOrderHold(
                scenario.controller.period, markers.size()))
            connect(markers, marker_hold.get_input_port())
            connect(marker_hold.get_output_port(), station.GetInputPort("step_markers"))
            holds.append(marker_hold)

    diagram = builder.Build()
    diagram.set_name(f"hyon: {Path(where).name}")
    return Assembly(diagram, station, controller, station.plant, robot, controller.mass,
                    measurement_logs, holds, sampled)
