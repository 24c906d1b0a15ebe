"""``hsv up --foxglove``: bad, slow and killed clients never harm the run nor the bag."""

import contextlib
import socket
import subprocess
import sys

import pytest
from bag_helpers import read_independently
from cli import assert_one_line_error
from conftest import REPO, VENV_BIN
from foxglove_client import stalled_client
from foxglove_run import (
    Run,
    channel_ids,
    csv_states,
    decode,
    every_channel_id,
    float64,
    stamp_ns,
)
from hsv_controller.setpoints import check_setpoint
from websockets.exceptions import ConnectionClosed


def _wait_status(client, *fragments):
    return client.wait(
        lambda: [s for s in client.statuses() if all(f in s for f in fragments)],
        what=f'a status with {fragments}',
    )


def test_bad_client_input_is_refused_with_a_status_and_everything_survives(ros_env, tmp_path):
    with Run(ros_env, tmp_path, '--max-rtf', 5) as run:
        run.running()
        client = run.client()
        ids = channel_ids(client, ['/hsv/state', '/hsv/trim'])
        subscription = client.subscribe([ids['/hsv/trim']])
        trim = decode(
            'sensor_msgs/msg/JointState',
            client.wait(lambda: client.messages.get(subscription[ids['/hsv/trim']]))[0][1],
        )
        trim_h = dict(zip(trim.name, trim.position, strict=True))['h']

        client.send_text('{"op": "subscribe", ')  # malformed JSON
        _wait_status(client, 'Invalid message')
        client.subscribe([987654])
        _wait_status(client, 'Unknown channel ID: 987654')
        client.publish(424242, float64(0.0))
        _wait_status(client, 'Unknown channel ID: 424242')

        # Publishing on a topic that is not a setpoint: refused at the advertise and each message.
        client.advertise(7, '/hsv/state', schema_name='sensor_msgs/msg/JointState')
        _wait_status(client, 'advertise refused', '/hsv/state is not a setpoint topic')
        client.publish(7, b'\x00\x01\x00\x00' + bytes(64))
        _wait_status(client, 'channel 7 was not accepted')

        # A setpoint the controller would refuse: the same reason, from the same check.
        client.advertise(8, '/hsv/cmd/altitude')
        far = trim_h + 1.0e5
        with pytest.raises(ValueError) as controller_reason:
            check_setpoint('h', far, trim_h)
        client.publish(8, float64(far))
        _wait_status(client, 'setpoint rejected', str(controller_reason.value))
        client.publish(8, b'{"data": 1}')  # JSON on a channel advertised as CDR
        _wait_status(client, 'setpoint rejected', 'not a CDR std_msgs/msg/Float64')

        # Parameters: a wrong type and an unknown name are refused; the old value stays.
        kp_h = '/hsv_controller.kp_h'
        old = client.get_parameters([kp_h], 'old')[kp_h]
        assert client.set_parameters({kp_h: 'fast'}, 'wrong type')[kp_h] == old
        _wait_status(client, 'rejected by hsv_controller', 'must be a float, not string')
        client.set_parameters({'/nowhere.gain': 1.0}, 'unknown')
        _wait_status(client, "unknown parameter '/nowhere.gain'")
        assert client.get_parameters([kp_h], 'kept')[kp_h] == old

        # A huge message: refused with a status below the WebSocket frame limit (the
        # connection stays), the connection closed above it (16 MiB); the bridge goes on.
        client.publish(8, bytes(1 << 20))
        _wait_status(client, f'{(1 << 20) + 0} bytes on /hsv/cmd/altitude', 'at most 1024')
        assert client.get_parameters([kp_h], 'still connected')[kp_h] == old
        with contextlib.suppress(ConnectionClosed, OSError):  # closed while sending, maybe
            client.publish(8, bytes(20 << 20))
        client.wait(lambda: client.closed, what='the server to close the connection')

        second = run.client()
        ids = channel_ids(second, ['/hsv/state'])
        states = second.subscribe([ids['/hsv/state']])[ids['/hsv/state']]
        second.wait(lambda: len(second.messages.get(states, [])) >= 10, what='states')
        last = decode('sensor_msgs/msg/JointState', second.messages[states][-1][1])
        # None of the refused setpoints reached the controller: the altitude holds its trim.
        assert abs(last.position[3] - trim_h) < 5.0
        second.close()
        assert run.process.poll() is None, run.text()


