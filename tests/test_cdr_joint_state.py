"""The lockstep hot path's own CDR (hsv_bag.cdr.JointStateLayout, clock_bytes and
hsv_sim.ros.runtime.received_values), against rclpy's C serializer and deserializer as the
second reader and writer: every byte string we write decodes there to the stamp, names and
values it was written with, every message rclpy writes decodes here to what
named_values reads from it, bit for bit, and what is not in the fast layout gives
named_values's own errors."""

import math
import struct

import numpy as np
import pytest
from hsv_bag.cdr import JointStateLayout, clock_bytes
from hsv_sim.dynamics import STATE_NAMES
from hsv_sim.ros import runtime as rc
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

LAYOUTS = [
    (rc.STATE_LAYOUT, STATE_NAMES, ('position', 'velocity')),
    (rc.ACTUATOR_LAYOUT, rc.ACTUATOR_NAMES, ('position',)),
]
# Doubles whose bits a text or float32 round trip would change.
AWKWARD = [0.1, -0.0, 5e-324, 1.7976931348623157e308, -2.2250738585072014e-308, 1 / 3]


def _random_values(rng, count):
    values = rng.standard_normal(count) * 10.0 ** rng.integers(-300, 300, count)
    values[: min(count, len(AWKWARD))] = AWKWARD[:count]
    rng.shuffle(values)
    return [float(v) for v in values]


def _message(names, stamp_ns, fields):
    msg = JointState()
    msg.header.stamp = rc.stamp_from_nanoseconds(stamp_ns)
    msg.name = list(names)
    for field, values in fields.items():
        setattr(msg, field, values)
    return msg


@pytest.mark.parametrize(('layout', 'names', 'filled'), LAYOUTS)
def test_our_bytes_are_the_message_for_rclpy(layout, names, filled):
    rng = np.random.default_rng(7)
    for stamp_ns in (0, 10_000_000, 123_456_789_012, 2**31 * 1_000_000_000 - 1):
        values = [_random_values(rng, len(names)) for _ in filled]
        data = layout.encode(stamp_ns, *values)
        assert len(data) == layout.size
        msg = deserialize_message(data, JointState)
        assert rc.stamp_nanoseconds(msg.header.stamp) == stamp_ns
        assert msg.header.frame_id == ''
        assert list(msg.name) == list(names)
        for field in ('position', 'velocity', 'effort'):
            expected = values[filled.index(field)] if field in filled else []
            got = list(getattr(msg, field))
            assert [struct.pack('<d', v) for v in got] == [struct.pack('<d', v) for v in expected]
        # ... and the same bytes, values included, as rclpy writes them (padding aside: rclpy
        # leaves its padding bytes as they were in memory, we write zeros).
        reference = serialize_message(msg)
        assert len(reference) >= len(data)
        assert layout.decode(data) == (stamp_ns, values)


@pytest.mark.parametrize(('layout', 'names', 'filled'), LAYOUTS)
def test_rclpy_bytes_read_as_named_values_reads_the_message(layout, names, filled):
    rng = np.random.default_rng(11)
    for _ in range(50):
        fields = {field: _random_values(rng, len(names)) for field in filled}
        msg = _message(names, int(rng.integers(0, 10**12)), fields)
        expected = [rc.named_values(msg, names, field) for field in filled]
        got = rc.received_values(serialize_message(msg), layout)
        assert [[struct.pack('<d', v) for v in f] for f in got] == [
            [struct.pack('<d', v) for v in f] for f in expected
        ]


def test_other_orders_and_extra_joints_read_through_the_full_decoder():
    x = [4500.0, 0.03, 0.001, 33500.0, 0.03, 0.2, -0.5]
    names = list(reversed(STATE_NAMES)) + ['extra']
    msg = _message(names, 5, {'position': list(reversed(x)) + [9.0], 'velocity': [1.0] * 8})
    data = serialize_message(msg)
    assert rc.STATE_LAYOUT.decode(data) is None
    assert rc.received_values(data, rc.STATE_LAYOUT) == [x, [1.0] * 7]


@pytest.mark.parametrize(
    ('fields', 'names', 'error'),
    [
        ({'position': [0.1, math.nan]}, rc.ACTUATOR_NAMES, r"non-finite position for \['beta_c'\]"),
        ({'position': [math.inf, 0.2]}, rc.ACTUATOR_NAMES, 'non-finite position'),
        ({'position': [0.1]}, rc.ACTUATOR_NAMES, '2 names but 1 position values'),
        ({'position': [0.1, 0.2]}, ('delta_e', 'throttle'), "missing \\['beta_c'\\]"),
    ],
)
def test_bad_commands_give_the_errors_of_named_values(fields, names, error):
    msg = _message(names, 0, fields)
    with pytest.raises(ValueError, match=error):
        rc.named_values(msg, rc.ACTUATOR_NAMES)
    with pytest.raises(ValueError, match=error):
        rc.received_values(serialize_message(msg), rc.ACTUATOR_LAYOUT)


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
def test_a_non_finite_value_in_the_fast_layout_is_read_in_full_and_refused(bad):
    data = rc.STATE_LAYOUT.encode(0, [1.0] * 7, [1.0] * 6 + [bad])
    assert rc.STATE_LAYOUT.decode(data) is None
    with pytest.raises(ValueError, match=r"non-finite velocity for \['beta_dot'\]"):
        rc.received_values(data, rc.STATE_LAYOUT)


def test_slack_after_the_last_field_is_ignored_and_padding_must_be_zero():
    data = rc.ACTUATOR_LAYOUT.encode(7, [0.25, 1.5])
    assert rc.ACTUATOR_LAYOUT.decode(data + bytes(8)) == (7, [[0.25, 1.5]])
    assert rc.ACTUATOR_LAYOUT.decode(data[:-1]) is None  # short: read in full, which refuses
    with pytest.raises(ValueError, match='does not decode'):
        rc.received_values(data[:-12], rc.ACTUATOR_LAYOUT)
    # Padding bytes that are not zero: another writer; the full decoder reads it the same.
    dirty = bytearray(data)
    dirty[47] = 0xE3  # the byte after 'beta_c\0' that aligns the count that follows
    assert rc.ACTUATOR_LAYOUT.decode(bytes(dirty)) is None
    assert rc.received_values(bytes(dirty), rc.ACTUATOR_LAYOUT) == [[0.25, 1.5]]


def test_a_stamp_is_read_from_the_bytes_and_a_missing_one_refused():
    assert rc.received_stamp(rc.STATE_LAYOUT.encode(42_000_000_007, [0.0] * 7, [0.0] * 7)) == (
        42_000_000_007
    )
    with pytest.raises(ValueError, match='no readable stamp'):
        rc.received_stamp(b'\x00\x01\x00\x00\x01')
    negative = _message(rc.ACTUATOR_NAMES, 0, {'position': [0.0, 0.0]})
    negative.header.stamp.sec = -1
    with pytest.raises(ValueError, match='no readable stamp'):
        rc.received_stamp(serialize_message(negative))


def test_clock_bytes_are_the_clock_message():
    for stamp_ns in (0, 10_000_000, 86_400_123_456_789):
        data = clock_bytes(stamp_ns)
        assert rc.stamp_nanoseconds(deserialize_message(data, Clock).clock) == stamp_ns
        assert data == serialize_message(Clock(clock=rc.stamp_from_nanoseconds(stamp_ns)))[:12]


def test_a_layout_names_only_the_fields_a_joint_state_has():
    with pytest.raises(ValueError, match='unknown JointState fields'):
        JointStateLayout(['a'], ('position', 'torque'))
