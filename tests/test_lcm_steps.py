"""The step stage's record over LCM (hyon.hardware.step_record): its message
round trip, its refusals, and a stepping run split over memq:// whose
station report lists the steps the controller's stage took."""

from __future__ import annotations

import pytest
from pydrake.lcm import DrakeLcm

from hyon.hardware.controller_side import ControllerLoop, make_controller_process
from hyon.hardware.links import LinkOptions
from hyon.hardware.sim_run import run_station
from hyon.hardware.step_record import StepsInbox, steps_message, steps_of
from hyon.measure.report import stepping_report
from hyon.scenario.loading import read_scenario
from systems.stepping.records import Step
from tests.conftest import SCENARIOS

TAKEN = Step(0.512, 1, (0.31, -0.12), 0.27, True, 0.712, (0.305, -0.118), 1.5, 0.002)
SWINGING = Step(1.25, 0, (0.2, 0.1), 0.19, False)  # no touch-down yet


def test_the_record_comes_back_as_it_was_sent():
    message = steps_message((TAKEN, SWINGING), (2.5, 3.0), 1.301)
    assert message.timestamp == 1301000 and message.dim == 2 * 11 + 2
    steps, refused = steps_of(message, 2)
    assert steps == [TAKEN, SWINGING] and refused == [2.5, 3.0]
    assert steps_of(steps_message((), (), 0.0), 2) == ([], [])


@pytest.mark.parametrize("change, why", [
    (lambda m: setattr(m, "coord", m.coord[:1] + ("step0.time_s",) + m.coord[2:]), "entry 1"),
    (lambda m: setattr(m, "coord", m.coord[:-1]), "values and"),
    (lambda m: setattr(m, "val", (m.val[0], 7.0) + m.val[2:]), "foot is 7"),
])
def test_a_message_that_is_no_record_is_refused(change, why):
    message = steps_message((TAKEN,), (), 1.0)
    change(message)
    with pytest.raises(ValueError, match=why):
        steps_of(message, 2)


def test_the_station_drops_a_bad_record_and_says_when_none_came(capfd):
    lcm = DrakeLcm("memq://")
    inbox = StepsInbox("robot.steps", lcm, ["left_foot", "right_foot"])
    assert inbox.report(None) == {}
    lcm.Publish("robot.steps", b"not a message")
    bad = steps_message((TAKEN,), (), 1.0)
    bad.coord = ("x",) + bad.coord[1:]
    lcm.Publish("robot.steps", bad.encode())
    lcm.HandleSubscriptions(0)
    err = capfd.readouterr().err
    assert "no step record came on robot.steps" in err
    assert err.count("dropped a message on robot.steps that is no step record") == 2
    assert "Traceback" not in err and inbox.record is None
    lcm.Publish("robot.steps", steps_message((TAKEN,), (2.0,), 1.0).encode())
    lcm.HandleSubscriptions(0)
    report = inbox.report(None)
    assert report["steps_refused_s"] == [2.0] and report["steps"][0]["foot"] == "right_foot"


def test_a_split_stepping_run_reports_the_steps_the_controller_took():
    options = LinkOptions(url="memq://", lockstep=True, timeout=5.0, wait=30.0)
    text = "{duration: 0.8, controller: {imu: {body: pelvis}}}"
    loaded = read_scenario(SCENARIOS / "step_push.yaml", text)
    lcm = DrakeLcm("memq://")
    process = make_controller_process(loaded.scenario, SCENARIOS, "step_push.yaml", lcm, options)
    loop = ControllerLoop(process, lcm, options)
    result = run_station(scenario=loaded.scenario, base_dir=SCENARIOS, where="step_push.yaml",
                         lcm=lcm, options=options, progress=False, idle=loop.poll)
    report = result.report
    own = stepping_report(process.controller, loop.context)  # the record at the last answer
    assert {k: report[k] for k in ("steps", "steps_refused_s")} == own
    # The push at 0.5 s triggers one step of the left foot, in swing at 0.8 s.
    (step,) = report["steps"]
    assert 0.5 < step["time_s"] < 0.7 and step["foot"] == "left_foot"
    assert step["reach_m"] > 0.1 and step["touchdown_time_s"] is None
