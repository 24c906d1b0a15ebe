"""Shared test configuration.

Every test that starts ROS nodes takes the ``ros_env`` fixture: an environment with its own
``ROS_DOMAIN_ID`` and discovery limited to this machine, so that runs never see each other.

The suite's parts (markers, docs/development.md): a test that takes ``ros_env`` (directly or
through another fixture) is marked ``ros``; the tests named in :data:`SLOW` are marked
``slow``; the container files mark themselves ``container``. ``make check-fast`` runs what is
none of them.
"""

import fcntl
import functools
import itertools
import os
import pathlib
import re
import sys
import tempfile

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
VENV_BIN = pathlib.Path(sys.executable).parent

# Domain ids 1..100 (Fast DDS maps them to distinct ports). Each test holds an exclusive lock on
# its id for as long as it runs, so that concurrent suites on one machine (several checkouts, CI
# beside a developer) never share a domain; the pid-derived start only spreads the search.
DOMAIN_LOCK_DIR = pathlib.Path(tempfile.gettempdir()) / 'hsv_test_domains'
_domain_ids = itertools.count((os.getpid() * 7) % 100)


def next_domain_id():
    return 1 + next(_domain_ids) % 100


def acquire_domain_id():
    """Return a free domain id and the open file whose lock reserves it."""
    DOMAIN_LOCK_DIR.mkdir(exist_ok=True)
    for _ in range(100):
        domain_id = next_domain_id()
        lock = open(DOMAIN_LOCK_DIR / f'{domain_id}.lock', 'w')  # held by the fixture
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock.close()
            continue
        return domain_id, lock
    raise RuntimeError('all ROS domain ids 1..100 are held by other test runs')


# The tests without ROS that take more than a few seconds on a quiet 2-core machine (measured
# with `pytest --durations`): long numerics (Monte Carlo, schedules, dense scans, the report),
# local Dask clusters, and `hsv` commands run as processes (each pays the start-up of a Python
# process that imports numpy, scipy and matplotlib). A file name (every test in it) or
# FILE::TEST (all its parameters).
SLOW = frozenset(
    (
        'test_attack_bags.py',
        'test_attack_files.py',
        'test_attack_numbers.py',
        'test_attack_outputs.py',
        'test_bringup_colcon.py',
        'test_cli_trim.py',
        'test_container_compose.py',
        'test_container_image.py',
        'test_envelope_engine.py',
        'test_envelope_schedule.py',
        'test_extending_doc.py',
        'test_install_quiet.py',
        'test_maneuver_files.py',
        'test_namespaces.py',
        'test_options_offline.py',
        'test_package_metadata.py',
        'test_params_file.py',
        'test_robust_batch.py',
        'test_robust_certificates.py',
        'test_robust_cli.py',
        'test_robust_cluster.py',
        'test_robust_engine.py',
        'test_robust_montecarlo.py',
        'test_schedule_cli.py',
        'test_simulation_cli.py',
        'test_simulation_report.py',
        'test_suite_parts.py',
        'test_tuner_acceleration.py',
        'test_compiled_kernels.py::test_a_second_process_loads_the_compiled_kernel_from_the_cache',
        'test_guardian_intervals.py::test_guarded_interval_agrees_with_a_dense_scan_and_never_misses',
        'test_loops_extension.py::test_the_new_loop_flies_in_the_batch_simulator_with_its_step_metrics',
        'test_schedule_default.py::test_the_default_schedule_is_used_by_name',
        'test_schedule_regions.py::test_envelope_cli_maps_the_stability_of_fixed_gains',
        'test_schedule_ros.py::test_hsv_up_refuses_a_bad_schedule_file',
        'test_simulation_scenarios.py::test_rk4_matches_dop853_over_the_scenario',
        'test_tuner_cli.py::test_plots_are_png_files',
        'test_type_check.py::test_mypy_with_the_project_config_rejects_a_call_to_a_missing_function',
    )
)

# The one rerun the `ros` tests get, and why: they start real node processes over real DDS on a
# shared 2-core machine, and under heavy load a process start-up or a discovery can take
# longer than a test's timeouts. A real break fails twice; the summary lists every rerun.
RERUN_REASON = 'starts ROS processes: start-up and discovery can outlast timeouts under load'
ROS_RERUNS = {'reruns': 1, 'reruns_delay': 2}


# The longest single tests (minutes each on a quiet machine): with several workers (`-n`,
# pytest-xdist) they start first, so that the run never waits on one started last.
LONGEST = frozenset(('test_extending_doc.py',))


