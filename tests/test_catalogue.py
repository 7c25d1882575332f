"""The stage catalogue (hyon.sim.catalogue) is the one list of stages: the
controller Diagram, the assembly's telemetry, the fault list, the inspector
and docs/architecture.md all agree with it, and a stage that is off is not in
the diagram."""

from __future__ import annotations

import re

import pytest
from pydrake.systems.framework import Diagram

from hyon.scenario.loading import read_scenario
from hyon.sim.build import make_assembly
from hyon.sim.catalogue import STAGES, TELEMETRY, controller_stages, fault_stages, stage
from hyon.view.inspector import inspected_systems, walk
from tests.conftest import ROOT, SCENARIOS

# stand: no optional stage; torso_push_trunk: the trunk term; step_push: the step;
# the upper-body strategy layered on the trunk scenario; the state estimator
# (switched by the value of controller.state) with the step; the share ramps
# (switched by support phases that add a face contact with a share).
CASES = {
    "stand": ("stand.yaml", "{}"),
    "trunk": ("torso_push_trunk.yaml", "{}"),
    "upper_body": ("torso_push_trunk.yaml", "{controller: {upper_body: {enabled: true}}}"),
    "stepping": ("step_push.yaml", "{}"),
    "estimated": ("step_push.yaml", "{controller: {state: estimated, imu: {body: pelvis}}}"),
    "share_ramps": ("lean_on_table.yaml", "{controller: {support_schedule: [{start: 0.0, "
                    "active_contacts: [left_foot, right_foot]}, {start: 1.0, ramp: 0.5}]}}"),
}


@pytest.fixture(scope="module", params=sorted(CASES))
def built(request):
    name, text = CASES[request.param]
    loaded = read_scenario(SCENARIOS / name, text)
    return loaded.scenario, make_assembly(loaded.scenario, SCENARIOS, name)


def subsystem_names(diagram: Diagram) -> set[str]:
    return {s.get_name() for s in diagram.GetSystems()}


def test_the_controller_holds_the_catalogues_stages_that_are_on(built):
    scenario, assembly = built
    controller = assembly.controller
    names = subsystem_names(controller)
    on = [s.name for s in controller_stages(scenario)]
    assert controller.stage_names == on
    for entry in STAGES:
        if entry.side == "controller":
            assert (entry.name in names) == entry.enabled(scenario), entry.name
        else:
            assert entry.name in subsystem_names(assembly.station), entry.name
    for name in on:  # every stage says when its input is not finite
        has_fault = controller.stage(name).HasOutputPort("fault")
        assert has_fault == stage(name).fault, name


def test_the_faults_vector_and_the_report_follow_the_catalogue(built):
    scenario, assembly = built
    controller = assembly.controller
    assert controller.fault_names == fault_stages(scenario)
    assert controller.get_faults_output_port().size() == len(controller.fault_names)
    assert assembly.measurement_logs.rows["faults"].stop - \
        assembly.measurement_logs.rows["faults"].start == len(controller.fault_names)


def test_the_telemetry_held_is_the_catalogues(built):
    scenario, assembly = built
    assert list(assembly.telemetry) == list(TELEMETRY)
    for name in TELEMETRY:
        assert assembly.controller.HasOutputPort(name), name
    for entry in STAGES:  # each stage's telemetry is an output of its side's Diagram
        side = assembly.controller if entry.side == "controller" else assembly.station
        for name in entry.telemetry if entry.enabled(scenario) else ():
            assert side.HasOutputPort(name), (entry.name, name)


def test_the_inspector_lists_the_catalogues_stages(built):
    _, assembly = built
    controller, systems = inspected_systems(assembly.diagram, assembly.stage_names)
    assert controller is assembly.controller
    found = sorted(path.rsplit("/", 1)[-1] for path in systems)
    assert found == sorted(assembly.stage_names)
    paths = dict(walk(assembly.diagram))
    for path in systems:
        assert path in paths


def test_the_architecture_doc_has_the_catalogues_table():
    text = (ROOT / "docs" / "architecture.md").read_text()
    rows = re.findall(r"^\| `([a-z_]+)` \| (\w+) \|", text, re.M)
    assert rows == [(s.name, s.side) for s in STAGES]
