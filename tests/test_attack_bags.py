"""Attack, class 6 of issue 11, the bag cases: damaged chunks, and topics of another type.

A damaged chunk (bytes flipped, a record's opcode or length overwritten, a run of bytes zeroed,
also in a file that lost its summary) costs its own messages and no others: info, export, plot
and replay read the rest, and say how many were lost and where. The truth each recovery is
checked against is the undamaged file read chunk by chunk with the mcap library's own reader.
A bag whose ``/hsv/state`` has another type: ``hsv plot`` says so in one line (nothing else to
plot) or leaves it out with a warning, ``hsv replay`` warns that the simulator will not receive
it; never a traceback.
"""

import csv
import io
import json
import shutil

import pytest
from bag_helpers import STORE, Float64, state_cdr, write_bag
from cli import assert_one_line_error, run_hsv
from hsv_bag.reader import BagReader
from hsv_bag.writer import BagWriter
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message
from mcap.stream_reader import breakup_chunk

from hsv_bag import qos


def _chunks(path):
    """Per chunk of the file, in order: (start offset, length, its messages as (topic,
    log_time, data)), decoded by the mcap library alone."""
    data = path.read_bytes()
    with open(path, 'rb') as stream:
        indexes = make_reader(stream).get_summary().chunk_indexes
    topics, chunks = {}, []
    for index in sorted(indexes, key=lambda i: i.chunk_start_offset):
        body = data[index.chunk_start_offset + 9 : index.chunk_start_offset + index.chunk_length]
        messages = []
        for record in breakup_chunk(Chunk.read(ReadDataStream(io.BytesIO(body)))):
            if isinstance(record, Channel):
                topics[record.id] = record.topic
            elif isinstance(record, Message):
                messages.append((topics[record.channel_id], record.log_time, bytes(record.data)))
        chunks.append((index.chunk_start_offset, index.chunk_length, messages))
    return chunks


def _flip(data, chunk):
    middle = chunk[0] + chunk[1] // 2
    data[middle : middle + 8] = bytes(b ^ 0xFF for b in data[middle : middle + 8])


def _opcode(data, chunk):
    data[chunk[0]] = 0x77


def _length(data, chunk):
    data[chunk[0] + 1 : chunk[0] + 9] = (10**9).to_bytes(8, 'little')


def _zeros(data, chunk):
    data[chunk[0] : chunk[0] + chunk[1]] = bytes(chunk[1])


DAMAGES = {'flipped bytes': _flip, 'bad opcode': _opcode, 'bad length': _length, 'zeroed': _zeros}


@pytest.fixture(scope='module')
def original(tmp_path_factory):
    bag = tmp_path_factory.mktemp('original') / 'bag'
    write_bag(bag, steps=3000, chunk_size=4096)
    path = next(bag.glob('*.mcap'))
    return bag, path, _chunks(path)


