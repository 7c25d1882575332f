"""The messages' checks as pure functions (systems/io/signals.py), and the
decoder, encoder and fault command as systems on fixed inputs, without LCM."""

from __future__ import annotations

import math

import numpy as np
import pytest
from drake import lcmt_drake_signal
from pydrake.common.value import AbstractValue

from systems.io.lcm_signals import SafeCommand, Signal, SignalDecoder, SignalEncoder
from systems.io.signals import (
    GAP,
    NO_MESSAGE,
    NOT_FINITE,
    OK,
    SILENT,
    STALE,
    WRONG_NAMES,
    WRONG_SIZE,
    SignalLayout,
    check_signal,
    safe_command,
    stamp_s,
    stamp_us,
)

LAYOUT = SignalLayout.of([("imu", ("w", "x")), ("joints", ("hip", "knee", "ankle"))])
NAMES = LAYOUT.names
VALUES = [1.0, 0.0, 0.1, 0.2, 0.3]


def test_the_layout_names_every_entry_by_its_group():
    assert NAMES == ("imu.w", "imu.x", "joints.hip", "joints.knee", "joints.ankle")
    assert LAYOUT.sizes == {"imu": 2, "joints": 3} and LAYOUT.size == 5
    parts = LAYOUT.split(np.array(VALUES))
    np.testing.assert_array_equal(parts["joints"], [0.1, 0.2, 0.3])
    assert stamp_s(stamp_us(1.234)) == 1.234


def test_a_good_message_passes():
    assert check_signal(NAMES, VALUES, NAMES, 0.5, now=0.5, last_good=0.499,
                        timeout=0.1) == (OK, "")


@pytest.mark.parametrize("names, values", [
    (NAMES[:-1], VALUES[:-1]),  # one entry short
    (NAMES, VALUES[:-1]),  # names and values disagree
    ((*NAMES, "joints.toe"), [*VALUES, 0.0]),  # one too many
])
def test_a_message_of_the_wrong_size_is_refused(names, values):
    status, why = check_signal(names, values, NAMES, 0.0)
    assert status == WRONG_SIZE and "expected 5" in why


def test_a_message_of_other_names_is_refused_naming_the_first():
    names = list(NAMES)
    names[3] = "joints.elbow"
    status, why = check_signal(names, VALUES, NAMES, 0.0)
    assert status == WRONG_NAMES
    assert "entry 3" in why and "joints.elbow" in why and "joints.knee" in why


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_non_finite_value_is_refused_naming_its_entry(bad):
    values = list(VALUES)
    values[2] = bad
    status, why = check_signal(NAMES, values, NAMES, 0.0)
    assert status == NOT_FINITE and "joints.hip" in why


def test_a_message_older_than_the_timeout_is_stale():
    assert check_signal(NAMES, VALUES, NAMES, 1.0, now=1.05, timeout=0.1)[0] == OK
    status, why = check_signal(NAMES, VALUES, NAMES, 1.0, now=1.2, timeout=0.1)
    assert status == STALE and "0.200 s old" in why


def test_a_message_stamped_ahead_of_the_receiver_by_more_than_the_timeout_is_stale():
    assert check_signal(NAMES, VALUES, NAMES, 1.05, now=1.0, timeout=0.1)[0] == OK
    status, why = check_signal(NAMES, VALUES, NAMES, 1e6, now=1.0, timeout=0.1)
    assert status == STALE and "ahead" in why


def test_a_gap_longer_than_the_timeout_since_the_last_good_message_is_refused():
    assert check_signal(NAMES, VALUES, NAMES, 1.0, now=1.0, last_good=0.95,
                        timeout=0.1)[0] == OK
    status, why = check_signal(NAMES, VALUES, NAMES, 1.0, now=1.0, last_good=0.85,
                               timeout=0.1)
    assert status == GAP and "0.150 s since" in why
    # no good message before: no gap to measure
    assert check_signal(NAMES, VALUES, NAMES, 1.0, now=1.0, timeout=0.1)[0] == OK


def test_the_fault_command_is_joint_damping_on_finite_velocities():
    np.testing.assert_array_equal(safe_command(np.array([2.0, 3.0, 4.0]),
                                               np.array([1.0, -1.0, math.nan])), [-2.0, 3.0, 0.0])


def message(names, values, t: float) -> lcmt_drake_signal:
    m = lcmt_drake_signal()
    m.timestamp, m.coord, m.val, m.dim = stamp_us(t), list(names), list(values), len(values)
    return m


def decoded(decoder: SignalDecoder, context, group: str) -> np.ndarray:
    return decoder.GetOutputPort(group).Eval(context)


