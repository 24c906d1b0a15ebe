"""Attack, class 3 of issue 11: output paths and arguments that would lose data.

Clean outcome: the bad argument or path is refused in one line with exit code 2 before
anything is deleted, written or run (no node started), and a user's files are never deleted.
"""

import pytest
from cli import assert_one_line_error, run_hsv


def test_demo_with_a_bad_scenario_deletes_nothing(tmp_path):
    mine = tmp_path / 'D' / 'bag' / 'notes.dat'
    mine.parent.mkdir(parents=True)
    mine.write_text('my notes')
    result = run_hsv('demo', '--out', tmp_path / 'D', '--scenario', 'nope')
    assert result.returncode == 2
    assert_one_line_error(result, "invalid choice: 'nope'")
    assert mine.read_text() == 'my notes'


def test_demo_never_deletes_a_bag_directory_it_did_not_write(ros_env, tmp_path):
    bag = tmp_path / 'D' / 'bag'
    bag.mkdir(parents=True)
    (bag / 'metadata.yaml').write_text('mine')
    (bag / 'bag_0.mcap').write_bytes(b'not ours')
    (bag / 'results.xlsx').write_bytes(b'precious')
    result = run_hsv('demo', '--out', tmp_path / 'D', env=ros_env)
    assert result.returncode == 2
    assert_one_line_error(result, f'{bag} exists and is not a bag of hsv')
    assert sorted(p.name for p in bag.iterdir()) == ['bag_0.mcap', 'metadata.yaml', 'results.xlsx']
    assert 'started' not in result.stderr  # refused before any node ran


@pytest.mark.parametrize(
    ('args', 'fragment'),
    [
        (('up', '--csv', '{tmp}/no/such/dir/t.csv'), 'directory {tmp}/no/such/dir does not exist'),
        (('up', '--csv', '{tmp}'), 'is a directory, not a file name'),
        (('up', '--log-dir', '{tmp}/a_file'), '{tmp}/a_file is not a directory'),
        (('up', '--log-dir', '{tmp}/a_file/logs'), '{tmp}/a_file is not a directory'),
        (('up', '--record', '{tmp}/full'), '{tmp}/full already exists and is not an empty'),
        (('up', '--record', '{tmp}/a_file'), 'already exists and is not an empty directory'),
        (('demo', '--out', '{tmp}/a_file'), '{tmp}/a_file is not a directory'),
        (('simulate', '--csv', '{tmp}/no/x.csv'), 'directory {tmp}/no does not exist'),
        (('simulate', '--plot', '{tmp}/no/x.png'), 'directory {tmp}/no does not exist'),
        (('tune', '--out', '{tmp}/no/gains.yaml'), 'directory {tmp}/no does not exist'),
        (('tune', '--plot', '{tmp}/a_file'), 'is not a directory'),
        (('robust', 'interval', '--plot', '{tmp}/no/i.png'), 'directory {tmp}/no does not exist'),
        (('robust', 'montecarlo', '--out', '{tmp}'), 'is a directory, not a file name'),
        (('envelope', '--out', '{tmp}/a_file'), 'is not a directory'),
        (('report', '--out', '{tmp}/a_file'), 'is not a directory'),
        (('bag', 'export', '{tmp}', '--csv', '{tmp}/a_file'), 'is not a directory'),
        (('plot', '{tmp}', '--out', '{tmp}/a_file'), 'is not a directory'),
        # Permissions say root may write to /proc; creating there fails all the same.
        (('envelope', '--out', '/proc/nope'), 'cannot create /proc/nope'),
        (('schedule', '--out', '/proc/nope'), 'cannot create /proc/nope'),
        (('demo', '--out', '/proc/nope/results'), 'cannot create /proc/nope'),
        (('robust', 'montecarlo', '--out', '/proc/nope.json'), 'cannot write /proc/nope.json'),
        (('simulate', '--csv', '/proc/nope.csv'), 'cannot write /proc/nope.csv'),
    ],
)
def test_an_unwritable_output_is_refused_before_anything_runs(tmp_path, args, fragment):
    (tmp_path / 'a_file').write_text('keep me')
    (tmp_path / 'full').mkdir()
    (tmp_path / 'full' / 'keep.dat').write_text('keep me too')
    result = run_hsv(*(a.format(tmp=tmp_path) for a in args))
    assert result.returncode == 2
    assert_one_line_error(result, fragment.format(tmp=tmp_path))
    assert result.stdout == ''  # nothing computed, nothing started
    assert (tmp_path / 'a_file').read_text() == 'keep me'
    assert (tmp_path / 'full' / 'keep.dat').read_text() == 'keep me too'


def test_only_a_bag_of_our_recorder_counts_as_replaceable(tmp_path):
    """The demo's previous bag (the bag writer's own files, split in two) may be replaced; the
    same with one file of the user's beside it may not."""
    from bag_helpers import NS, write_bag
    from hsv_bringup.cli.paths import replaceable_bag

    bag = tmp_path / 'bag'
    write_bag(bag, steps=300, max_file_duration=NS)
    assert len(list(bag.glob('*.mcap'))) >= 2
    assert replaceable_bag(bag)
    assert replaceable_bag(tmp_path / 'missing')
    (bag / 'notes.dat').write_text('mine')
    assert not replaceable_bag(bag)
    assert not replaceable_bag(bag / 'notes.dat')
