"""The bag library and commands on files: layout, splitting, bad and broken inputs, disk full.

Messages are serialized by ``rosbags`` (not by our code or rclpy) and read back by ``rosbags``
and by the ``mcap`` library; our writer sits in between.
"""

import os
import pathlib
import re
import shutil

import pytest
import yaml
from bag_helpers import NS, STATE, read_independently, state_cdr, write_bag
from cli import assert_one_line_error, run_hsv
from hsv_bag.errors import BagError
from hsv_bag.reader import BagReader
from hsv_bag.writer import BagWriter
from hsv_bringup.cli import main as cli_main
from mcap.reader import make_reader

from hsv_bag import definitions, qos


def test_split_by_duration_and_size_reads_back_in_every_reader(tmp_path):
    for name, options in (
        ('by_duration', {'max_file_duration': 2 * NS, 'chunk_size': 4096}),
        ('by_size', {'max_file_size': 8000, 'chunk_size': 2048}),
    ):
        bag = tmp_path / name
        writer = write_bag(bag, **options)
        assert len(writer.paths) >= 2, name
        meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
        assert meta['relative_file_paths'] == [p.name for p in writer.paths]
        assert [f['path'] for f in meta['files']] == meta['relative_file_paths']
        assert sum(f['message_count'] for f in meta['files']) == meta['message_count'] == 510
        messages = read_independently(bag)
        states = [(t, m) for topic, t, m in messages if topic == '/hsv/state']
        assert [t for t, _ in states] == [k * 10_000_000 for k in range(500)]
        assert [list(m.position) for _, m in states] == [
            [4500.0 + k, 33500.0 - k] for k in range(500)
        ]
        # Each file is a complete bag by itself.
        total = 0
        for path in writer.paths:
            total += len(read_independently(path))
            with open(path, 'rb') as stream:
                reader = make_reader(stream)
                assert reader.get_header().profile == 'ros2'
                records = [m.name for m in reader.iter_metadata()]
                assert records.count('rosbag2') == 2  # at open and at close, as rosbag2
        assert total == 510
        info = BagReader(bag).info()
        assert not info.truncated and not info.problems


def test_definitions_follow_the_rosbag2_ros2msg_layout():
    text = definitions.message_definition('diagnostic_msgs/msg/DiagnosticArray')
    separator = '\n' + '=' * 80 + '\n'
    sections = text.split(separator)
    own = definitions.share_directory('diagnostic_msgs') / 'msg' / 'DiagnosticArray.msg'
    assert sections[0] == own.read_text()
    # Dependencies depth first, in sorted order, each once (rosbag2's local definition source).
    assert [s.splitlines()[0] for s in sections[1:]] == [
        'MSG: diagnostic_msgs/DiagnosticStatus',
        'MSG: diagnostic_msgs/KeyValue',
        'MSG: std_msgs/Header',
        'MSG: builtin_interfaces/Time',
    ]
    assert definitions.type_hash(STATE).startswith('RIHS01_')
    assert definitions.first_field_is_time('rosgraph_msgs/msg/Clock')
    assert not definitions.first_field_is_time('std_msgs/msg/Float64')
    with pytest.raises(BagError, match='not installed'):
        definitions.message_definition('no_such_msgs/msg/Thing')


def broken_inputs(tmp_path):
    tmp_path.mkdir()
    text = tmp_path / 'notes.mcap'
    text.write_text('not a bag\n')
    binary = tmp_path / 'noise.bin'
    binary.write_bytes(os.urandom(4096))
    empty = tmp_path / 'empty'
    empty.mkdir()
    bad_yaml = tmp_path / 'bad_yaml'
    write_bag(bad_yaml, steps=50)
    (bad_yaml / 'metadata.yaml').write_text('rosbag2_bagfile_information: [unclosed\n')
    missing = tmp_path / 'missing_file'
    write_bag(missing, steps=50)
    next(missing.glob('*.mcap')).unlink()
    return {
        text: 'bad magic',
        binary: 'bad magic',
        empty: 'not a bag',
        bad_yaml: 'not valid YAML',
        missing: 'bag files missing',
        tmp_path / 'nowhere': 'no such bag',
    }


def hsv_in_process(capsys, *args):
    """Run ``hsv ARGS`` in this process: (exit code, last stderr line). An exception other
    than the command line's own user error would propagate and fail the test."""
    code = cli_main([str(a) for a in args])
    lines = capsys.readouterr().err.strip().splitlines()
    return code, lines[-1] if lines else ''


