"""Replay over real DDS: a recorded run replayed while a second recorder records it again."""

import json
import signal
import subprocess
import threading
import time

import rclpy
from bag_helpers import (
    publisher_counts,
    start_publisher,
    start_recorder,
    stop,
    wait_for_line,
    write_bag,
)
from cli import run_hsv
from conftest import VENV_BIN
from hsv_bringup.cli import main as cli_main
from hsv_sim.ros.replay_node import Replay, play
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rosbags.highlevel import AnyReader
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

SETPOINT = '/hsv/cmd/altitude'


def canonical_messages(path, drop_output=None):
    """[(topic, log time, canonical CDR)] as rosbags reads them: each message decoded and
    re-encoded by rosbags, so that alignment padding (which the middleware adds over a
    transport and fills with whatever was in memory) does not count. Leaves out the replay's
    and the second recorder's own status messages, on /diagnostics and /hsv/status
    (recognised by their content)."""
    kept = []
    with AnyReader([path]) as reader:
        for connection, timestamp, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            if connection.topic == '/diagnostics':
                status = msg.status[0]
                values = {kv.key: kv.value for kv in status.values}
                if status.name == 'hsv_replay' or (
                    drop_output and values.get('output') == drop_output
                ):
                    continue
            if connection.topic == '/hsv/status' and drop_output:
                status = json.loads(msg.data)  # the run-status contract: plain JSON
                if status['node'] == 'hsv_recorder' and status.get('output') == drop_output:
                    continue
            data = reader.typestore.serialize_cdr(msg, connection.msgtype)
            kept.append((connection.topic, timestamp, bytes(data)))
    return kept


def by_topic(messages):
    topics = {}
    for topic, log_time, data in messages:
        topics.setdefault(topic, []).append((log_time, data))
    return topics


def record(ros_env, bag, *publisher_args):
    recorder = start_recorder(ros_env, bag)
    counts = publisher_counts(start_publisher(ros_env, *publisher_args))
    code, _, err = stop(recorder, signal.SIGINT)
    assert code == 0, err
    return counts


def test_replay_while_recording_gives_the_same_messages_order_and_stamps(ros_env, tmp_path):
    first, second = tmp_path / 'first', tmp_path / 'second'
    record(ros_env, first, '--steps', 300, '--rate', 1000)

    recorder = start_recorder(ros_env, second)
    replay = run_hsv(
        'replay', first, '--rate', 5, '--wait-for-subscribers', 1, env=ros_env, timeout=60
    )
    assert replay.returncode == 0, replay.stderr
    code, _, err = stop(recorder, signal.SIGINT)
    assert code == 0, err

    original = canonical_messages(first)
    again = canonical_messages(second, drop_output=str(second))
    assert len(again) == len(original) > 600
    # Same messages (same canonical CDR), same log times, in the same order per topic...
    assert by_topic(again) == by_topic(original)
    # ...and in the same order overall, by simulation time (topic order within one instant).
    assert sorted(again, key=lambda m: (m[1], m[0])) == sorted(original, key=lambda m: (m[1], m[0]))
    # The same bag read back as a bare .mcap file gives the same again.
    assert canonical_messages(second / 'second_0.mcap', drop_output=str(second)) == again


