"""Log times: stamped messages at their stamp, setpoints at the tick current when published."""

import struct

from hsv_bag.log_time import LogClock

MS = 1_000_000


def stamped(ns):
    """CDR (little endian) of a message that starts with a builtin_interfaces/Time."""
    return b'\x00\x01\x00\x00' + struct.pack('<iI', *divmod(ns, 1_000_000_000)) + b'\x00' * 4


def test_setpoints_wait_for_the_next_tick_and_take_the_one_current_at_publication():
    clock = LogClock()
    # Published (source times, wall ns): tick 0 @100, tick 10 ms @200, setpoint @250,
    # tick 20 ms @300; taken out of order: tick 0, setpoint, tick 10 ms, tick 20 ms.
    assert clock.receive('/clock', True, stamped(0), 100)[0] == [('/clock', stamped(0), 0)]
    ready, _ = clock.receive('/hsv/cmd/altitude', False, b'cmd', 250)
    assert ready == [] and clock.held == 1  # its tick is not known yet
    ready, _ = clock.receive('/clock', True, stamped(10 * MS), 200)
    assert ready == [('/clock', stamped(10 * MS), 10 * MS)] and clock.held == 1
    ready, _ = clock.receive('/clock', True, stamped(20 * MS), 300)
    assert ready == [('/clock', stamped(20 * MS), 20 * MS), ('/hsv/cmd/altitude', b'cmd', 10 * MS)]
    assert clock.held == 0


def test_a_setpoint_behind_a_known_tick_is_logged_at_once_and_held_ones_are_released():
    clock = LogClock()
    clock.receive('/clock', True, stamped(0), 100)
    clock.receive('/clock', True, stamped(10 * MS), 200)
    ready, _ = clock.receive('/hsv/cmd/pitch', False, b'a', 150)
    assert ready == [('/hsv/cmd/pitch', b'a', 0)]
    clock.receive('/hsv/cmd/pitch', False, b'b', 900)  # no later tick arrives
    assert clock.release(older_than_ns=800) == []
    assert clock.release(older_than_ns=900) == [('/hsv/cmd/pitch', b'b', 10 * MS)]
    ready, _ = clock.receive('/hsv/cmd/pitch', False, b'c', 5)  # before the first tick
    assert ready == [('/hsv/cmd/pitch', b'c', 0)] and clock.release() == []


def test_unreadable_or_negative_stamps_fall_back_to_the_latest_tick_and_are_counted():
    clock = LogClock()
    clock.receive('/clock', True, stamped(30 * MS), 100)
    ready, problem = clock.receive('/hsv/state', True, b'\x00\x01', 110)
    assert ready == [('/hsv/state', b'\x00\x01', 30 * MS)] and 'unreadable' in problem
    negative = b'\x00\x01\x00\x00' + struct.pack('<iI', -1, 0)
    ready, problem = clock.receive('/hsv/state', True, negative, 120)
    assert ready[0][2] == 30 * MS and 'negative' in problem
    assert clock.fallbacks == 2
    # A stamped message keeps its own stamp even when it is older than the latest tick.
    assert clock.receive('/hsv/state', True, stamped(MS), 130)[0][0][2] == MS
