"""Shared pieces of the bag tests: node processes, and a second, independent reader."""

import json
import pathlib
import signal
import subprocess
import sys
import time

from conftest import VENV_BIN
from rosbags.highlevel import AnyReader

HERE = pathlib.Path(__file__).resolve().parent
PUBLISHER = HERE / 'bag_publisher.py'
NS = 1_000_000_000


def start_recorder(env, output, *params, topics=None):
    """Start ``hsv_recorder`` writing to ``output``; ``params`` are ``name:=value`` strings."""
    args = [str(VENV_BIN / 'hsv_recorder'), '--ros-args', '-p', f'output:={output}']
    if topics is not None:
        args += ['-p', f'topics:={json.dumps(list(topics))}']
    for param in params:
        args += ['-p', param]
    return subprocess.Popen(
        args, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def start_publisher(env, *args):
    """Start the scripted publisher (tests/bag_publisher.py)."""
    return subprocess.Popen(
        [sys.executable, str(PUBLISHER), *map(str, args)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def wait_for_line(process, text, timeout=30):
    """Read ``process`` stdout until a line containing ``text``; fail on exit or timeout."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = process.stdout.readline()
        if text in line:
            return line
        if not line and process.poll() is not None:
            raise AssertionError(f'process ended before {text!r}: {process.stderr.read()}')
    raise AssertionError(f'no {text!r} within {timeout} s')


def publisher_counts(process, timeout=60):
    """The JSON counts the publisher prints when it ends."""
    out, err = process.communicate(timeout=timeout)
    assert process.returncode == 0, err
    return json.loads(out.strip().splitlines()[-1])


def stop(process, signum=signal.SIGINT, timeout=20):
    """Send ``signum`` and wait; returns (returncode, stdout, stderr)."""
    process.send_signal(signum)
    out, err = process.communicate(timeout=timeout)
    return process.returncode, out, err


def read_independently(path):
    """Every message of a bag decoded by rosbags, types built only from the bag's own
    definitions (and their RIHS01 hashes checked): [(topic, log time ns, message)]."""
    with AnyReader([pathlib.Path(path)]) as reader:
        return [
            (connection.topic, timestamp, reader.deserialize(raw, connection.msgtype))
            for connection, timestamp, raw in reader.messages()
        ]


def stamp_ns(stamp):
    return stamp.sec * NS + stamp.nanosec
