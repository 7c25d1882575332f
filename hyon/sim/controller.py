"""The controller as its own Diagram: the support sources and the
catalogue's controller stages (hyon.sim.catalogue), each made by its
function in hyon.sim.stages and wired by the signals the catalogue names.

Input ``state``, the robot state [q; v] as the controller reads it (with
``controller.state: estimated`` instead the station's sensors, by their
names, catalogue.DIAGRAM_INPUTS, read by the state estimator); output
``desired_torque`` for the torque servo (the sum of the stages' joint
torques, catalogue.TORQUE_SIGNALS), and telemetry: ``contact_forces`` f_S,
``desired_cop`` r_P, ``faults`` (the fault flag of each stage in the diagram
that has one, in the catalogue's order: ``fault_names``),
``allocation_status``, ``com_target_weights`` and ``desired_moment`` (the
trunk term's ground-applied moment N about the CoM plus the upper-body
strategy's N_u; zero when the trunk term is off); with stepping,
``step_markers``. It owns its own plant (the model it believes in), so it is
built and tested without the simulated one. An optional stage that is off is
not in it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Diagram, DiagramBuilder, InputPort, OutputPort
from pydrake.systems.primitives import Adder, ConstantVectorSource, Multiplexer

from hyon.model.loader import RobotInfo, add_robot, finalize_robot
from hyon.scenario.schema import Scenario
from hyon.sim.catalogue import (
    DIAGRAM_INPUTS,
    SUPPORT_SIGNALS,
    TORQUE_SIGNALS,
    controller_stages,
    fault_stages,
)
from hyon.sim.stages import ControllerModel
from hyon.sim.support import add_support_sources, face_normals

Signals = dict[str, OutputPort]  # what one part provides, by signal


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
        model = ControllerModel(scenario, plant, instance, robot, where)

        # Per contact body, the normal of the face it presses on (None: a ground
        # foot), along which its contact forces push.
        self.face_normals = face_normals(scenario)
        support = add_support_sources(builder, scenario, robot, where, (plant, instance))
        provided: list[Signals] = [{name: support[name] for name in SUPPORT_SIGNALS}]
        stages = controller_stages(scenario)
        built, parts = {}, []
        for stage in stages:
            for part in stage.parts:
                system = builder.AddNamedSystem(part.name, part.make(model, built))
                built[part.name] = system
                parts.append((part, system))
                provided.append({signal: system.GetOutputPort(port)
                                 for signal, port in part.provides.items()})
        inputs: list[str] = []  # the Diagram's inputs, in the order they are exported
        # Each port a part reads: the last provider of its signal, the part left out.
        for i, (part, system) in enumerate(parts):  # provided[i + 1] is the part's own
            providers = provided[:i + 1] + provided[i + 2:]
            for port, signal in part.reads.items():
                if not system.HasInputPort(port):  # e.g. no desired moment without the trunk term
                    continue
                source = next((outputs[signal] for outputs in reversed(providers)
                               if signal in outputs), None)
                if source is None and signal in DIAGRAM_INPUTS:  # its first reader exports it
                    if signal in inputs:
                        builder.ConnectInput(signal, system.GetInputPort(port))
                    else:
                        builder.ExportInput(system.GetInputPort(port), signal)
                        inputs.append(signal)
                    continue
                if source is None:
                    raise KeyError(f"{part.name}.{port} reads {signal!r}, which no part "
                                   "provides")
                builder.Connect(source, system.GetInputPort(port))
        final = {signal: port for outputs in provided for signal, port in outputs.items()}

        torques = [final[name] for name in TORQUE_SIGNALS if name in final]
        torque = torques[0] if len(torques) == 1 else add_sum(builder, "torque_sum", torques)
        self.stage_names = [s.name for s in stages]
        self.fault_names = fault_stages(scenario)
        faults = builder.AddNamedSystem("faults", Multiplexer([1] * len(self.fault_names)))
        for i, name in enumerate(self.fault_names):
            builder.Connect(built[name].GetOutputPort("fault"), faults.get_input_port(i))

        builder.ExportOutput(torque, "desired_torque")
        for name in ("contact_forces", "desired_cop"):
            builder.ExportOutput(final[name], name)
        builder.ExportOutput(faults.get_output_port(), "faults")
        for name in ("allocation_status", "com_target_weights"):
            builder.ExportOutput(final[name], name)
        builder.ExportOutput(add_desired_moment(builder, final), "desired_moment")
        if "step_markers" in final:
            builder.ExportOutput(final["step_markers"], "step_markers")
        builder.BuildInto(self)
        self.set_name("controller")
        self.plant = plant
        self.mass = built["kinematics"].total_mass
        self.num_contacts = built["kinematics"].num_contacts
        self.contact_labels = list(robot.contact_labels)
        self.input_names = inputs
        # Holds inside the controller, latched to the first tick with the build's.
        self.holds = [built[name] for name in ("stance_hold",) if name in built]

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


def add_desired_moment(builder: DiagramBuilder, final: Signals) -> OutputPort:
    """The moment the telemetry shows: the trunk term's N, plus the upper-body
    strategy's N_u with it (a constant zero without the trunk term)."""
    if "desired_moment" not in final:
        return builder.AddNamedSystem("desired_moment", ConstantVectorSource(
            np.zeros(3))).get_output_port()
    if "strategy_moment" not in final:
        return final["desired_moment"]
    return add_sum(builder, "desired_moment", [final["desired_moment"],
                                               final["strategy_moment"]])


def add_sum(builder: DiagramBuilder, name: str, ports: list[OutputPort]) -> OutputPort:
    """A C++ Adder of ``ports``, in their order."""
    adder = builder.AddNamedSystem(name, Adder(len(ports), ports[0].size()))
    for i, port in enumerate(ports):
        builder.Connect(port, adder.get_input_port(i))
    return adder.get_output_port()


def make_controller(scenario: Scenario, robot: RobotInfo, base_dir: Path,
                    where: str) -> Controller:
    """The controller Diagram for ``scenario``'s robot (``robot``: as loaded
    into the simulated plant, actuator order). ``where`` names the scenario
    file in errors."""
    return Controller(scenario, robot, base_dir, where)
