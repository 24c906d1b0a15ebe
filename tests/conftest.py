"""Shared test configuration.

Every test that starts ROS nodes takes the ``ros_env`` fixture: an environment with its own
``ROS_DOMAIN_ID`` and discovery limited to this machine, so that runs never see each other.
"""

import itertools
import os
import pathlib
import sys

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
VENV_BIN = pathlib.Path(sys.executable).parent

# Domain ids 1..100 (Fast DDS maps them to distinct ports); a base derived from the pid keeps
# two concurrent suites on one machine apart most of the time.
_domain_ids = itertools.count((os.getpid() * 7) % 100)


def next_domain_id():
    return 1 + next(_domain_ids) % 100


@pytest.fixture
def ros_env(tmp_path, monkeypatch):
    """Environment for processes that start ROS nodes, with a unique ROS_DOMAIN_ID."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(next_domain_id())
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_LOG_DIR'] = str(tmp_path / 'ros_log')
    env['PYTHONUNBUFFERED'] = '1'
    env['PATH'] = f'{VENV_BIN}{os.pathsep}{env.get("PATH", "")}'
    # The test process itself (for in-process probe nodes) uses the same domain.
    for key in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_LOG_DIR'):
        monkeypatch.setenv(key, env[key])
    return env
