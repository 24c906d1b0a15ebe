"""Run the ``hsv`` command line in a process of its own, as a user would.

Each command line runs as a fork of a server that has imported NumPy, SciPy and Matplotlib
once (tests/hsv_forks.py: the fork runs the real ``hsv`` script with the caller's arguments,
environment and streams, and exits as the command exits); ``HSV_TEST_FORKS=0`` starts every
one as a new interpreter instead.
"""

import atexit
import json
import os
import pathlib
import select
import signal
import subprocess
import sys
import tempfile
import threading
import time

from conftest import VENV_BIN

HSV = VENV_BIN / 'hsv'
FORK_SERVER = pathlib.Path(__file__).with_name('hsv_forks.py')
# What the server's imports may read from the environment: one server per value of these.
STARTUP_VARIABLES = ('PYTHON', 'MPL', 'OMP_', 'OPENBLAS', 'MKL_', 'HOME', 'XDG_', 'LD_')


class ForkServer:
    """tests/hsv_forks.py running, and the one command line it runs at a time."""

    def __init__(self, env):
        self.process = subprocess.Popen(
            [sys.executable, str(FORK_SERVER), str(HSV)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            env=env,
        )
        self.lock = threading.Lock()
        self.pending = b''

    def _reply(self, deadline=None):
        """The server's next line, or None once ``deadline`` (time.monotonic) has passed."""
        fd = self.process.stdout.fileno()
        while b'\n' not in self.pending:
            wait = None if deadline is None else max(0.0, deadline - time.monotonic())
            if not select.select([fd], [], [], wait)[0]:
                return None
            chunk = os.read(fd, 4096)
            if not chunk:
                raise RuntimeError(f'the hsv fork server ended ({self.process.wait()})')
            self.pending += chunk
        line, self.pending = self.pending.split(b'\n', 1)
        return line.decode()

    def run(self, args, env, timeout):
        command = [str(HSV), *args]
        with self.lock, tempfile.TemporaryDirectory(prefix='hsv_fork_') as tmp:
            out, err = pathlib.Path(tmp, 'stdout'), pathlib.Path(tmp, 'stderr')
            request = {'args': args, 'env': env, 'stdout': str(out), 'stderr': str(err)}
            self.process.stdin.write((json.dumps(request) + '\n').encode())
            self.process.stdin.flush()
            pid = int(self._reply().split()[1])
            deadline = None if timeout is None else time.monotonic() + timeout
            line = self._reply(deadline)
            if line is None:  # as subprocess.run: the command killed, its output so far
                os.kill(pid, signal.SIGKILL)
                self._reply()
                raise subprocess.TimeoutExpired(command, timeout, out.read_text(), err.read_text())
            return subprocess.CompletedProcess(
                command, int(line.split()[1]), out.read_text(), err.read_text()
            )

    def close(self):
        self.process.stdin.close()
        self.process.wait()


_servers = {}


def close_servers():
    """End the fork servers and wait for them (tests/conftest.py, when pytest ends), so that
    their CPU time, their forks' included, counts in the test process's children's."""
    while _servers:
        _servers.popitem()[1].close()


def start_servers():
    """Start the servers of the environments the tests run commands in, this one and
    ``ros_env``'s (tests/conftest.py, once the tests are collected): their imports then run
    beside the first tests rather than inside the first command's time."""
    for extra in ({}, {'PYTHONUNBUFFERED': '1'}):
        _server({**os.environ, **extra})


def _server(env):
    key = tuple(sorted((k, v) for k, v in env.items() if k.startswith(STARTUP_VARIABLES)))
    if key not in _servers:
        if not _servers:
            atexit.register(close_servers)
        _servers[key] = ForkServer(env)
    return _servers[key]


def run_hsv(*args, env=None, timeout=300, check=False):
    """Run ``hsv ARGS``; returns the CompletedProcess (text mode)."""
    args = [str(arg) for arg in args]
    env = dict(os.environ if env is None else env)
    if os.environ.get('HSV_TEST_FORKS') == '0':
        result = subprocess.run(
            [str(HSV), *args], capture_output=True, text=True, env=env, timeout=timeout
        )
    else:
        result = _server(env).run(args, env, timeout)
    if check and result.returncode != 0:
        raise AssertionError(f'hsv {args} failed ({result.returncode}):\n{result.stderr}')
    return result


def assert_one_line_error(result, *fragments):
    """A user error: non-zero exit, no traceback, the last stderr line names the problem."""
    assert result.returncode != 0, result.stdout
    assert 'Traceback' not in result.stderr, result.stderr
    last = result.stderr.strip().splitlines()[-1]
    assert 'error' in last, result.stderr
    for fragment in fragments:
        assert fragment in last, result.stderr


def assert_up_flies_as_offline(scenario_file, gains_file, offline, env, tmp_path, option='--gains'):
    """``hsv up --scenario scenario_file --gains gains_file`` (or ``option``, for example
    ``--schedule``) in lockstep, its CSV (columns t, the seven states, the two commands) equal
    to the offline ``SimulationResult`` sample for sample, to round-off."""
    import numpy as np

    csv = tmp_path / 'run.csv'
    result = run_hsv(
        'up', '--scenario', scenario_file, option, gains_file, '--csv', csv, env=env, timeout=600
    )
    assert result.returncode == 0, result.stderr + result.stdout
    flown = np.loadtxt(csv, delimiter=',', skiprows=1)
    expected = np.column_stack([offline.t, offline.x, offline.u])
    assert flown.shape == expected.shape
    assert np.max(np.abs(flown[:, 1:] - expected[:, 1:])) <= 1e-9
