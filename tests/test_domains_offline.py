"""The launch domains' parts that need no ROS graph: ids, lock files, messages.

The locks are checked by a second open of the same file (flock locks belong to an open file
description, so a second open in this process is refused exactly as another process would
be), not through the module's own helpers.
"""

import fcntl
import os
import tempfile

import pytest
from hsv_bringup.ros import domains


@pytest.fixture
def locks(tmp_path, monkeypatch):
    directory = tmp_path / 'locks' / 'deeper'  # missing: locks_directory creates it
    monkeypatch.setenv(domains.LOCKS_VARIABLE, str(directory))
    return directory


def can_lock(path, exclusive):
    with open(path, 'a') as handle:
        try:
            fcntl.flock(handle, (fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH) | fcntl.LOCK_NB)
        except BlockingIOError:
            return False
        return True


@pytest.mark.parametrize(
    ('text', 'value'), [('auto', 'auto'), ('0', 0), ('7', 7), ('232', 232), (' 12', 12)]
)
def test_parse_domain_takes_auto_and_ids_0_to_232(text, value):
    assert domains.parse_domain(text) == value


@pytest.mark.parametrize('text', ['233', '-1', 'x', '1.5', '', 'AUTO'])
def test_parse_domain_refuses_what_is_no_domain(text):
    with pytest.raises(ValueError, match='domain id'):
        domains.parse_domain(text)


@pytest.mark.parametrize(('value', 'domain'), [(None, 0), ('', 0), ('0', 0), ('42', 42)])
def test_current_domain_reads_ros_domain_id_like_ros(monkeypatch, value, domain):
    if value is None:
        monkeypatch.delenv('ROS_DOMAIN_ID', raising=False)
    else:
        monkeypatch.setenv('ROS_DOMAIN_ID', value)
    assert domains.current_domain() == domain


def test_locks_directory_is_the_variable_or_the_temporary_default(locks, monkeypatch):
    assert domains.locks_directory() == locks and locks.is_dir()
    monkeypatch.setenv(domains.LOCKS_VARIABLE, '')
    default = domains.locks_directory()
    assert str(default) == os.path.join(tempfile.gettempdir(), 'hsv_domains')
    assert default.is_dir()


def test_shared_locks_coexist_and_keep_exclusive_ones_out(locks):
    first = domains._lock('5.lock', exclusive=False)
    second = domains._lock('5.lock', exclusive=False)
    assert first is not None and second is not None
    assert (locks / '5.lock').is_file()
    assert can_lock(locks / '5.lock', exclusive=False)
    assert not can_lock(locks / '5.lock', exclusive=True)
    assert domains._lock('5.lock', exclusive=True) is None
    domains._close([first, second, first])  # a closed one again is no error
    assert first.closed and second.closed
    assert can_lock(locks / '5.lock', exclusive=True)


def test_an_exclusive_lock_keeps_every_other_lock_out(locks):
    held = domains._lock('9.lock', exclusive=True)
    assert held is not None
    assert not can_lock(locks / '9.lock', exclusive=False)
    assert domains._lock('9.lock', exclusive=False) is None
    assert domains._lock('9.lock', exclusive=True) is None
    assert domains._lock('10.lock', exclusive=True) is not None  # another domain is free
    claim = domains.DomainClaim(9, None, '', [held])
    claim.release()
    assert claim.locks == [] and held.closed
    assert can_lock(locks / '9.lock', exclusive=True)


@pytest.mark.parametrize(
    ('namespace', 'name'),
    [('', '3.run.lock'), ('/', '3.run.lock'), ('/a', '3.run.a.lock'), ('/a/b/', '3.run.a.b.lock')],
)
def test_one_vehicle_lock_file_per_domain_and_namespace(namespace, name):
    assert domains._vehicle_lock_name(3, namespace) == name


def test_a_claim_speaks_only_when_it_moved():
    assert domains.DomainClaim(4, None, '').line('hsv up') is None
    moved = domains.DomainClaim(5, 0, 'ROS_DOMAIN_ID 0 is held')
    assert moved.line('hsv up') == 'hsv up: running in ROS_DOMAIN_ID 5 (ROS_DOMAIN_ID 0 is held)'
    assert (
        domains.DomainClaim(6, 0, 'x').line('hsv demo')
        == 'hsv demo: running in ROS_DOMAIN_ID 6 (x)'
    )


def test_the_refusals_name_the_domain_the_namespace_and_the_nodes():
    assert domains._in_use(3, '', ['/hsv_plant', '/gm_tuner']) == (
        'another run is using ROS_DOMAIN_ID 3 (nodes /hsv_plant, /gm_tuner seen)'
    )
    assert domains._in_use(3, '/', ['/hsv_plant']).endswith(
        'ROS_DOMAIN_ID 3 (nodes /hsv_plant seen)'
    )
    assert domains._in_use(3, '/v2', ['/v2/hsv_plant']) == (
        'another run is using ROS_DOMAIN_ID 3 in namespace /v2 (nodes /v2/hsv_plant seen)'
    )
    assert domains._starting(8, '') == (
        'another launch on this machine is starting or running a run in ROS_DOMAIN_ID 8'
    )
    assert domains._starting(8, '/v2').endswith('ROS_DOMAIN_ID 8 in namespace /v2')
