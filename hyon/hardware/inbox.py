"""The latest message of one LcmSubscriberSystem, read between simulator
steps (a process driven by messages, or one in lockstep), and the LCM
handling that turns a message no subscriber can decode into one line."""

from __future__ import annotations

from drake import lcmt_drake_signal
from pydrake.common.value import AbstractValue
from pydrake.lcm import DrakeLcm
from pydrake.systems.lcm import LcmSubscriberSystem

from hyon.hardware.links import say
from systems.io.lcm_signals import Signal


class Inbox:
    """``subscriber``'s newest message as it arrives (the count of those
    seen kept here: it is the process loop's, not the diagram's)."""

    def __init__(self, subscriber: LcmSubscriberSystem, channel: str):
        self.subscriber, self.channel = subscriber, channel
        self.count = 0
        self._value = AbstractValue.Make(Signal())

    def take(self) -> lcmt_drake_signal | None:
        """The newest message received since the last ``take``, or None."""
        count = self.subscriber.WaitForMessage(self.count, self._value, 1e-9)
        if count <= self.count:
            return None
        self.count = count
        return self._value.get_value()

    def deliver(self, root_context) -> None:
        """Puts the newest message into the subscriber's state now (its
        forced update), so the step that follows reads it."""
        context = self.subscriber.GetMyMutableContextFromRoot(root_context)
        self.subscriber.ExecuteForcedEvents(context, publish=False)


def handle(lcm: DrakeLcm, timeout_ms: int) -> None:
    """Dispatches what has arrived, waiting up to ``timeout_ms``; a message
    that cannot be decoded is dropped with one line."""
    try:
        lcm.HandleSubscriptions(timeout_ms)
    except Exception as e:  # the subscriber's decoder refused the bytes
        say(f"dropped a message that is not an lcmt_drake_signal: {' '.join(str(e).split())[:160]}")