def test_setpoints_only_refly_on_a_live_clock(ros_env, tmp_path):
    first, live = tmp_path / 'first', tmp_path / 'live'
    record(ros_env, first, '--steps', 300, '--rate', 1000)

    # A live "plant" that publishes its own clock and states but no setpoints; it starts once
    # both the recorder and the replay listen to its clock.
    recorder = start_recorder(ros_env, live)
    replay = subprocess.Popen(
        [
            str(VENV_BIN / 'hsv'),
            'replay',
            str(first),
            '--setpoints-only',
            '--wait-for-subscribers',
            '1',
        ],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    wait_for_line(replay, 'started')
    plant = start_publisher(
        ros_env, '--steps', 400, '--rate', 200, '--cmd-every', 0, '--clock-subscribers', 2
    )
    _, err = replay.communicate(timeout=60)
    assert replay.returncode == 0, err
    publisher_counts(plant)
    code, _, err = stop(recorder, signal.SIGINT)
    assert code == 0, err

    recorded = by_topic(canonical_messages(first))[SETPOINT]
    refly = by_topic(canonical_messages(live, drop_output=str(live)))[SETPOINT]
    assert [data for _, data in refly] == [data for _, data in recorded]
    # Each setpoint goes out once the live clock has reached its recorded time.
    for (time_refly, _), (time_recorded, _) in zip(refly, recorded, strict=True):
        assert time_recorded <= time_refly <= time_recorded + 200_000_000


def test_replay_rejects_bad_arguments_in_one_line(tmp_path, capsys):
    bag = tmp_path / 'none'
    for args, reason in (
        (('replay', bag), 'no such bag'),
        (('replay', bag, '--rate', '0'), '--rate: must be in [0.001, 1000]'),
        (('replay', bag, '--setpoints-only', '--loop'), '--rate and --loop do not apply'),
    ):
        assert cli_main([str(a) for a in args]) == 2
        last = capsys.readouterr().err.strip().splitlines()[-1]
        assert last.startswith('hsv: error: ') and reason in last, last


def test_start_offset_and_a_clock_made_from_log_times(ros_env, tmp_path):
    """A bag without /clock: replay from t = 1 s publishes one tick per log time, first."""

    bag = tmp_path / 'no_clock'
    write_bag(bag, steps=200)  # /hsv/state every 10 ms, /hsv/cmd/altitude every 0.5 s
    rclpy.init()
    try:
        replay = Replay(
            parameter_overrides=[
                Parameter('bag', value=str(bag)),
                Parameter('start', value=1.0),
                Parameter('rate', value=50.0),
                Parameter('topics', value=['/hsv/state']),
            ]
        )
        assert [t for _, t, _ in replay.messages] == [k * 10_000_000 for k in range(100, 200)]
        probe = rclpy.create_node('probe')
        heard = []
        deep = QoSProfile(depth=1000)
        readers = [
            probe.create_subscription(
                Clock, '/clock', lambda m: heard.append(('clock', stamp_of(m.clock))), deep
            ),
            probe.create_subscription(
                JointState,
                '/hsv/state',
                lambda m: heard.append(('state', stamp_of(m.header.stamp))),
                deep,
            ),
        ]
        spinner = SingleThreadedExecutor()
        spinner.add_node(probe)
        thread = threading.Thread(target=spinner.spin, daemon=True)
        thread.start()
        try:
            # Matched on both sides, the synthesized /clock too: a sample sent before is lost.
            writers = replay.publishers_by_topic.values()
            deadline = time.monotonic() + 60
            while not (
                all(writer.get_subscription_count() >= 1 for writer in writers)
                and all(reader.get_publisher_count() >= 1 for reader in readers)
            ):
                assert time.monotonic() < deadline, 'the probe never matched the replay'
                time.sleep(0.05)
            started = time.monotonic()
            play(replay, threading.Event())
            elapsed = time.monotonic() - started
            deadline = time.monotonic() + 60
            while len(heard) < 200 and time.monotonic() < deadline:
                time.sleep(0.05)
        finally:
            spinner.shutdown()
            thread.join(timeout=10)
        expected = []
        for k in range(100, 200):
            expected += [('clock', k * 10_000_000), ('state', k * 10_000_000)]
        assert sorted(heard, key=lambda e: (e[1], e[0])) == expected
        assert [e for e in heard if e[0] == 'clock'] == expected[::2]
        assert 0.99 / 50 <= elapsed < 5.0  # 0.99 s of the bag at 50 times real time
        replay.destroy_node()
        probe.destroy_node()
    finally:
        rclpy.try_shutdown()


def stamp_of(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec
