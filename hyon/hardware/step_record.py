"""The step stage's record over LCM (docs/hardware.md): the controller sends
its steps and refusals on ``<prefix>.steps`` whenever they change, and the
station's report lists them as one process's report does
(hyon.measure.report).

The record grows with each step, so it has no fixed layout: one
``lcmt_drake_signal`` of ``step<i>.<field>`` (``STEP_FIELDS``, NaN where a
field has no value yet) for each step, then ``refused<i>.time_s``, stamped
with the tick it answers."""

from __future__ import annotations

import math

from pydrake.lcm import DrakeLcm
from pydrake.systems.framework import Context, Diagram

from hyon.hardware.links import say
from hyon.measure.report import steps_section
from systems.io.lcm_signals import Signal
from systems.io.signals import stamp_us
from systems.stepping.records import Step

STEP_FIELDS = ("time_s", "foot", "landing_x_m", "landing_y_m", "reach_m", "capturable",
               "touchdown_time_s", "landed_x_m", "landed_y_m", "tilt_deg", "slide_m")


def _value(x: float | None) -> float:
    return math.nan if x is None else float(x)


def _optional(x: float) -> float | None:
    return None if math.isnan(x) else x


def steps_message(steps: tuple[Step, ...], refused: tuple[float, ...], t: float) -> Signal:
    """The record as one message stamped ``t`` [s] (module doc)."""
    names, values = [], []
    for i, s in enumerate(steps):
        landed = (math.nan, math.nan) if s.landed is None else s.landed
        names += [f"step{i}.{name}" for name in STEP_FIELDS]
        values += [s.time, s.foot, *s.landing, s.reach, float(s.capturable),
                   _value(s.touchdown_time), *landed, _value(s.tilt_deg), s.slide]
    names += [f"refused{i}.time_s" for i in range(len(refused))]
    values += [float(x) for x in refused]
    message = Signal()
    message.timestamp, message.dim = stamp_us(t), len(names)
    message.val, message.coord = tuple(float(v) for v in values), tuple(names)
    return message


def steps_of(message: Signal, num_contact_sets: int) -> tuple[list[Step], list[float]]:
    """(steps, refusal times) of a ``steps_message``; ValueError naming the
    first entry that is not where the layout puts it, or a foot that is not
    one of the ``num_contact_sets``."""
    n = len(STEP_FIELDS)
    names, values = list(message.coord), list(message.val)
    if len(names) != len(values):
        raise ValueError(f"{len(values)} values and {len(names)} names")
    count = sum(1 for name in names if name.startswith("step")) // n
    expected = [f"step{i}.{name}" for i in range(count) for name in STEP_FIELDS]
    expected += [f"refused{i}.time_s" for i in range(len(names) - len(expected))]
    for i, (name, want) in enumerate(zip(names, expected, strict=True)):
        if name != want:
            raise ValueError(f"entry {i} is {name!r}, expected {want!r}")
    steps = []
    for i in range(count):
        (time_s, foot, x, y, reach, capturable, touchdown, landed_x, landed_y, tilt,
         slide) = values[i * n:(i + 1) * n]
        if foot not in range(num_contact_sets):
            raise ValueError(f"step {i}'s foot is {foot:g}, not a contact set's index")
        steps.append(Step(time_s, int(foot), (x, y), reach, capturable > 0.5,
                          _optional(touchdown),
                          None if math.isnan(landed_x) else (landed_x, landed_y),
                          _optional(tilt), slide))
    return steps, values[count * n:]


class StepsSender:
    """The controller's side: ``send`` publishes the step stage's record
    when it differs from the last one sent (the first answer always sends
    one, so that the station knows the record is empty)."""

    def __init__(self, controller: Diagram, channel: str, lcm: DrakeLcm):
        self.stage = controller.GetSubsystemByName("stepping")
        self.channel, self.lcm = channel, lcm
        self.sent: tuple | None = None

    def send(self, root_context: Context, t: float) -> None:
        context = self.stage.GetMyContextFromRoot(root_context)
        record = (tuple(self.stage.get_steps_output_port().Eval(context)),
                  tuple(self.stage.get_steps_refused_output_port().Eval(context)))
        if record != self.sent:
            self.lcm.Publish(self.channel, steps_message(*record, t).encode())
            self.sent = record


class StepsInbox:
    """The station's side: the newest record received, and the report's
    ``steps`` of it. A message that is no record is dropped with one line."""

    def __init__(self, channel: str, lcm: DrakeLcm, labels: list[str]):
        self.channel, self.labels = channel, labels
        self.record: tuple[list[Step], list[float]] | None = None
        lcm.Subscribe(channel, self._receive)

    def _receive(self, data: bytes) -> None:
        try:
            self.record = steps_of(Signal.decode(data), len(self.labels))
        except Exception as e:  # bytes of another type, or another layout
            say(f"sim: dropped a message on {self.channel} that is no step record: "
                f"{' '.join(str(e).split())[:160]}")

    def report(self, root_context: Context) -> dict:
        """The report's ``steps`` (hyon.measure.report.steps_section), or
        nothing with one line if no record came."""
        if self.record is None:
            say(f"sim: no step record came on {self.channel}: the report lists no steps")
            return {}
        return steps_section(*self.record, self.labels)
