"""Helpers of the attack tests (issue 11): a command run as a hostile user or a script would,
and what it leaves behind (its processes, its output)."""

import contextlib
import functools
import os
import pathlib
import signal
import subprocess
import sys
import time

import rclpy
from conftest import VENV_BIN
from sensor_msgs.msg import JointState


def _stat(pid):
    """(state, parent pid) of ``pid``, or None once it is gone."""
    try:
        text = pathlib.Path(f'/proc/{pid}/stat').read_text()
    except (FileNotFoundError, ProcessLookupError):
        return None
    fields = text.rsplit(')', 1)[1].split()
    return fields[0], int(fields[1])


def gone(pid):
    """True once ``pid`` has exited (a zombie counts as exited)."""
    stat = _stat(pid)
    return stat is None or stat[0] == 'Z'


def children(pid):
    """The live child processes of ``pid``."""
    found = []
    for entry in pathlib.Path('/proc').iterdir():
        if entry.name.isdigit():
            stat = _stat(int(entry.name))
            if stat is not None and stat[1] == pid and stat[0] != 'Z':
                found.append(int(entry.name))
    return found


def handles(pid, signum):
    """True once ``pid`` has a handler of its own for ``signum`` (SigCgt in /proc: the
    signals the process catches)."""
    try:
        status = pathlib.Path(f'/proc/{pid}/status').read_text()
    except (FileNotFoundError, ProcessLookupError):
        return False
    caught = int(status.split('SigCgt:', 1)[1].split()[0], 16)
    return bool(caught >> (signum - 1) & 1)


def sockets(pid):
    """How many sockets ``pid`` has open (a DDS participant opens several)."""
    count = 0
    with contextlib.suppress(FileNotFoundError):
        for fd in pathlib.Path(f'/proc/{pid}/fd').iterdir():
            with contextlib.suppress(OSError):
                count += os.readlink(fd).startswith('socket:')
    return count


def wait_for(predicate, timeout, what):
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f'not {what} within {timeout:g} s')
        time.sleep(0.1)


def _start_as_a_shell_does(background, blocked):
    """In the child before exec: the stop signals as a terminal's shell leaves them to a job,
    whatever this test process inherited (``nohup make test`` ignores SIGHUP, and an ignored
    signal stays ignored across exec: the command would rightly go on ignoring it); SIGINT
    ignored for a background job; the signals ``blocked`` blocked (a parent's inherited mask)."""
    for signum in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(signum, signal.SIG_DFL)
    if background:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_SETMASK, set(blocked))


@contextlib.contextmanager
def cpu_hogs(count=2):
    """``count`` busy loops beside the test (both cores of the CI machine busy), stopped (by
    their pids) at the end: a signal must be obeyed under load too."""
    hogs = []
    try:
        for _ in range(count):
            hogs.append(subprocess.Popen([sys.executable, '-c', 'while 1: pass']))
        yield
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()


class Command:
    """``hsv ARGS`` in the background, its output in a file.

    background=True starts it as ``cmd &`` in a shell script does: SIGINT ignored (the shell
    does so for background jobs, so that a Ctrl-C at the terminal does not reach them).
    """

    def __init__(self, tmp_path, *args, env=None, background=False, blocked=()):
        self.output = tmp_path / f'hsv_{args[0]}_{time.monotonic_ns()}.out'
        self._file = self.output.open('w')
        self.process = subprocess.Popen(
            [str(VENV_BIN / 'hsv'), *map(str, args)],
            stdout=self._file,
            stderr=subprocess.STDOUT,
            env=env,
            preexec_fn=functools.partial(_start_as_a_shell_does, background, blocked),
        )

    @property
    def pid(self):
        return self.process.pid

    def text(self):
        return self.output.read_text(errors='replace')

    def wait_for_text(self, fragment, timeout=180.0):
        deadline = time.monotonic() + timeout
        while fragment not in self.text():
            assert self.process.poll() is None, f'ended before {fragment!r}:\n{self.text()}'
            assert time.monotonic() < deadline, f'no {fragment!r} in {timeout:g} s:\n{self.text()}'
            time.sleep(0.2)

    def wait_in_ros(self, timeout=60.0):
        """Until the process runs its ROS client (its DDS participant has opened sockets)."""
        wait_for(lambda: sockets(self.pid) >= 1, timeout, 'the command in its ROS phase')

    def stop_with(self, signum, timeout=60.0):
        """Send ``signum``; the exit code within ``timeout`` s (AssertionError if none)."""
        self.process.send_signal(signum)
        try:
            return self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            raise AssertionError(f'still running {timeout:g} s after {signum!r}') from None

    def last_line(self):
        lines = self.text().strip().splitlines()
        return lines[-1] if lines else ''

    def close(self):
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait()
        self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def kill_all(pids):
    for pid in pids:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)


def spin_until(node, predicate, timeout):
    """Spin ``node`` until ``predicate()`` holds or ``timeout`` s pass; the last value."""
    deadline = time.monotonic() + timeout
    while not predicate() and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
    return predicate()


def answer(node, future, timeout=60.0):
    """The result of a service or parameter call, spinning ``node`` for it."""
    assert spin_until(node, future.done, timeout), f'no answer within {timeout:g} s'
    return future.result()


def states_still_come(node, count=10, timeout=60.0):
    """``count`` fresh /hsv/state messages (AssertionError if the run stopped publishing)."""
    states = []
    subscription = node.create_subscription(JointState, '/hsv/state', states.append, 100)
    try:
        assert spin_until(node, lambda: len(states) >= count, timeout), 'the run stopped publishing'
    finally:
        node.destroy_subscription(subscription)
    return states


@contextlib.contextmanager
def live_run(tmp_path, env, *extra, node_name='attacker'):
    """A real-time ``hsv up [extra]`` graph running, and an rclpy node here to attack it with.

    Yields (command, node). The clean outcome every attack on a live graph asserts is checked
    on the way out: the run outlived the attack, stops on SIGINT with 130, and printed no
    traceback. The nodes' logs are in ``tmp_path / 'logs'``.
    """
    with Command(
        tmp_path, 'up', '--realtime', '--duration', '600', '--log-dir', tmp_path / 'logs',
        *extra, env=env,
    ) as command:  # fmt: skip
        command.wait_for_text('running (')
        rclpy.init()
        try:
            node = rclpy.create_node(node_name)
            try:
                yield command, node
            finally:
                node.destroy_node()
        finally:
            rclpy.try_shutdown()
        assert command.process.poll() is None, command.text()
        assert command.stop_with(signal.SIGINT) == 130
        assert 'Traceback' not in command.text()
