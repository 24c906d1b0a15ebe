"""Recording over real DDS: hsv_recorder and a scripted publisher in processes of their own.

Truth comes from outside our code: the publisher's own counts and its scripted values, the
``rosbags`` reader (types built from the bag's embedded definitions, hashes checked) and the
``mcap`` library's reader for the file layout.
"""

import json
import os
import pathlib
import signal
import subprocess
import sys
import time

import pytest
import yaml
from bag_helpers import (
    NS,
    publisher_counts,
    read_independently,
    stamp_ns,
    start_publisher,
    start_recorder,
    stop,
    wait_for_line,
)
from bag_publisher import DT_NS, state_values
from cli import run_hsv
from hsv_controller.loops import LAW
from hsv_sim.contract.interface import recorded_topics
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader

STEPS = 300


def record_run(ros_env, bag, signum=signal.SIGINT, *params):
    """Record a finished publisher run of STEPS steps, with /hsv/extra added to the contract
    topics (found by discovery); returns the publisher's counts."""
    topics = [*recorded_topics(LAW.setpoint_names), '/hsv/extra']
    recorder = start_recorder(ros_env, bag, *params, topics=topics)
    publisher = start_publisher(ros_env, '--steps', STEPS, '--rate', 1000, '--extra')
    counts = publisher_counts(publisher)
    code, _, err = stop(recorder, signum)
    assert code == 0, err
    return counts


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_recorded_bag_is_complete_and_opens_in_an_independent_reader(ros_env, tmp_path, signum):
    bag = tmp_path / 'run'
    counts = record_run(ros_env, bag, signum)
    mcap_file = bag / 'run_0.mcap'

    for path in (bag, mcap_file):
        messages = read_independently(path)
        by_topic = {}
        for topic, log_time, msg in messages:
            by_topic.setdefault(topic, []).append((log_time, msg))
        own = [m for _, m in by_topic['/diagnostics'] if m.status[0].name == 'bag_test_publisher']
        assert len(own) == counts['/diagnostics']
        for topic in ('/clock', '/hsv/state', '/hsv/trim', '/hsv/cmd/altitude', '/hsv/extra'):
            assert len(by_topic[topic]) == counts[topic], topic
        # The states decode to exactly what was published, logged at their stamps.
        for k, (log_time, state) in enumerate(by_topic['/hsv/state']):
            assert stamp_ns(state.header.stamp) == k * DT_NS == log_time
            assert list(state.position) == state_values(k)
        for k, (log_time, clock) in enumerate(by_topic['/clock']):
            assert stamp_ns(clock.clock) == k * DT_NS == log_time
        extra = [m.data for _, m in by_topic['/hsv/extra']]
        assert extra == [f'step {k}' for k in range(STEPS)]
        # The recorder's own run status (read here with the json module alone): recording,
        # matched with the publisher of the states while it published.
        mine = [json.loads(m.data) for _, m in by_topic['/hsv/status']]
        assert mine and {s['node'] for s in mine} == {'hsv_recorder'}
        assert {s['state'] for s in mine} == {'running'}
        assert any(s['publishers'].get('/hsv/state') == 1 for s in mine)
        # Setpoints (unstamped) are logged at the latest /clock: the step that sent them.
        for log_time, cmd in by_topic['/hsv/cmd/altitude']:
            assert log_time == (cmd.data - 1000.0) * DT_NS

    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    assert meta['ros_distro'] == 'jazzy'
    assert meta['relative_file_paths'] == ['run_0.mcap']
    topics = {t['topic_metadata']['name']: t for t in meta['topics_with_message_count']}
    assert topics['/hsv/state']['message_count'] == counts['/hsv/state']
    assert meta['message_count'] == sum(t['message_count'] for t in topics.values())
    for latched in ('/hsv/trim', '/hsv/extra'):
        offered = topics[latched]['topic_metadata']['offered_qos_profiles']
        assert offered[0]['durability'] == 'transient_local'
    assert topics['/hsv/extra']['topic_metadata']['type'] == 'std_msgs/msg/String'
    state_qos = topics['/hsv/state']['topic_metadata']['offered_qos_profiles']
    assert (state_qos[0]['reliability'], state_qos[0]['durability']) == ('reliable', 'volatile')
    assert meta['duration']['nanoseconds'] == (STEPS - 1) * DT_NS

    with open(mcap_file, 'rb') as stream:
        reader = make_reader(stream)
        header, summary = reader.get_header(), reader.get_summary()
        assert header.profile == 'ros2'
        assert {s.encoding for s in summary.schemas.values()} == {'ros2msg'}
        state_schema = next(
            s for s in summary.schemas.values() if s.name == 'sensor_msgs/msg/JointState'
        )
        text = state_schema.data.decode()
        assert '\n' + '=' * 80 + '\nMSG: std_msgs/Header\n' in text
        assert '\n' + '=' * 80 + '\nMSG: builtin_interfaces/Time\n' in text
        for channel in summary.channels.values():
            assert channel.message_encoding == 'cdr'
            # The channel's offers, read from the .mcap, are metadata.yaml's for that topic and
            # what the test publisher offered (every topic reliable; /hsv/trim, /hsv/extra
            # latched), or the recorder for its own run status (/hsv/status, latched).
            offered = yaml.safe_load(channel.metadata['offered_qos_profiles'])
            in_metadata = topics[channel.topic]['topic_metadata']['offered_qos_profiles']
            assert offered == in_metadata
            latched = channel.topic in ('/hsv/trim', '/hsv/extra', '/hsv/status')
            assert offered
            assert {(o['reliability'], o['durability']) for o in offered} == {
                ('reliable', 'transient_local' if latched else 'volatile')
            }
            assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
        assert summary.chunk_indexes
        for index in summary.chunk_indexes:
            assert index.compression == 'zstd' and index.message_index_offsets
        assert summary.statistics.message_count == meta['message_count']
        records = [m for m in reader.iter_metadata() if m.name == 'rosbag2']
        assert records, 'no rosbag2 metadata record'
        final = yaml.safe_load(records[-1].metadata['serialized_metadata'])
        assert final['message_count'] == meta['message_count']

    result = run_hsv('bag', 'info', bag, '--json', env=ros_env, check=True)
    info = json.loads(result.stdout)
    assert info['complete'] and not info['truncated']
    assert info['topics']['/hsv/state']['count'] == counts['/hsv/state']


