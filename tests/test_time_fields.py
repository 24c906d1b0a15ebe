"""Every place that writes or reads a (sec, nanosec) pair, with a time whose two fields differ.

t = 3.250000001 s is sec = 3, nanosec = 250 000 001: a pair written or read the wrong way
round (sec = 250 000 001, or a time of 250 000 001.000000003 s) cannot pass. Messages are
serialized by rosbags, an independent implementation of CDR, where a reader is tested.
"""

import numpy as np
import pytest
from bag_helpers import STORE, Header, JointState, Time
from builtin_interfaces.msg import Time as RosTime
from hsv_bag.cdr import leading_stamp
from hsv_bag.flatten import joint_state_row, time_seconds
from hsv_bag.reader import BagReader
from hsv_bag.writer import BagWriter
from hsv_bringup.flight_log import flight
from hsv_sim.ros import runtime as rc
from hsv_sim.ros.bag_nodes import OK, diagnostic_array
from hsv_sim.ros.replay_node import clock_message
from rclpy.duration import Duration
from rclpy.qos import QoSProfile

from hsv_bag import qos

SEC, NANOSEC = 3, 250_000_001
TOTAL_NS = SEC * 1_000_000_000 + NANOSEC
SECONDS = 3.250000001


def fields(time_msg):
    return time_msg.sec, time_msg.nanosec


def state_cdr(sec, nanosec, values=(4500.0,)):
    msg = JointState(
        header=Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=''),
        name=['V'][: len(values)],
        position=np.array(values, dtype=float),
        velocity=np.array([], dtype=float),
        effort=np.array([], dtype=float),
    )
    return bytes(STORE.serialize_cdr(msg, 'sensor_msgs/msg/JointState'))


def test_node_stamps_split_seconds_into_sec_and_nanosec():
    assert fields(rc.stamp(SECONDS)) == (SEC, NANOSEC)
    assert rc.nanoseconds(SECONDS) == TOTAL_NS


def test_node_stamps_read_back_sec_and_nanosec():
    stamp = RosTime(sec=SEC, nanosec=NANOSEC)
    assert rc.stamp_nanoseconds(stamp) == TOTAL_NS
    assert rc.stamp_seconds(stamp) == pytest.approx(SECONDS, abs=1e-12)


def test_state_and_trim_messages_carry_the_split_stamp():
    message = rc.state_message(SECONDS, np.zeros(7), np.zeros(7))
    assert fields(message.header.stamp) == (SEC, NANOSEC)


def test_replayed_clock_splits_nanoseconds():
    assert fields(clock_message(TOTAL_NS).clock) == (SEC, NANOSEC)


def test_bag_diagnostics_are_stamped_with_the_split_time():
    array = diagnostic_array(TOTAL_NS, 'hsv_recorder', OK, 'ok', {})
    assert fields(array.header.stamp) == (SEC, NANOSEC)


def test_log_time_of_a_stamped_message_reads_sec_then_nanosec():
    assert leading_stamp(state_cdr(SEC, NANOSEC)) == TOTAL_NS
    clock = bytes(
        STORE.serialize_cdr(
            STORE.types['rosgraph_msgs/msg/Clock'](clock=Time(sec=SEC, nanosec=NANOSEC)),
            'rosgraph_msgs/msg/Clock',
        )
    )
    assert leading_stamp(clock) == TOTAL_NS


def test_offered_qos_durations_are_sec_and_nsec():
    duration = Duration(seconds=SEC, nanoseconds=NANOSEC)
    from_rclpy = qos.qos_dict(QoSProfile(depth=10, deadline=duration, lifespan=duration))
    # The form rmw reports (an endpoint's info): nanoseconds.
    reported = {**qos.default_offer(), 'deadline': TOTAL_NS, 'lifespan': TOTAL_NS}
    for offered in (from_rclpy, qos.qos_dict(reported)):
        assert offered['deadline'] == {'sec': SEC, 'nsec': NANOSEC}
        assert offered['lifespan'] == {'sec': SEC, 'nsec': NANOSEC}


def test_exported_rows_convert_sec_and_nanosec_to_seconds():
    stamp = RosTime(sec=SEC, nanosec=NANOSEC)
    assert time_seconds(stamp) == pytest.approx(SECONDS, abs=1e-12)
    from sensor_msgs.msg import JointState as RosJointState

    msg = RosJointState(name=['V'], position=[4500.0])
    msg.header.stamp = stamp
    assert joint_state_row(msg)['stamp'] == pytest.approx(SECONDS, abs=1e-12)


def test_plotted_series_take_their_times_from_sec_and_nanosec(tmp_path):
    with BagWriter(tmp_path / 'bag') as writer:
        writer.add_topic('/hsv/state', 'sensor_msgs/msg/JointState', [qos.default_offer()])
        writer.write('/hsv/state', state_cdr(SEC, NANOSEC, (4500.0,)), TOTAL_NS)
        writer.write('/hsv/state', state_cdr(SEC + 1, 7, (4501.0,)), TOTAL_NS + 10**9)
    recorded = flight(BagReader(tmp_path / 'bag'))
    assert recorded.signals['V'].t.tolist() == pytest.approx([SECONDS, 4.000000007], abs=1e-12)
    assert recorded.signals['V'].values.tolist() == [4500.0, 4501.0]
