"""Replay over real DDS: a recorded run replayed while a second recorder records it again."""

import signal
import subprocess

from bag_helpers import (
    publisher_counts,
    start_publisher,
    start_recorder,
    stop,
    wait_for_line,
)
from cli import run_hsv
from conftest import VENV_BIN
from hsv_bringup.cli import main as cli_main
from rosbags.highlevel import AnyReader

SETPOINT = '/hsv/cmd/altitude'


def canonical_messages(path, drop_output=None):
    """[(topic, log time, canonical CDR)] as rosbags reads them: each message decoded and
    re-encoded by rosbags, so that alignment padding (which the middleware adds over a
    transport and fills with whatever was in memory) does not count. Leaves out the replay's
    and the second recorder's own status messages (recognised by their content)."""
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
        (('replay', bag, '--rate', '0'), '--rate must be positive'),
        (('replay', bag, '--setpoints-only', '--loop'), '--rate and --loop do not apply'),
    ):
        assert cli_main([str(a) for a in args]) == 2
        last = capsys.readouterr().err.strip().splitlines()[-1]
        assert last.startswith('hsv: error: ') and reason in last, last