def test_sigkill_leaves_every_closed_chunk_readable(ros_env, tmp_path):
    bag = tmp_path / 'killed'
    recorder = start_recorder(ros_env, bag, 'flush_period:=0.2')
    publisher = start_publisher(ros_env, '--steps', 0, '--rate', 500)
    try:
        wait_for_line(publisher, 'publishing')
        # Wait until several chunks are on disk, then kill the recorder mid-run.
        mcap_file = bag / 'killed_0.mcap'
        deadline = time.monotonic() + 120.0
        while not (mcap_file.exists() and mcap_file.stat().st_size > 20_000):
            assert recorder.poll() is None, recorder.communicate()[1]
            assert time.monotonic() < deadline, 'the recorder wrote no chunk'
            time.sleep(0.1)
        recorder.send_signal(signal.SIGKILL)
        recorder.communicate(timeout=10)
    finally:
        publisher.kill()
        publisher.communicate(timeout=10)

    # Independent count: the mcap library's stream reader, up to where the file ends.
    independent = []
    try:
        for record in StreamReader(str(mcap_file)).records:
            if type(record).__name__ == 'Message':
                independent.append(record.log_time)
    except Exception:  # the truncated tail; everything before it counts
        pass
    assert len(independent) > 0

    result = run_hsv('bag', 'info', bag, '--json', env=ros_env, check=True)
    info = json.loads(result.stdout)
    assert info['truncated'] and not info['has_metadata']
    assert info['messages'] == len(independent)
    text = run_hsv('bag', 'info', bag, env=ros_env, check=True).stdout
    assert f'TRUNCATED: {len(independent)} messages recovered' in text
    # The recovered states are a gap-free prefix of what was published.
    states = run_hsv('bag', 'export', bag, '--csv', tmp_path / 'csv', env=ros_env, check=True)
    assert 'hsv_state.csv' in states.stdout
    rows = (tmp_path / 'csv' / 'hsv_state.csv').read_text().splitlines()[1:]
    stamps = [round(float(r.split(',')[1]) * NS) for r in rows]
    assert stamps == [k * DT_NS for k in range(len(stamps))]


