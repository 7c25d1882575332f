"""LeafSystems between vectors and Drake's ``lcmt_drake_signal`` (the named
doubles of systems.io.signals): ``SignalEncoder`` puts its named vector
inputs into one message stamped with the context's time; ``SignalDecoder``
checks a received message (``check_signal``) and hands out its groups, the
last good values held or zeros when it cannot be used; ``SafeCommand``
replaces a command by joint damping while a fault is raised. The messages
travel through Drake's LcmPublisherSystem and LcmSubscriberSystem.
"""

from __future__ import annotations

import functools
import io
import math
import struct
from typing import NamedTuple

import numpy as np
from drake import lcmt_drake_signal
from pydrake.common.containers import namedview
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from systems.io.signals import (
    NO_MESSAGE,
    OK,
    SILENT,
    SignalLayout,
    check_content,
    check_stamp,
    safe_command,
    stamp_s,
    stamp_us,
)
from systems.leaf_utils import SplitStage, declare_cached

# The decoder's link state: the stamp of the last good message [s] (NaN:
# none yet) and the application's wall-time silence flag.
LinkState = namedview("LinkState", ["last_good_time", "silent"])


class Content(NamedTuple):
    """A received message's checks that need only the message: ``status``
    and ``why`` from ``check_content``, its ``values`` (when OK), its
    ``stamp`` [s] and whether it is ``empty`` (the default message)."""

    status: int
    why: str
    values: np.ndarray | None
    stamp: float
    empty: bool


# lcmt_drake_signal on the wire (LCM's encoding, big-endian): the type's
# fingerprint, dim (int32), dim doubles, dim strings (each a uint32 length
# counting a trailing NUL, then the bytes and the NUL), timestamp (int64).
_FINGERPRINT = lcmt_drake_signal._get_packed_fingerprint()
_HEAD = struct.Struct(">i")
_STAMP = struct.Struct(">q")
_KNOWN_NAMES = 16  # the names blocks remembered (a process has a few layouts)


@functools.cache
def _doubles(n: int) -> struct.Struct:
    return struct.Struct(f">{n}d")


def stamp_of(data: bytes) -> int | None:
    """The ``timestamp`` [us] of an ``lcmt_drake_signal`` on the wire, its
    last field, without decoding the rest; None for bytes too short to be
    one (the decoder says what is wrong with them)."""
    return _STAMP.unpack_from(data, len(data) - 8)[0] if len(data) >= 20 else None


class Signal(lcmt_drake_signal):
    """``lcmt_drake_signal`` that is cheap to copy, encode and decode.

    Drake copies a Python message held in an AbstractValue by ``deepcopy``,
    entry by entry (132 us for a message of the sensors); its entries here
    are tuples of floats and strings, immutable, so a copy shares them.
    The generated code packs and parses every name of every message (about
    0.1 ms a message); here the names' bytes are kept for each layout seen,
    so a message of a known layout is three ``struct`` calls and one bytes
    comparison, the bytes the same as the generated code's. Give it to
    Drake's LcmSubscriberSystem and LcmPublisherSystem as the message type."""

    __slots__ = ()
    _encoded: dict[tuple[str, ...], bytes] = {}  # names -> their bytes on the wire
    _decoded: dict[bytes, tuple[str, ...]] = {}  # and back

    def __deepcopy__(self, memo) -> Signal:
        out = Signal()
        out.timestamp, out.dim = self.timestamp, self.dim
        out.val, out.coord = tuple(self.val), tuple(self.coord)
        return out

    def encode(self) -> bytes:
        names, n = self.coord, self.dim
        if not (isinstance(names, tuple) and len(names) == n == len(self.val)):
            return lcmt_drake_signal.encode(self)  # the generated code says what is wrong
        block = Signal._encoded.get(names)
        if block is None:
            block = b"".join(struct.pack(">I", len(b) + 1) + b + b"\0"
                             for b in (name.encode("utf-8") for name in names))
            if len(Signal._encoded) < _KNOWN_NAMES:
                Signal._encoded[names] = block
        return b"".join((_FINGERPRINT, _HEAD.pack(n), _doubles(n).pack(*self.val), block,
                         _STAMP.pack(self.timestamp)))

    @staticmethod
    def decode(data: bytes) -> Signal:
        data = bytes(data)
        if data[:8] == _FINGERPRINT and len(data) >= 20:
            n = _HEAD.unpack_from(data, 8)[0]
            start = 12 + 8 * n
            names = Signal._decoded.get(data[start:-8]) if 0 <= n and start <= len(data) - 8 \
                else None
            if names is not None and len(names) == n:
                out = Signal()
                out.dim, out.coord = n, names
                out.val = _doubles(n).unpack_from(data, 12)
                out.timestamp = _STAMP.unpack_from(data, len(data) - 8)[0]
                return out
        buf = io.BytesIO(data)
        out = Signal.__deepcopy__(lcmt_drake_signal.decode(buf), None)
        # Remember the names only of a message parsed to its last byte, so
        # that the quick path above gives what the generated code gives.
        if buf.tell() == len(data) and len(Signal._decoded) < _KNOWN_NAMES:
            Signal._decoded[data[12 + 8 * out.dim:-8]] = out.coord
        return out


def empty_message() -> AbstractValue:
    return AbstractValue.Make(Signal())


class SignalEncoder(LeafSystem):
    """Vector inputs named as the layout's groups; abstract output
    ``message``: one ``lcmt_drake_signal`` of all of them, in order, its
    ``timestamp`` the context's time [us]."""

    def __init__(self, layout: SignalLayout):
        super().__init__()
        self._names = tuple(layout.names)
        self._inputs = [self.DeclareVectorInputPort(group, size)
                        for group, size in layout.sizes.items()]
        self.DeclareAbstractOutputPort("message", empty_message, self._calc)

    def _calc(self, context: Context, output: AbstractValue) -> None:
        message = Signal()
        message.timestamp = stamp_us(context.get_time())
        message.val = tuple(np.concatenate([p.Eval(context) for p in self._inputs]).tolist())
        message.coord = self._names
        message.dim = len(self._names)
        output.set_value(message)

    def get_message_output_port(self):
        return self.GetOutputPort("message")


class SignalDecoderLaw(LeafSystem):
    """The decoder's law (``SignalDecoder``): abstract input ``message``;
    output ``signals`` = [the layout's values; fault; status]. The values are
    the message's when ``check_signal`` passes it, else the last good ones
    (``hold``) or zeros. Discrete state, updated every ``period``: the last
    good values and the ``LinkState``. A message is stale when its stamp is
    more than ``timeout`` behind the context's time; with ``gap_check``, one
    that follows the last good message by more than ``timeout`` is refused
    too (the controller's sensors)."""

    def __init__(self, layout: SignalLayout, period: float, timeout: float, hold: bool,
                 gap_check: bool):
        super().__init__()
        self._expected = layout.names
        self._n = layout.size
        self._timeout, self._hold, self._gap = timeout, hold, gap_check
        self._message = self.DeclareAbstractInputPort("message", empty_message())
        # The checks of the message alone, once a message: the decoder reads
        # it several times a tick (its output as time advances, its update).
        self._content = declare_cached(
            self, "message content", Content(NO_MESSAGE, "", None, 0.0, True),
            self._read_content, {self.input_port_ticket(self._message.get_index())})
        self._held = self.DeclareDiscreteState(self._n)
        self._link = self.DeclareDiscreteState(LinkState([math.nan, 0.0])[:])
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("signals", self._n + 2, self._calc)

    def _read_content(self, context: Context) -> Content:
        message = self._message.Eval(context)
        status, why = check_content(message.coord, message.val, self._expected)
        values = np.asarray(message.val, dtype=float) if status == OK else None
        return Content(status, why, values, stamp_s(message.timestamp),
                       not message.coord and not message.val)

    def check(self, context: Context) -> tuple[int, str, Content]:
        """(status, why, the message's content) of the message at the input now."""
        content = self._content.Eval(context)
        link = LinkState(context.get_discrete_state(self._link).get_value())
        if link.silent:
            return SILENT, "nothing received within the timeout", content
        if content.empty and math.isnan(link.last_good_time):
            return NO_MESSAGE, "nothing received yet", content
        if content.status != OK:
            return content.status, content.why, content
        status, why = check_stamp(content.stamp, now=context.get_time(), timeout=self._timeout,
                                  last_good=link.last_good_time if self._gap else math.nan)
        return status, why, content

    def _calc(self, context: Context, output: BasicVector) -> None:
        status, _, content = self.check(context)
        if status == OK:
            values = content.values
        elif self._hold:
            values = context.get_discrete_state(self._held).get_value()
        else:
            values = np.zeros(self._n)
        output.SetFromVector(np.concatenate([values, [float(status != OK), float(status)]]))

    def _update(self, context: Context, state) -> None:
        status, _, content = self.check(context)
        if status == OK:
            state.get_mutable_vector(self._held).SetFromVector(content.values)
            link = LinkState(state.get_vector(self._link).get_value().copy())
            link.last_good_time = content.stamp
            state.get_mutable_vector(self._link).SetFromVector(link[:])

    def set_silent(self, context: Context, silent: bool) -> None:
        """Raises (or clears) the wall-time silence flag in ``context``;
        raising it first keeps the message at the input as the last good
        one, if it is (no tick may have stored it yet)."""
        link = LinkState(context.get_discrete_state(self._link).get_value().copy())
        if silent and not link.silent:
            status, _, content = self.check(context)
            if status == OK:
                context.SetDiscreteState(self._held, content.values)
                link.last_good_time = content.stamp
        link.silent = float(silent)
        context.SetDiscreteState(self._link, link[:])


