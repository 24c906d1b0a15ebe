"""Shared pieces of the bag tests: node processes, and a second, independent reader."""

import json
import pathlib
import signal
import subprocess
import sys
import time

import numpy as np
import yaml
from conftest import VENV_BIN
from hsv_bag.writer import BagWriter
from hsv_controller.loops import LAW
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from hsv_bag import qos

HERE = pathlib.Path(__file__).resolve().parent
PUBLISHER = HERE / 'bag_publisher.py'
NS = 1_000_000_000

# Messages for bags written without ROS are serialized by rosbags, not by our code.
STORE = get_typestore(Stores.ROS2_JAZZY)
JointState = STORE.types['sensor_msgs/msg/JointState']
Header = STORE.types['std_msgs/msg/Header']
Time = STORE.types['builtin_interfaces/msg/Time']
Float64 = STORE.types['std_msgs/msg/Float64']
STATE = 'sensor_msgs/msg/JointState'


def state_cdr(k):
    """A JointState at t = k / 100 s, serialized by rosbags."""
    msg = JointState(
        header=Header(stamp=Time(sec=k // 100, nanosec=(k % 100) * 10_000_000), frame_id=''),
        name=['V', 'h'],
        position=np.array([4500.0 + k, 33500.0 - k]),
        velocity=np.array([], dtype=float),
        effort=np.array([], dtype=float),
    )
    return bytes(STORE.serialize_cdr(msg, STATE))


def write_bag(directory, steps=500, **options):
    """A bag written by BagWriter without ROS: ``steps`` states at 100 Hz (state_cdr) and a
    /hsv/cmd/altitude setpoint every 50 steps; returns the (closed) writer."""
    with BagWriter(directory, **options) as writer:
        writer.add_topic('/hsv/state', STATE, [qos.default_offer()])
        writer.add_topic('/hsv/cmd/altitude', 'std_msgs/msg/Float64', [qos.default_offer()])
        for k in range(steps):
            writer.write('/hsv/state', state_cdr(k), k * 10_000_000)
            if k % 50 == 0:
                data = bytes(STORE.serialize_cdr(Float64(data=float(k)), 'std_msgs/msg/Float64'))
                writer.write('/hsv/cmd/altitude', data, k * 10_000_000)
    return writer


def start_recorder(env, output, *params, topics=None):
    """Start ``hsv_recorder`` writing to ``output``; ``params`` are ``name:=value`` strings.
    It is given the setpoint topics of the law the programs fly, as hsv up gives them."""
    args = [str(VENV_BIN / 'hsv_recorder'), '--ros-args', '-p', f'output:={output}']
    args += ['-p', f'setpoints:={json.dumps(list(LAW.setpoint_names))}']
    if topics is not None:
        args += ['-p', f'topics:={json.dumps(list(topics))}']
    for param in params:
        args += ['-p', param]
    return subprocess.Popen(
        args, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def start_recording_plant(env, output, directory, plant=None, recorder=None):
    """Start ``hsv_recording_plant`` (hsv_plant and hsv_recorder in one process) recording to
    ``output``: each node's parameters (dicts) in a parameter file in ``directory``, keyed by
    node name, the recorder given the law's setpoint topics as hsv up gives them."""
    recorder = {'output': str(output), 'setpoints': list(LAW.setpoint_names), **(recorder or {})}
    document = {
        'hsv_plant': {'ros__parameters': plant or {}},
        'hsv_recorder': {'ros__parameters': recorder},
    }
    path = pathlib.Path(directory) / 'recording_plant.yaml'
    path.write_text(yaml.safe_dump(document))
    return subprocess.Popen(
        [str(VENV_BIN / 'hsv_recording_plant'), '--ros-args', '--params-file', str(path)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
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