def test_unwritable_output_full_disk_or_bad_parameter_is_a_clear_error_at_start(ros_env, tmp_path):
    blocker = tmp_path / 'a_file'
    blocker.write_text('not a directory')
    for output, params, reason in (
        (blocker / 'bag', (), 'cannot create bag directory'),
        (tmp_path / 'bag', (f'min_free_space:={1 << 60}',), 'MB required'),
        (tmp_path / 'bag', ('chunk_size:=big',), 'chunk_size must be an integer'),
        (tmp_path / 'bag', ('batch_period:=1.0',), 'batch_period must be in [0, 0.1] s'),
    ):
        recorder = start_recorder(ros_env, output, *params)
        _, err = recorder.communicate(timeout=30)
        assert recorder.returncode == 1
        assert 'Traceback' not in err
        last = err.strip().splitlines()[-1]
        assert last.startswith('hsv_recorder: error: ') and reason in last, err
        assert not (tmp_path / 'bag' / 'metadata.yaml').exists()


def _niceness(pid, tid):
    """The niceness of thread ``tid`` of process ``pid`` (/proc: field 19 of its stat)."""
    stat = pathlib.Path(f'/proc/{pid}/task/{tid}/stat').read_text()
    return int(stat.rsplit(')', 1)[1].split()[16])


def test_the_recording_thread_gives_way_and_the_dds_threads_do_not(ros_env, tmp_path):
    # The recorder starts at this process's niceness (the suite may run under `nice -n 10`);
    # its recording thread adds 10 to it, up to Linux's largest, 19.
    base = os.getpriority(os.PRIO_PROCESS, 0)
    recorder = start_recorder(ros_env, tmp_path / 'run')
    try:
        deadline = time.monotonic() + 30.0
        while _niceness(recorder.pid, recorder.pid) != min(base + 10, 19):
            assert recorder.poll() is None and time.monotonic() < deadline, 'not recording'
            time.sleep(0.1)
        tasks = [int(t.name) for t in pathlib.Path(f'/proc/{recorder.pid}/task').iterdir()]
        others = {_niceness(recorder.pid, t) for t in tasks if t != recorder.pid}
        assert others == {base}, others  # Fast DDS's receive and event threads
    finally:
        code, _, err = stop(recorder, signal.SIGINT)
    assert code == 0, err


def test_a_reader_outrun_counts_each_lost_message_on_its_topic(ros_env, tmp_path):
    """The recorder stopped (SIGSTOP) while a one-deep reliable writer bursts: the messages its
    history overwrote are gone. Truth: the publisher's count against the bag's (rosbags); the
    recorder must name the topic and the exact number in metadata.yaml."""
    bag = tmp_path / 'burst'
    recorder = start_recorder(ros_env, bag, topics=['/hsv/burst'])
    publisher = subprocess.Popen(
        [sys.executable, str(pathlib.Path(__file__).with_name('burst_publisher.py'))],
        env=ros_env,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        wait_for_line(publisher, 'ready')
        os.kill(recorder.pid, signal.SIGSTOP)
        publisher.stdin.write('go\n')
        publisher.stdin.flush()
        wait_for_line(publisher, 'burst done')
    finally:
        os.kill(recorder.pid, signal.SIGCONT)
    published = publisher_counts(publisher)['/hsv/burst']
    code, _, err = stop(recorder, signal.SIGINT)
    assert code == 0, err
    recorded = sum(1 for topic, _, _ in read_independently(bag) if topic == '/hsv/burst')
    assert 0 < recorded < published  # the burst did outrun the stopped reader
    custom = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information'][
        'custom_data'
    ]
    assert custom['lost_messages /hsv/burst'] == str(published - recorded)
    assert custom['lost_messages'] == str(published - recorded)