def _damaged(original, tmp_path, damage, which, cut_summary=False):
    """A copy of the original bag with ``damage`` done to the chunks numbered ``which``
    (cut_summary: the file also loses everything after the last damaged chunk's successor,
    as a killed writer leaves it); returns (bag, the messages that must be recovered)."""
    bag, path, chunks = original
    copy = tmp_path / 'damaged'
    shutil.copytree(bag, copy)
    data = bytearray(path.read_bytes())
    for k in which:
        damage(data, chunks[k])
    kept = [k for k in range(len(chunks)) if k not in which]
    if cut_summary:
        last = max(which) + 3
        data = data[: chunks[last][0] + chunks[last][1] // 2]  # inside chunk `last`
        kept = [k for k in kept if k < last]
    (copy / path.name).write_bytes(bytes(data))
    expected = [m for k in kept for m in chunks[k][2]]
    return copy, expected


@pytest.mark.parametrize('cut_summary', [False, True], ids=['with-summary', 'summary-lost'])
@pytest.mark.parametrize('damage', DAMAGES)
def test_a_damaged_chunk_loses_its_own_messages_and_no_others(
    original, tmp_path, damage, cut_summary
):
    which = (5,) if damage == 'bad length' else (5, 6, 20)
    bag, expected = _damaged(original, tmp_path, DAMAGES[damage], which, cut_summary)
    reader = BagReader(bag)
    recovered = [(m.topic, m.log_time, m.data) for s in reader.scans for m in s.messages]
    assert recovered == expected
    info = reader.info()
    assert info.damaged and info.message_count == len(expected)
    lost = sum(len(original[2][k][2]) for k in which)
    if not cut_summary:  # the statistics tell exactly what is lost
        assert info.lost == lost
    offsets = [original[2][k][0] for k in which]
    described = '\n'.join(info.problems)
    assert f'damaged at byte {offsets[0]}' in described, described


def test_without_summary_a_lost_first_chunk_takes_the_channel_definitions_with_it(
    original, tmp_path
):
    bag, _ = _damaged(original, tmp_path, _flip, (0,), cut_summary=True)
    info = BagReader(bag).info()
    assert info.message_count == 0  # every message is on a channel defined in chunk 0
    described = '\n'.join(info.problems)
    for k in (1, 2):  # chunk 3 is cut
        count = len(original[2][k][2])
        loss = (
            f'damaged at byte {original[2][k][0]}: messages on a channel whose definition is lost'
        )
        assert f'{loss}, {count} messages lost' in described, described
    assert info.lost == sum(len(original[2][k][2]) for k in (0, 1, 2))


def test_info_export_plot_and_replay_use_what_is_readable_and_say_what_is_lost(
    original, tmp_path, ros_env
):
    bag, expected = _damaged(original, tmp_path, _flip, (5, 30))
    lost = sum(len(original[2][k][2]) for k in (5, 30))
    info = run_hsv('bag', 'info', bag)
    assert info.returncode == 0, info.stderr
    assert f'DAMAGED: {len(expected)} messages recovered, {lost} lost' in info.stdout
    assert f'damaged at byte {original[2][5][0]}: chunk: crc validation failed' in info.stdout
    as_json = json.loads(run_hsv('bag', 'info', bag, '--json').stdout)
    assert as_json['lost_messages'] == lost and not as_json['complete']

    export = run_hsv('bag', 'export', bag, '--csv', tmp_path / 'csv')
    assert export.returncode == 0, export.stderr
    assert f'damaged: {len(expected)} messages recovered, {lost} lost' in export.stderr
    with open(tmp_path / 'csv' / 'hsv_state.csv', newline='') as stream:
        rows = list(csv.DictReader(stream))
    states = [m for m in expected if m[0] == '/hsv/state']
    assert [float(r['log_time']) for r in rows] == [m[1] / 1e9 for m in states]

    plot = run_hsv('plot', bag, '--out', tmp_path / 'plots')
    assert plot.returncode == 0, plot.stderr
    assert plot.stderr.count('hsv: warning: ') == 1 and 'Traceback' not in plot.stderr
    assert (tmp_path / 'plots' / 'flight.png').stat().st_size > 10_000

    replay = run_hsv('replay', bag, '--rate', '50', env=ros_env, timeout=300)
    assert replay.returncode == 0, replay.stderr
    assert f'published {len(expected)} messages' in replay.stdout
    assert f'the bag is damaged: {lost} messages lost' in replay.stderr


def _bag_with_state_of_type(directory, with_actuators):
    float64 = 'std_msgs/msg/Float64'
    with BagWriter(directory) as writer:
        writer.add_topic('/hsv/state', float64, [qos.default_offer()])
        if with_actuators:
            writer.add_topic('/hsv/actuators', 'sensor_msgs/msg/JointState', [qos.default_offer()])
        for k in range(50):
            data = bytes(STORE.serialize_cdr(Float64(data=float(k)), float64))
            writer.write('/hsv/state', data, k * 10_000_000)
            if with_actuators:
                writer.write('/hsv/actuators', state_cdr(k), k * 10_000_000)


def test_a_state_topic_of_another_type_is_named_by_plot_and_replay(tmp_path, ros_env):
    only_state = tmp_path / 'only_state'
    _bag_with_state_of_type(only_state, with_actuators=False)
    plot = run_hsv('plot', only_state, '--out', tmp_path / 'plots')
    assert plot.returncode == 2
    assert_one_line_error(
        plot,
        "/hsv/state has type std_msgs/msg/Float64, the simulator's topic of that name "
        'sensor_msgs/msg/JointState',
    )
    with_actuators = tmp_path / 'with_actuators'
    _bag_with_state_of_type(with_actuators, with_actuators=True)
    plot = run_hsv('plot', with_actuators, '--out', tmp_path / 'plots')
    assert plot.returncode == 0, plot.stderr
    assert 'hsv: warning: /hsv/state has type std_msgs/msg/Float64' in plot.stderr
    assert 'left out' in plot.stderr and 'Traceback' not in plot.stderr

    replay = run_hsv('replay', only_state, '--rate', '20', env=ros_env, timeout=300)
    assert replay.returncode == 0, replay.stderr
    assert 'published 50 messages' in replay.stdout
    assert 'the simulator will not receive it' in replay.stderr