def test_slow_and_killed_clients_lose_nothing_from_the_run_or_the_bag(ros_env, tmp_path):
    bag, csv = tmp_path / 'bag', tmp_path / 'run.csv'
    # 3x real time: margin for the recorder on a loaded machine (at its 15x cap, with five
    # nodes on two busy cores, it lost a state now and then with no Foxglove client at all;
    # at 5x under the full suite, an answer).
    args = ('--duration', 30, '--max-rtf', 3, '--record', bag, '--csv', csv)
    with Run(ros_env, tmp_path, *args) as run:
        run.running()
        lister = run.client()
        every = every_channel_id(lister)
        # The slow client: a tiny receive window, and it reads nothing after the handshake.
        slow = stalled_client(run.url, every)
        # The killed client: subscribed to everything, reading, then SIGKILLed mid-stream.
        killed = subprocess.Popen(
            [sys.executable, str(REPO / 'tests' / 'foxglove_client.py'), run.url],
            stdout=subprocess.PIPE,
            text=True,
            env=ros_env,
        )
        assert int(killed.stdout.readline()) >= 0
        killed.kill()
        killed.wait()
        lister.close()
        assert run.end() == 0, run.text()
        slow.close()

    # The run went to its end, and the bag holds every state and every answer of it.
    published = csv_states(csv)
    assert max(published) == 30_000_000_000
    messages = read_independently(bag)
    recorded = {
        log_time: list(msg.position) for topic, log_time, msg in messages if topic == '/hsv/state'
    }
    # The recorder may miss the very first samples of a run, Foxglove or not (it cannot yet
    # tell a matched publisher from one that delivers): from its first state on, nothing.
    first = min(recorded)
    assert first <= 100_000_000
    assert recorded == {t: x for t, x in published.items() if t >= first}
    answered = {log_time for topic, log_time, _ in messages if topic == '/hsv/actuators'}
    assert answered >= set(recorded)
    assert all(
        stamp_ns(msg.header.stamp) == t for topic, t, msg in messages if topic == '/hsv/state'
    )


def test_the_bridge_names_a_client_that_cannot_keep_up(ros_env, tmp_path):
    # Uncapped lockstep: the megabytes that fill the slow client's socket buffers and then
    # its outbox in the SDK come within seconds.
    with Run(ros_env, tmp_path, '--duration', 200) as run:
        run.running()
        lister = run.client()
        # Every channel, the streams among them: the first channels advertised may be the
        # setpoints, /rosout and the like without /clock and /hsv/state, too little to fill
        # the slow client's outbox in the whole run.
        every = every_channel_id(lister)
        lister.close()
        slow = stalled_client(run.url, every)
        host, port = slow.getsockname()
        address = f'{host}:{port}'
        assert run.end() == 0, run.text()  # the run went to its end
        slow.close()
    # The launcher prints every change of health the nodes report on /diagnostics: the
    # bridge named the slow client, or said that it fell behind itself (a machine too busy
    # for it: it yields the CPU to the run); both are messages the client did not get.
    reports = [line for line in run.text().splitlines() if 'hsv_foxglove' in line]
    assert any(
        (f'client {address} not keeping up' in line and 'oldest are dropped' in line)
        or 'the bridge fell behind' in line
        for line in reports
    ), reports


def test_a_port_already_taken_is_one_clear_error(ros_env):
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        port = taken.getsockname()[1]
        result = subprocess.run(
            [str(VENV_BIN / 'hsv_foxglove'), '--ros-args', '-p', f'port:={port}'],
            capture_output=True,
            text=True,
            env=ros_env,
            timeout=60,
        )
    assert result.returncode == 2, result.stdout + result.stderr
    assert f'error: cannot serve on 127.0.0.1:{port}' in result.stdout
    assert 'Address already in use' in result.stdout
    assert 'Traceback' not in result.stdout + result.stderr


def test_the_bridge_serves_on_the_address_it_is_given(ros_env, tmp_path):
    # 127.0.0.2 is a loopback address other than the default 127.0.0.1.
    with Run(ros_env, tmp_path, '--foxglove-address', '127.0.0.2') as run:
        assert run.url.startswith('ws://127.0.0.2:')
        run.running()
        client = run.client()
        try:
            info = client.wait(lambda: client.ops('serverInfo'))[0]
            assert 'time' in info['capabilities']
        finally:
            client.close()
        with socket.socket() as other, pytest.raises(ConnectionRefusedError):
            other.connect(('127.0.0.1', run.port))
    # An address this machine does not have (TEST-NET-1) is one clear error, nothing runs.
    result = subprocess.run(
        [str(VENV_BIN / 'hsv'), 'up', '--foxglove', '--foxglove-address', '192.0.2.1',
         '--foxglove-port', str(run.port), '--log-dir', str(tmp_path / 'refused')],
        capture_output=True, text=True, env=ros_env, timeout=120,
    )  # fmt: skip
    assert result.returncode == 2, result.stdout + result.stderr
    assert_one_line_error(result, f'cannot serve on 192.0.2.1:{run.port}')
    port = subprocess.run(
        [str(VENV_BIN / 'hsv'), 'up', '--foxglove', '--foxglove-port', '65536'],
        capture_output=True, text=True, env=ros_env, timeout=60,
    )  # fmt: skip
    assert_one_line_error(port, 'argument --foxglove-port: must be in [0, 65535], not 65536')
