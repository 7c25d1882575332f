"""The latest message of one LcmSubscriberSystem, read between simulator
steps (a process driven by messages, or one in lockstep), and the LCM
handling that turns a message no subscriber can decode into one line."""

from __future__ import annotations

from drake import lcmt_drake_signal
from pydrake.lcm import DrakeLcm
from pydrake.systems.lcm import LcmSubscriberSystem

from hyon.hardware.links import say
from systems.io.lcm_signals import Signal


class Inbox:
    """``subscriber``'s newest message as it arrives, seen through a
    subscription of its own to the same channel: the raw bytes kept and
    decoded when taken (asking the subscriber, WaitForMessage, costs a
    lock, a wait and a copy each time). What it keeps is the process
    loop's, not the diagram's."""

    def __init__(self, subscriber: LcmSubscriberSystem, channel: str, lcm: DrakeLcm):
        self.subscriber, self.channel = subscriber, channel
        self.count = 0
        self._newest: bytes | None = None
        lcm.Subscribe(channel, self._receive)

    def _receive(self, data: bytes) -> None:
        self._newest = data
        self.count += 1

    def take(self) -> lcmt_drake_signal | None:
        """The newest message received since the last ``take``, or None
        (also for bytes that are no message: ``handle`` said so)."""
        data, self._newest = self._newest, None
        if data is None:
            return None
        try:
            return Signal.decode(data)
        except Exception:  # the subscriber's decoder refused them too
            return None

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
