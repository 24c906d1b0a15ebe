"""The suite's own machinery when it runs on several workers (``make check``: pytest-xdist,
docs/development.md).

Truth: the ids the ``ros_env`` fixture hands out, read back from other processes that hold
theirs (as other workers and other checkouts do); and, in a distributed run of a scratch suite
under this conftest, the worker each test ran on and how many times a module fixture was made,
written to files by the tests themselves.
"""

import itertools
import shutil
import subprocess
import sys
import textwrap

import conftest
from conftest import REPO

TESTS = REPO / 'tests'
# Holds one domain id, starting its search where every other holder starts, until its stdin
# closes.
HOLDER = textwrap.dedent(
    f"""
    import itertools, sys
    sys.path.insert(0, {str(TESTS)!r})
    import conftest
    conftest._domain_ids = itertools.count(0)
    domain_id, lock = conftest.acquire_domain_id()
    print(domain_id, flush=True)
    sys.stdin.read()
    """
)


def test_a_domain_id_held_by_another_process_is_never_handed_out(monkeypatch):
    # Every search starts at the same id, so that only the locks can keep the ids apart.
    monkeypatch.setattr(conftest, '_domain_ids', itertools.count(0))
    holders = [
        subprocess.Popen(
            [sys.executable, '-c', HOLDER], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
        )
        for _ in range(4)
    ]
    locks = []
    try:
        theirs = [int(holder.stdout.readline()) for holder in holders]
        for _ in range(3):
            locks.append(conftest.acquire_domain_id())
        ours = [domain_id for domain_id, _ in locks]
        assert len(set(theirs + ours)) == 7, (theirs, ours)
        assert all(1 <= domain_id <= 100 for domain_id in theirs + ours)
    finally:
        for holder in holders:
            holder.communicate('')
        for _, lock in locks:
            lock.close()


SCRATCH_TESTS = {
    'test_shared.py': """
        import os
        import pytest

        def note(request, name):
            with (request.config.rootpath / name).open('a') as out:
                out.write(os.environ['PYTEST_XDIST_WORKER'] + '\\n')

        @pytest.fixture(scope='module')
        def made(request):
            note(request, 'made')

        @pytest.mark.parametrize('n', range(8))
        def test_shares(made, request, n):
            note(request, 'ran')
    """,
    'test_alone.py': """
        import pytest

        @pytest.mark.parametrize('n', range(8))
        def test_alone(n):
            pass
    """,
}


def test_a_module_fixture_is_made_once_on_several_workers(tmp_path):
    shutil.copy(TESTS / 'conftest.py', tmp_path / 'conftest.py')
    for name, text in SCRATCH_TESTS.items():
        (tmp_path / name).write_text(textwrap.dedent(text))
    (tmp_path / 'pytest.ini').write_text('[pytest]\n')
    run = subprocess.run(
        [sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider', '-n', '2']
        + ['--dist', 'loadgroup', str(tmp_path)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    assert '16 passed' in run.stdout
    made = (tmp_path / 'made').read_text().split()
    ran = (tmp_path / 'ran').read_text().split()
    assert len(made) == 1 and len(ran) == 8
    assert set(ran) == set(made)
