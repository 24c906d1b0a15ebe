"""Helpers of the attack tests (issue 11): a command run as a hostile user or a script would,
and what it leaves behind (its processes, its output)."""

import contextlib
import os
import pathlib
import signal
import subprocess
import time

from conftest import VENV_BIN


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


class Command:
    """``hsv ARGS`` in the background, its output in a file.

    background=True starts it as ``cmd &`` in a shell script does: SIGINT ignored (the shell
    does so for background jobs, so that a Ctrl-C at the terminal does not reach them).
    """

    def __init__(self, tmp_path, *args, env=None, background=False):
        self.output = tmp_path / f'hsv_{args[0]}_{time.monotonic_ns()}.out'
        self._file = self.output.open('w')
        ignore = (lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)) if background else None
        self.process = subprocess.Popen(
            [str(VENV_BIN / 'hsv'), *map(str, args)],
            stdout=self._file,
            stderr=subprocess.STDOUT,
            env=env,
            preexec_fn=ignore,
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