def distribution_rank(item):
    """Where a test goes in the order pytest-xdist hands tests out: the longest first, then the
    ``ros`` tests (seconds each, mostly spent waiting on processes), then ``slow``, then the
    rest (fractions of a second: they fill the workers' gaps at the end)."""
    if item.path.name in LONGEST:
        return 0
    if item.get_closest_marker('ros'):
        return 1
    if item.get_closest_marker('slow'):
        return 2
    return 3


@pytest.hookimpl(tryfirst=True)  # before -m deselects by marker
def pytest_collection_modifyitems(config, items):
    for item in items:
        if 'ros_env' in getattr(item, 'fixturenames', ()):
            item.add_marker(pytest.mark.ros)
            item.add_marker(pytest.mark.flaky(**ROS_RERUNS, reason=RERUN_REASON))
        test = f'{item.path.name}::{getattr(item, "originalname", item.name)}'
        if item.path.name in SLOW or test in SLOW:
            item.add_marker(pytest.mark.slow)
    # Only in a worker of a distributed run: in one process, a file's tests stay together, and
    # its module-scoped fixtures are made once. The sort is stable: within a rank, the order of
    # collection.
    if os.environ.get('PYTEST_XDIST_WORKER'):
        items.sort(key=distribution_rank)


# A fixture made once per module or class: an expensive result its file's tests share.
SHARED_FIXTURE = re.compile(r"""scope=['"](module|class)['"]""")


@functools.cache
def shares_a_fixture(path):
    """Whether the test file at ``path`` defines a fixture made once per module or class."""
    return bool(SHARED_FIXTURE.search(pathlib.Path(path).read_text()))


@pytest.hookimpl(tryfirst=True, optionalhook=True)  # before xdist's own; a hook of xdist's
def pytest_xdist_make_scheduler(config, log):
    """``--dist loadgroup`` of this suite: each file whose tests share a module or class fixture
    runs whole on one worker (the fixture is made once), every other test goes alone to the
    next free worker, in the order of :func:`distribution_rank`. (pytest-xdist's own loadgroup
    reads ``xdist_group`` marks through a node attribute that pytest 9 no longer uses.)"""
    if config.getoption('dist') != 'loadgroup':
        return None
    from xdist.scheduler import LoadScopeScheduling

    config.option.loadscopereorder = False  # keep the order of distribution_rank
    root = config.rootpath

    class SharedFixtureScheduling(LoadScopeScheduling):
        def _split_scope(self, nodeid):
            path = nodeid.split('::', 1)[0]
            return path if shares_a_fixture(root / path) else nodeid

    return SharedFixtureScheduling(config, log)


def pytest_collection_finish(session):
    # The fork servers of the hsv command lines (tests/cli.py), when a test to run uses them.
    cli = sys.modules.get('cli')
    if cli is not None and os.environ.get('HSV_TEST_FORKS') != '0':
        modules = {getattr(item, 'module', None) for item in session.items}
        if any(getattr(module, 'run_hsv', None) is cli.run_hsv for module in modules):
            cli.start_servers()


def pytest_unconfigure(config):
    # A pytest-xdist worker may leave by os._exit, without atexit: the fork servers of the hsv
    # command lines (tests/cli.py) end here, waited for, whatever the exit.
    cli = sys.modules.get('cli')
    if cli is not None:
        cli.close_servers()


@pytest.fixture
def ros_env(tmp_path, monkeypatch):
    """Environment for processes that start ROS nodes, with a ROS_DOMAIN_ID of its own."""
    domain_id, lock = acquire_domain_id()
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_LOG_DIR'] = str(tmp_path / 'ros_log')
    env['PYTHONUNBUFFERED'] = '1'
    env['PATH'] = f'{VENV_BIN}{os.pathsep}{env.get("PATH", "")}'
    # `hsv up --domain auto` takes a domain no test holds (hsv_bringup.ros.domains).
    env['HSV_DOMAIN_LOCKS'] = str(DOMAIN_LOCK_DIR)
    # The test process itself (for in-process probe nodes) uses the same domain.
    for key in (
        'ROS_DOMAIN_ID',
        'ROS_AUTOMATIC_DISCOVERY_RANGE',
        'ROS_LOG_DIR',
        'HSV_DOMAIN_LOCKS',
    ):
        monkeypatch.setenv(key, env[key])
    yield env
    lock.close()