def test_broken_and_non_bag_inputs_get_a_one_line_error_from_every_command(
    ros_env, tmp_path, capsys
):
    commands = (
        lambda path: ('bag', 'info', path),
        lambda path: ('bag', 'export', path, '--csv', tmp_path / 'csv'),
        lambda path: ('plot', path, '--out', tmp_path / 'plots'),
        lambda path: ('replay', path),
    )
    inputs = broken_inputs(tmp_path / 'inputs')
    for path, reason in inputs.items():
        for command in commands:
            code, last = hsv_in_process(capsys, *command(path))
            assert code == 2 and last.startswith('hsv: error: ') and reason in last, last
    # The installed command, in a process of its own: one line, exit 2, no traceback.
    noise = next(p for p, reason in inputs.items() if p.suffix == '.bin')
    result = run_hsv(*commands[-1](noise), env=ros_env)
    assert_one_line_error(result, 'bad magic')
    assert result.returncode == 2


def test_disk_full_during_a_split_is_a_clear_error(tmp_path):
    bag = tmp_path / 'full'
    writer = BagWriter(bag, max_file_duration=NS, chunk_size=1024)
    writer.add_topic('/hsv/state', STATE, [qos.default_offer()])
    writer.write('/hsv/state', state_cdr(0), 0)
    os.symlink('/dev/full', bag / 'full_1.mcap')  # the next file lands on a full disk
    with pytest.raises(BagError, match='No space left on device'):
        for k in range(1, 300):
            writer.write('/hsv/state', state_cdr(k), k * 10_000_000)
    # The first file, closed at the split, is complete.
    assert len(read_independently(bag / 'full_0.mcap')) == 101


def test_writer_refuses_bad_output_and_bad_input(tmp_path):
    occupied = tmp_path / 'occupied'
    occupied.mkdir()
    (occupied / 'x').write_text('x')
    with pytest.raises(BagError, match='already exists'):
        BagWriter(occupied)
    with pytest.raises(BagError, match='cannot create bag directory'):
        BagWriter(occupied / 'x' / 'bag')
    with pytest.raises(BagError, match='MB required'):
        BagWriter(tmp_path / 'big', min_free_bytes=1 << 60)
    writer = BagWriter(tmp_path / 'ok')
    with pytest.raises(BagError, match='was not added'):
        writer.write('/nope', b'', 0)
    writer.add_topic('/hsv/state', STATE, [qos.default_offer()])
    with pytest.raises(BagError, match='negative log time'):
        writer.write('/hsv/state', state_cdr(0), -1)
    writer.close()
    assert BagReader(pathlib.Path(tmp_path / 'ok')).info().message_count == 0


def test_metadata_gives_each_file_the_span_of_its_own_messages(tmp_path):
    bag = tmp_path / 'split'
    write_bag(bag, max_file_duration=2 * NS, chunk_size=4096)
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert len(meta['files']) >= 2
    for entry in meta['files']:
        with (bag / entry['path']).open('rb') as stream:  # the mcap library, a second reader
            times = [message.log_time for _, _, message in make_reader(stream).iter_messages()]
        assert entry['starting_time']['nanoseconds_since_epoch'] == min(times)
        assert entry['duration']['nanoseconds'] == max(times) - min(times)
        assert entry['message_count'] == len(times)


def test_a_bag_opens_by_its_metadata_file_and_exports_joint_states_by_name(tmp_path, capsys):
    bag = tmp_path / 'bag'
    write_bag(bag, steps=120)
    by_file = BagReader(bag / 'metadata.yaml')
    assert by_file.path == bag
    assert by_file.info().message_count == BagReader(bag).info().message_count == 123
    out = tmp_path / 'csv'
    assert cli_main(['bag', 'export', str(bag / 'metadata.yaml'), '--csv', str(out)]) == 0
    lines = (out / 'hsv_state.csv').read_text().splitlines()
    header = lines[0].split(',')
    assert {'stamp', 'position.V', 'position.h'} <= set(header)
    # Row k: the state written at k / 100 s (bag_helpers.state_cdr), by joint name.
    row = dict(zip(header, lines[1 + 7].split(','), strict=True))
    assert float(row['stamp']) == pytest.approx(0.07)
    assert float(row['position.V']) == 4507.0 and float(row['position.h']) == 33493.0


def test_invalid_metadata_yaml_names_its_line(tmp_path):
    bag = tmp_path / 'bag'
    write_bag(bag, steps=5)
    # Line 3 holds a mapping value where none is allowed.
    (bag / 'metadata.yaml').write_text(
        'rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap: x\n'
    )
    with pytest.raises(BagError, match=r'not valid YAML \(line 3\)'):
        BagReader(bag)


def test_too_little_free_space_is_stated_in_megabytes(tmp_path):
    with pytest.raises(BagError) as caught:
        BagWriter(tmp_path / 'big', min_free_bytes=1 << 60)
    free, required = re.search(
        r'only ([\d.]+) MB free .*, ([\d.]+) MB required', str(caught.value)
    ).groups()
    assert float(required) == pytest.approx((1 << 60) / 1e6, rel=1e-6)
    assert float(free) == pytest.approx(shutil.disk_usage(tmp_path).free / 1e6, rel=0.05)