def test_the_decoder_holds_the_last_good_values_and_raises_its_fault():
    decoder = SignalDecoder(LAYOUT, 0.001, 0.1, hold=True, gap_check=True)
    context = decoder.CreateDefaultContext()
    port = decoder.get_message_input_port()
    port.FixValue(context, AbstractValue.Make(lcmt_drake_signal()))
    assert decoder.get_status_output_port().Eval(context)[0] == NO_MESSAGE
    assert decoder.get_fault_output_port().Eval(context)[0] == 1.0
    port.FixValue(context, AbstractValue.Make(message(NAMES, VALUES, 0.0)))
    assert decoder.get_fault_output_port().Eval(context)[0] == 0.0
    np.testing.assert_array_equal(decoded(decoder, context, "joints"), [0.1, 0.2, 0.3])
    law_context = decoder.law_context(context)
    law_context.get_mutable_discrete_state().SetFrom(  # the tick that keeps the good message
        decoder.law.EvalUniquePeriodicDiscreteUpdate(law_context))
    bad = list(VALUES)
    bad[3] = math.nan
    port.FixValue(context, AbstractValue.Make(message(NAMES, bad, 0.0)))
    assert decoder.get_status_output_port().Eval(context)[0] == NOT_FINITE
    np.testing.assert_array_equal(decoded(decoder, context, "joints"), [0.1, 0.2, 0.3])
    assert "joints.knee" in decoder.check(context)[1]
    decoder.set_silent(context, True)
    port.FixValue(context, AbstractValue.Make(message(NAMES, VALUES, 0.0)))
    assert decoder.get_status_output_port().Eval(context)[0] == SILENT
    decoder.set_silent(context, False)
    assert decoder.get_status_output_port().Eval(context)[0] == OK


def test_the_command_decoder_gives_zero_when_it_cannot_apply_the_command():
    decoder = SignalDecoder(LAYOUT, 0.001, 0.1, hold=False)
    context = decoder.CreateDefaultContext()
    port = decoder.get_message_input_port()
    port.FixValue(context, AbstractValue.Make(message(NAMES, VALUES, 0.0)))
    np.testing.assert_array_equal(decoded(decoder, context, "joints"), [0.1, 0.2, 0.3])
    context.SetTime(0.2)  # no newer command for longer than the timeout
    assert decoder.get_status_output_port().Eval(context)[0] == STALE
    np.testing.assert_array_equal(decoded(decoder, context, "joints"), np.zeros(3))
    context.SetTime(0.0)
    port.FixValue(context, AbstractValue.Make(message(NAMES[:4], VALUES[:4], 0.0)))
    assert decoder.get_status_output_port().Eval(context)[0] == WRONG_SIZE
    np.testing.assert_array_equal(decoded(decoder, context, "joints"), np.zeros(3))


def test_the_encoder_names_and_stamps_its_message():
    encoder = SignalEncoder(LAYOUT)
    context = encoder.CreateDefaultContext()
    context.SetTime(0.25)
    encoder.GetInputPort("imu").FixValue(context, [1.0, 0.0])
    encoder.GetInputPort("joints").FixValue(context, [0.1, 0.2, 0.3])
    m = encoder.get_message_output_port().Eval(context)
    assert m.timestamp == 250000 and tuple(m.coord) == NAMES and m.dim == 5
    assert check_signal(m.coord, m.val, NAMES, stamp_s(m.timestamp)) == (OK, "")
    assert list(lcmt_drake_signal.decode(m.encode()).val) == VALUES


def test_the_safe_command_passes_the_desired_torque_without_a_fault():
    safe = SafeCommand(np.array([2.0, 3.0]))
    context = safe.CreateDefaultContext()
    safe.GetInputPort("desired_torque").FixValue(context, [5.0, 6.0])
    safe.GetInputPort("joint_velocities").FixValue(context, [1.0, 2.0])
    safe.GetInputPort("fault").FixValue(context, [0.0])
    np.testing.assert_array_equal(safe.get_command_output_port().Eval(context), [5.0, 6.0])
    safe.GetInputPort("fault").FixValue(context, [1.0])
    np.testing.assert_array_equal(safe.get_command_output_port().Eval(context), [-2.0, -6.0])


def test_signal_encodes_and_decodes_as_the_generated_code_does():
    """The same bytes out, the same message back, for a layout seen before
    and not, and the generated code's errors for a message it cannot read."""
    generated = message(["a.x", "b.é", ""], [1.5, math.nan, -2.0], 0.123)
    for _ in range(2):  # the second time, the names' bytes are known
        m = Signal()
        m.timestamp, m.coord, m.val, m.dim = generated.timestamp, ("a.x", "b.é", ""), \
            (1.5, math.nan, -2.0), 3
        assert m.encode() == generated.encode()
        back = Signal.decode(generated.encode())
        assert (back.timestamp, back.dim, back.coord) == (123000, 3, ("a.x", "b.é", ""))
        np.testing.assert_array_equal(back.val, [1.5, math.nan, -2.0])
    longer = generated.encode() + b"\0" * 8  # the generated code reads past its end
    assert Signal.decode(longer).timestamp == lcmt_drake_signal.decode(longer).timestamp
    short = message(["a.x", "b.é"], [1.5, 2.0, 3.0], 0.0)  # dim 3, two names
    m = Signal()
    m.timestamp, m.coord, m.val, m.dim = 0, tuple(short.coord), tuple(short.val), 3
    with pytest.raises(IndexError):
        m.encode()
    with pytest.raises(ValueError, match="Decode error"):
        Signal.decode(b"\0" * 24)
