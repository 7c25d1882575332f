"""The one build of a run's diagram, top to bottom: the station, the
controller, their wiring, the held telemetry, the logs the report is rebuilt
from, then the viewer around them; ``hyon run``, ``diagram``, ``sweep``,
``recovery-map`` and ``results`` all build through ``make_assembly``.

The controller reads the station's measured robot state and commands its
torque servo. Its telemetry (hyon.sim.catalogue.TELEMETRY) is held from the
last control tick by one C++ ZeroOrderHold, so logging and drawing never make
the controller compute it again at another instant.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ExternallyAppliedSpatialForce, MultibodyPlant
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder, OutputPort
from pydrake.systems.primitives import (
    ConstantValueSource,
    Demultiplexer,
    Multiplexer,
    ZeroOrderHold,
)

from hyon.measure.monitor import MeasurementLogs, add_measurement_logs
from hyon.model.loader import RobotInfo
from hyon.model.notes import release_notes
from hyon.scenario.controller_config import ControllerConfig
from hyon.scenario.schema import Scenario
from hyon.sim import catalogue
from hyon.sim.controller import Controller, make_controller
from hyon.sim.station import Station, make_station
from hyon.view.live import Viewer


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
    # The holds of the controller's outputs: the telemetry's, and the step
    # markers' when they are drawn.
    holds: list[ZeroOrderHold]
    # The controller's telemetry, held from the last control tick.
    telemetry: dict[str, OutputPort]

    @property
    def controller_plant(self) -> MultibodyPlant:
        return self.controller.plant

    @property
    def stage_names(self) -> list[str]:
        """The catalogue's stages in this diagram, the controller's first."""
        return [*self.controller.stage_names, *catalogue.stage_names("station")]

    def stage(self, name: str):
        """A stage of the catalogue, the controller's or the station's."""
        if name in self.controller.stage_names:
            return self.controller.stage(name)
        return self.station.GetSubsystemByName(name)


def make_assembly(scenario: Scenario, base_dir: Path, where: str,
                  viewer: Viewer | None = None) -> Assembly:
    """Builds the whole diagram: the station, the controller and their
    wiring; one hold sampling all the controller's telemetry at the control
    tick (a Demultiplexer hands its parts on by name); the logs; then
    ``viewer`` (Meshcat, hyon.view.live) around them, or an empty list of
    live pushes into the station. ``where`` names the scenario file in errors."""
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", make_station(scenario, base_dir, where))
    controller = builder.AddNamedSystem("controller", make_controller(
        scenario, station.robot, base_dir, where))
    delays: list[ZeroOrderHold] = []  # the sensing latency's, upstream first
    for name in controller.input_names:  # the state, or the sensors the estimator reads
        measured = (station.get_state_measured_output_port() if name == "state"
                    else station.get_sensor_output_port(name))
        builder.Connect(add_sensing_delay(builder, measured, scenario.controller, delays),
                        controller.GetInputPort(name))
    builder.Connect(controller.get_desired_torque_output_port(),
                    station.get_desired_torque_input_port())

    hold, telemetry = add_telemetry_hold(builder, {
        name: controller.GetOutputPort(name) for name in catalogue.TELEMETRY},
        scenario.controller.period)
    measurement_logs = add_run_logs(builder, scenario, station, telemetry,
                                    controller.get_com_target_weights_output_port(),
                                    controller.face_normals)
    # Upstream first: each is latched to its input's initial value in turn.
    holds = [*delays, *controller.holds, hold]
    if viewer is not None:
        holds += viewer.add_to(builder, station, controller, telemetry, scenario)
    if viewer is None or not viewer.adds_pushes:
        add_no_live_pushes(builder, station)
    diagram = builder.Build()
    diagram.set_name(f"hyon: {Path(where).name}")
    release_notes()  # every check of the build has passed (hyon.model.notes)
    return Assembly(diagram, station, controller, station.plant, station.robot,
                    controller.mass, measurement_logs, holds, telemetry)


def make_simulation(scenario: Scenario, base_dir: Path, where: str,
                    viewer: Viewer | None = None, initialize: bool = True
                    ) -> tuple[Assembly, Simulator]:
    """The run's diagram and its simulator, always built in the same order:
    the assembly, the scenario's simulator settings, the random seed, the
    holds latched to the first tick, the viewer's preparation, then
    (``initialize``) Initialize."""
    assembly = make_assembly(scenario, base_dir, where, viewer=viewer)
    simulator = Simulator(assembly.diagram)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    context = simulator.get_mutable_context()
    assembly.diagram.SetRandomContext(context, RandomGenerator(scenario.random_seed))
    latch_holds(assembly.holds, context)
    if viewer is not None:
        viewer.prepare(simulator, assembly)
    if initialize:
        simulator.Initialize()
    return assembly, simulator


def add_telemetry_hold(builder: DiagramBuilder, ports: dict[str, OutputPort], period: float
                       ) -> tuple[ZeroOrderHold, dict[str, OutputPort]]:
    """One C++ ZeroOrderHold sampling ``ports`` every ``period`` (a
    Multiplexer in, a Demultiplexer out); returns it and the held ports by
    name."""
    sizes = [port.size() for port in ports.values()]
    mux = builder.AddNamedSystem("telemetry", Multiplexer(sizes))
    for i, port in enumerate(ports.values()):
        builder.Connect(port, mux.get_input_port(i))
    hold = builder.AddNamedSystem("sampled_telemetry", ZeroOrderHold(period, sum(sizes)))
    builder.Connect(mux.get_output_port(), hold.get_input_port())
    split = builder.AddNamedSystem("sampled_telemetry_parts", Demultiplexer(sizes))
    builder.Connect(hold.get_output_port(), split.get_input_port())
    return hold, {name: split.get_output_port(i) for i, name in enumerate(ports)}


def add_sensing_delay(builder: DiagramBuilder, port: OutputPort, controller: ControllerConfig,
                      holds: list[ZeroOrderHold]) -> OutputPort:
    """``port`` as the controller reads it, ``controller.sensing_delay_ticks``
    control ticks late: a chain of ZeroOrderHolds at the control period
    (appended to ``holds``, to be latched with the run's), or ``port`` itself."""
    for _ in range(controller.sensing_delay_ticks):
        hold = builder.AddSystem(ZeroOrderHold(controller.period, port.size()))
        hold.set_name(f"{port.get_system().get_name()}_{port.get_name()}_delay_{len(holds)}")
        builder.Connect(port, hold.get_input_port())
        port = hold.get_output_port()
        holds.append(hold)
    return port


def add_run_logs(builder: DiagramBuilder, scenario: Scenario, station: Station,
                 telemetry: dict[str, OutputPort], com_target_weights: OutputPort,
                 face_normals: list[np.ndarray | None]) -> MeasurementLogs:
    """The logs the report is rebuilt from: the station's signals and the
    held ``telemetry`` (catalogue.TELEMETRY by name), the contact forces
    read along the ``face_normals`` the controller gives its contacts."""
    return add_measurement_logs(
        builder, station.plant, station.robot, scenario.robot.floating_base, scenario.pushes,
        robot_state=station.get_state_output_port(),
        contact_results=station.get_contact_results_output_port(),
        face_normals=face_normals,
        contact_forces=telemetry["contact_forces"], desired_cop=telemetry["desired_cop"],
        torque=station.get_torque_output_port(),
        push_force=station.get_push_force_output_port(),
        com_target_weights=com_target_weights,
        desired_moment=telemetry["desired_moment"],
        allocation_status=telemetry["allocation_status"], faults=telemetry["faults"],
        period=scenario.report.sample_period)


def add_no_live_pushes(builder: DiagramBuilder, station: Station) -> None:
    """An empty list of forces into the station's ``applied_spatial_force``."""
    none = AbstractValue.Make([ExternallyAppliedSpatialForce()])
    none.set_value([])
    source = builder.AddNamedSystem("no_live_pushes", ConstantValueSource(none))
    builder.Connect(source.get_output_port(), station.get_applied_spatial_force_input_port())


def latch_holds(holds: list[ZeroOrderHold], root_context) -> None:
    """Every hold starts at its input's initial value, so the logs' first
    sample shows the controller's first tick rather than zeros (Drake's
    ZeroOrderHold::LatchInputPortToState, which pydrake does not bind)."""
    for hold in holds:
        hold_context = hold.GetMyMutableContextFromRoot(root_context)
        hold_context.SetDiscreteState(hold.get_input_port().Eval(hold_context))
