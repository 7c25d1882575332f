"""controller.sensing_delay_ticks: at each control tick the controller reads
the station's measurement of that many ticks before (hyon/sim/build.py);
none adds nothing to the diagram."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.framework import EventStatus, LeafSystem

from hyon.hardware.links import estimated
from hyon.scenario.errors import ScenarioError
from hyon.sim import build
from tests.conftest import SCENARIOS, scenario

PERIOD = 0.001  # stand.yaml's control tick and plant step
ADD_NO_LIVE_PUSHES = build.add_no_live_pushes


class Probe(LeafSystem):
    """At every control tick, as a discrete reader (the controller's stages
    and its torque servo) sees them: the station's measured state and what
    the controller's ``state`` input is connected to."""

    def __init__(self, size: int):
        super().__init__()
        self.measured = self.DeclareVectorInputPort("measured", size)
        self.read = self.DeclareVectorInputPort("read", size)
        self.rows: list[tuple[np.ndarray, np.ndarray]] = []
        self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(PERIOD, 0.0, self._tick)

    def _tick(self, context, _) -> EventStatus:
        self.rows.append((self.measured.Eval(context).copy(), self.read.Eval(context).copy()))
        return EventStatus.DidNothing()


def readings(monkeypatch, ticks: int) -> tuple[np.ndarray, np.ndarray, int]:
    """30 ms of stand.yaml: (the measured state, the controller's reading, per
    tick; the diagram's number of systems)."""
    probes = []

    def with_probe(builder, station) -> None:
        measured = station.get_state_measured_output_port()
        delays = sorted((s for s in builder.GetSystems() if "state_measured_delay" in
                         s.get_name()), key=lambda s: s.get_name())
        assert len(delays) == ticks
        probe = builder.AddSystem(Probe(measured.size()))
        builder.Connect(measured, probe.get_input_port(0))
        builder.Connect(delays[-1].get_output_port() if delays else measured,
                        probe.get_input_port(1))
        probes.append(probe)
        ADD_NO_LIVE_PUSHES(builder, station)

    monkeypatch.setattr(build, "add_no_live_pushes", with_probe)
    loaded = scenario("stand.yaml", f"{{duration: 0.03, controller: {{sensing_delay_ticks: "
                                    f"{ticks}}}}}")
    assembly, simulator = build.make_simulation(loaded, SCENARIOS, "stand.yaml")
    simulator.AdvanceTo(0.03)
    measured, read = (np.array(rows) for rows in zip(*probes[0].rows, strict=True))
    return measured, read, len(assembly.diagram.GetSystems())


@pytest.mark.parametrize("ticks", [1, 3])
def test_the_controller_reads_the_state_ticks_late(monkeypatch, ticks: int) -> None:
    measured, read, _ = readings(monkeypatch, ticks)
    assert len(measured) > 20 and np.abs(np.diff(measured[:, 4:7], axis=0)).max() > 0.0
    np.testing.assert_array_equal(read[ticks:], measured[:-ticks])
    # Until the first ticks have passed: the state the build latched, not zeros.
    np.testing.assert_array_equal(read[:ticks], np.tile(read[0], (ticks, 1)))
    assert np.linalg.norm(read[0, :4]) == pytest.approx(1.0)  # the base's quaternion


def test_no_delay_reads_the_measurement_itself_and_adds_no_system(monkeypatch) -> None:
    measured, read, systems = readings(monkeypatch, 0)
    np.testing.assert_array_equal(read, measured)
    _, _, delayed = readings(monkeypatch, 2)
    assert delayed == systems + 2  # one hold a tick on the one state port


def test_over_lcm_it_is_refused_in_one_line() -> None:
    loaded = scenario("hip_push.yaml", "{controller: {imu: {body: pelvis}, "
                                       "sensing_delay_ticks: 1}}")
    with pytest.raises(ScenarioError, match=r"key 'controller.sensing_delay_ticks': is for one "
                                            r"process \(hyon run\)"):
        estimated(loaded, "hip_push.yaml")
