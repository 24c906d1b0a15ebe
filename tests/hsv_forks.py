"""``hsv`` command lines run as forks of one Python process that imported NumPy, SciPy and
Matplotlib once (tests/cli.py's ``run_hsv``).

A command line of the suite costs about a second of CPU before it reads its first argument:
the start-up of a Python process that imports NumPy and SciPy. The suite runs a few hundred of
them (every one-line error of every command is one), so this server imports those libraries
once, and each command line is a fork of it that runs the real ``hsv`` script
(``.venv/bin/hsv``, by runpy as the interpreter runs it) with the caller's environment,
arguments, standard streams and exit: an uncaught exception prints its traceback and exits 1,
``sys.exit(2)`` exits 2, atexit handlers and non-daemon threads end as at any exit. The
project's own modules are imported by the fork, under its environment, as the real process
imports them. What the fork does not repeat is the interpreter's start and the third-party
imports, which the tests that start ``hsv`` as a process of its own still cover
(tests/attack.py's ``Command``, the Foxglove and namespace runs).

Protocol (one request at a time, JSON lines): the client writes
``{"args": [...], "env": {...}, "stdout": path, "stderr": path}``; the server answers
``pid N`` once the fork runs and ``exit CODE`` (``subprocess``'s return code: minus the signal
for a killed fork) when it has ended. End of input ends the server.
"""

import json
import os
import runpy
import sys

# Imported once here, for every fork: what a command spends its start-up on. The libraries
# read no part of the environment that a test changes (tests/cli.py starts one server per
# value of the variables that could matter: PYTHON*, MPL*, the BLAS threads, HOME).
import matplotlib  # noqa: F401
import numpy  # noqa: F401
import scipy.integrate  # noqa: F401
import scipy.interpolate  # noqa: F401
import scipy.linalg  # noqa: F401
import scipy.optimize  # noqa: F401
import scipy.special  # noqa: F401
import scipy.stats  # noqa: F401
import yaml  # noqa: F401

# Not rclpy: imported here, before the fork, a fork's `hsv up` flew its run and then died of
# SIGSEGV on its way out (tests/test_schedule_ros.py); imported in the fork, it costs 0.2 s.


def serve(requests, replies):
    """Fork for each request; in the fork, return the request (the server returns None)."""
    for line in requests:
        request = json.loads(line)
        replies.flush()
        pid = os.fork()
        if pid == 0:
            return request
        replies.write(f'pid {pid}\n')
        replies.flush()
        _, status = os.waitpid(pid, 0)
        replies.write(f'exit {os.waitstatus_to_exitcode(status)}\n')
        replies.flush()
    return None


def become(request, script):
    """In the fork: the streams, environment and arguments of ``hsv ARGS`` started anew."""
    written = os.O_WRONLY | os.O_CREAT | os.O_TRUNC
    streams = (
        (0, os.devnull, os.O_RDONLY),
        (1, request['stdout'], written),
        (2, request['stderr'], written),
    )
    for fd, path, mode in streams:
        opened = os.open(path, mode, 0o644)
        os.dup2(opened, fd)
        os.close(opened)
    sys.stdin = open(0, closefd=False)  # the process's stdin, as at start
    os.environ.clear()
    os.environ.update(request['env'])
    sys.argv = [script, *request['args']]
    sys.path[0] = os.path.dirname(script)  # as when the interpreter runs the script


def main():
    script = sys.argv[1]
    replies = os.fdopen(os.dup(1), 'w')
    request = serve(sys.stdin, replies)
    if request is None:
        return
    replies.close()
    become(request, script)
    runpy.run_path(script, run_name='__main__')


if __name__ == '__main__':
    main()
