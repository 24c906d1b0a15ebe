"""A real ``hsv up --foxglove`` run for the Foxglove tests, and what they check it against."""

import contextlib
import re
import signal
import struct
import subprocess
import time

import numpy as np
from conftest import VENV_BIN
from foxglove_client import FoxgloveClient
from rosbags.typesys import Stores, get_typestore

# The independent CDR reader and writer: rosbags, not rclpy.
STORE = get_typestore(Stores.ROS2_JAZZY)
CDR_HEADER = b'\x00\x01\x00\x00'  # CDR, little endian


def decode(type_name, payload):
    return STORE.deserialize_cdr(payload, type_name)


def float64(value):
    """CDR of std_msgs/msg/Float64, by rosbags."""
    message = STORE.types['std_msgs/msg/Float64'](data=float(value))
    return bytes(STORE.serialize_cdr(message, 'std_msgs/msg/Float64'))


def trigger_response(payload):
    """(success, message) of a CDR std_srvs/srv/Trigger response (bool, then a string aligned
    to 4 bytes, its length counting the terminating NUL)."""
    assert payload[:4] == CDR_HEADER, payload[:4]
    body = payload[4:]
    success = bool(body[0])
    (length,) = struct.unpack_from('<I', body, 4)
    return success, body[8 : 8 + length - 1].decode()


EMPTY_REQUEST = CDR_HEADER + b'\x00'  # a message without fields holds one placeholder byte


def set_bool_request(value):
    return CDR_HEADER + (b'\x01' if value else b'\x00')


def stamp_ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class Run:
    """``hsv up --foxglove ...`` in a subprocess; stopped with SIGINT like a user's Ctrl-C."""

    def __init__(self, env, tmp_path, *args, port=0):
        # Port 0: the bridge takes a free port itself and the run prints its address (a port
        # found free here first could be taken by another process before the bridge binds it).
        self.port = port
        self.log_dir = tmp_path / 'logs'
        self.output = tmp_path / 'hsv_up.out'
        command = [
            str(VENV_BIN / 'hsv'),
            'up',
            '--foxglove',
            '--foxglove-port',
            str(self.port),
            '--log-dir',
            str(self.log_dir),
            *map(str, args),
        ]
        self._out = self.output.open('w')
        self.process = subprocess.Popen(
            command, stdout=self._out, stderr=subprocess.STDOUT, env=env, text=True
        )

    def text(self):
        return self.output.read_text()

    @property
    def url(self):
        """The address the run says its bridge serves on (waiting for it)."""
        deadline = time.monotonic() + 120.0
        while not (found := re.search(r'Foxglove: open a connection to (ws://\S+)', self.text())):
            assert self.process.poll() is None, self.text()
            assert time.monotonic() < deadline, self.text()
            time.sleep(0.2)
        return found.group(1)

    def running(self):
        """Wait until the run is under way (the launcher says so), the bridge serves."""
        deadline = time.monotonic() + 120.0
        while 'running (' not in self.text():
            assert self.process.poll() is None, self.text()
            assert time.monotonic() < deadline, self.text()
            time.sleep(0.2)
        return self

    def end(self, stall=120.0):
        """The exit code of the run, waited for while it goes on: the launcher prints its
        progress every 2 s of a run, so ``stall`` s of silence is a hung run (AssertionError),
        and no bound is set on how long a loaded machine takes to fly the run to its end."""
        size, silent_since = -1, time.monotonic()
        while self.process.poll() is None:
            if (now := len(self.text())) != size:
                size, silent_since = now, time.monotonic()
            silent = time.monotonic() - silent_since
            assert silent < stall, f'no output for {stall:g} s:\n{self.text()}'
            time.sleep(0.5)
        return self.process.returncode

    def client(self, **options):
        return FoxgloveClient(self.url, **options)

    def stop(self, timeout=60.0):
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
        try:
            self.process.wait(timeout)
        finally:
            if self.process.poll() is None:
                self.process.kill()
            self._out.close()
        return self.process.returncode

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        with contextlib.suppress(Exception):
            self.stop()
        return False


# The run's streams, a message each per step: what fills a client's socket and outbox.
STREAMS = ('/clock', '/hsv/state', '/hsv/actuators')


def advertised(client, topics):
    """{topic: channel} of every channel advertised so far, once ``topics`` are among them.
    The bridge advertises a topic when its graph discovery finds the topic's publishers, one
    look a second: the streams may come after others (the setpoints, /rosout, ...)."""
    return client.wait(
        lambda: (c := client.channels()) and all(t in c for t in topics) and c,
        what=f'channels {list(topics)}',
    )


def channel_ids(client, topics):
    channels = advertised(client, topics)
    return {topic: channels[topic]['id'] for topic in topics}


def every_channel_id(client):
    """The ids of every channel advertised, once the streams' are among them."""
    return [channel['id'] for channel in advertised(client, STREAMS).values()]


def csv_states(path):
    """{t ns: [V, alpha, q, h, theta, beta, beta_dot]} of the launcher's trajectory file."""
    table = np.loadtxt(path, delimiter=',', skiprows=1, ndmin=2)
    return {round(row[0] * 1e9): list(row[1:8]) for row in table}