class SignalDecoder(SplitStage):
    """``SignalDecoderLaw`` and a C++ Demultiplexer: input ``message``,
    outputs named as the layout's groups, ``fault`` (1 while the message
    cannot be used) and ``status`` (systems.io.signals' codes)."""

    def __init__(self, layout: SignalLayout, period: float, timeout: float, hold: bool,
                 gap_check: bool = False):
        law = SignalDecoderLaw(layout, period, timeout, hold, gap_check)
        super().__init__("decoder", law, {**layout.sizes, "fault": 1, "status": 1})

    def check(self, context: Context) -> tuple[int, str]:
        """(status, why) now; ``context`` is this decoder's."""
        status, why, _ = self.law.check(self.GetSubsystemContext(self.law, context))
        return status, why

    def set_silent(self, context: Context, silent: bool) -> None:
        self.law.set_silent(self.law_context(context), silent)

    def get_message_input_port(self):
        return self.GetInputPort("message")

    def get_fault_output_port(self):
        return self.GetOutputPort("fault")

    def get_status_output_port(self):
        return self.GetOutputPort("status")


class SafeCommand(LeafSystem):
    """Inputs ``desired_torque``, ``joint_velocities`` (n each), ``fault``
    (1); output ``command``: the desired torque, or while the fault is
    raised the joint damping ``safe_command`` (-D qdot)."""

    def __init__(self, damping: np.ndarray):
        super().__init__()
        n = len(damping)
        self._damping = np.asarray(damping, dtype=float)
        self._desired = self.DeclareVectorInputPort("desired_torque", n)
        self._velocities = self.DeclareVectorInputPort("joint_velocities", n)
        self._fault = self.DeclareVectorInputPort("fault", 1)
        self.DeclareVectorOutputPort("command", n, self._calc)

    def _calc(self, context: Context, output: BasicVector) -> None:
        if self._fault.Eval(context)[0] > 0.5:
            output.SetFromVector(safe_command(self._damping, self._velocities.Eval(context)))
        else:
            output.SetFromVector(self._desired.Eval(context))

    def get_desired_torque_input_port(self):
        return self.GetInputPort("desired_torque")

    def get_joint_velocities_input_port(self):
        return self.GetInputPort("joint_velocities")

    def get_fault_input_port(self):
        return self.GetInputPort("fault")

    def get_command_output_port(self):
        return self.GetOutputPort("command")
