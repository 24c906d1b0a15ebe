"""Recording the real plant and controller in lockstep: nothing lost, values exact, with the
recorder in a process of its own (``hsv_recorder``) and in the plant's
(``hsv_recording_plant``, what ``hsv up --record`` starts).

The truth is what the nodes say they published (their own counters, on /diagnostics) and what
an independent subscriber (the launcher's Supervisor, in this process) received; the bag is
read back with ``rosbags``.
"""

import math
import signal
import time

import pytest
from bag_helpers import (
    read_independently,
    stamp_ns,
    start_recorder,
    start_recording_plant,
    stop,
)
from cli import run_hsv
from hsv_bag.reader import BagReader
from hsv_bringup.flight_log import flight
from hsv_bringup.ros.launcher import (
    NodeProcess,
    RosSession,
    executable,
    ros_arguments,
    stop_processes,
)
from hsv_bringup.ros.session import matched_readers
from hsv_sim.contract import run_status as rs
from hsv_sim.ros import runtime as rc
from std_srvs.srv import SetBool

DURATION = 3.0  # s; the pitch-step scenario steps at 2 s
PLANT_TOPICS = ('/clock', '/hsv/state', '/hsv/trim')


def wait_for(predicate, timeout, what):
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f'timed out waiting for {what}'
        time.sleep(0.05)


def recorder_matched(probe):
    """The recorder's run status reports a matched publisher on every topic the run
    publishes."""
    status = probe.run_status('hsv_recorder')
    streams = (*PLANT_TOPICS, '/hsv/actuators')
    # /diagnostics: the plant's, the controller's and the recorder's own.
    return rs.all_matched(status, rs.PUBLISHERS, streams) and rs.all_matched(
        status, rs.PUBLISHERS, ('/diagnostics',), minimum=3
    )


def final_command_count(probe):
    """The controller's count of the commands it published, once it is final, else None.

    Final: the plant has said it finished (after its last state), the probe holds every state
    the plant counts and the command answering the last of them, and a controller heartbeat
    (1 Hz) counts every command the probe received. Its other statuses ('stale state' once
    the plant has stopped) carry no count."""
    plant = probe.diagnostic_status('hsv_plant')
    if plant is None or not plant[1].startswith('finished'):
        return None
    states = probe.states
    if not states or len(states) != int(plant[2]['published /hsv/state']):
        return None
    if states[-1][0] not in probe.commands:
        return None
    count = (probe.status_values('hsv_controller') or {}).get('published /hsv/actuators')
    received = len(probe.streams.messages(rc.TOPIC_ACTUATORS))
    return received if count is not None and int(count) == received else None


def states_after_the_plant_left(probe):
    """Every state the probe received from a plant whose process has exited: once the
    plant's writer has left the probe's graph (nothing more can come from it), a pass of the
    probe's collector that began after that has taken what had arrived."""
    streams = probe.streams
    writers = streams.subscriptions[rc.TOPIC_STATE]
    wait_for(lambda: writers.get_publisher_count() == 0, 60, 'the plant to leave the graph')
    passes = streams.passes
    wait_for(lambda: streams.passes > passes + 1, 60, 'the probe to take what had arrived')
    return probe.states


@pytest.fixture
def nodes(ros_env, tmp_path):
    started = []

    def start(name, parameters):
        node = NodeProcess(
            name, [executable(name), *ros_arguments(parameters)], tmp_path / f'{name}.log'
        )
        node.start(ros_env)
        started.append(node)
        return node

    yield start
    stop_processes(started)


@pytest.mark.parametrize('composed', [False, True], ids=['own process', 'plant process'])
def test_lockstep_run_records_every_message_exactly(ros_env, tmp_path, nodes, composed):
    bag = tmp_path / 'lockstep'
    session = RosSession()
    probe = session.node
    plant_parameters = {'duration': DURATION, 'start_paused': True}
    # A recorder in the plant's process takes the streams from the plant, not from DDS.
    readers = 2 if composed else 3
    try:
        if composed:
            recorder = start_recording_plant(
                ros_env, bag, tmp_path, plant_parameters, {'discovery_period': 0.1}
            )
        else:
            recorder = start_recorder(ros_env, bag, 'discovery_period:=0.1')
            nodes('hsv_plant', plant_parameters)
        nodes('hsv_controller', {'use_sim_time': True, 'scenario': 'pitch-step', 'mode': 'pitch'})
        wait_for(
            lambda: (
                recorder_matched(probe)
                and probe.diagnostic_status('hsv_plant') is not None
                # ... and the publishers have matched their readers: the plant's (controller,
                # recorder apart, probe) and the controller's (plant, recorder apart, probe). A
                # reader that sees a publisher is not yet one the publisher sends to: without
                # this the recorder could miss the first commands.
                and matched_readers(probe, 'hsv_plant', '/clock', readers - 1)
                and matched_readers(probe, 'hsv_plant', '/hsv/state', readers)
                and matched_readers(probe, 'hsv_controller', '/hsv/actuators', readers)
            ),
            60,
            'matching',
        )
        # Published at start-up, possibly before the recorder matched: the t = 0 /clock tick
        # (volatile: a later subscriber never gets it; the plant sends it again on resume).
        # The trim is latched and does arrive.
        before_start = int(probe.diagnostic_status('hsv_plant')[2]['published /clock'])
        client = probe.create_client(SetBool, '/hsv_plant/pause')
        assert client.wait_for_service(timeout_sec=30)
        future = client.call_async(SetBool.Request(data=False))
        wait_for(future.done, 30, 'the plant to resume')
        wait_for(lambda: (probe.plant_status() or {}).get(rs.STATE) == rs.FINISHED, 60, 'the end')
        wait_for(lambda: final_command_count(probe) is not None, 60, 'the controller to count')
        published_commands = final_command_count(probe)
        plant = probe.diagnostic_status('hsv_plant')[2]
        with probe._lock:
            received = list(probe.states)
        code, _, err = stop(recorder, signal.SIGINT)
        assert code == 0, err
    finally:
        session.close()

    messages = read_independently(bag)
    counts = {}
    for topic, _, _ in messages:
        counts[topic] = counts.get(topic, 0) + 1
    clocks = [log_time for topic, log_time, _ in messages if topic == '/clock']
    after_start = int(plant['published /clock']) - before_start
    assert clocks[-after_start:] == [k * 10_000_000 for k in range(after_start)]
    assert len(clocks) in (after_start, after_start + before_start)
    for topic in ('/hsv/state', '/hsv/trim'):
        assert counts[topic] == int(plant[f'published {topic}']), topic
    controller_counts = [
        int(value.value)
        for topic, _, m in messages
        if topic == '/diagnostics' and m.status[0].name.startswith('hsv_controller')
        for value in m.status[0].values
        if value.key == 'published /hsv/actuators'
    ]
    assert counts['/hsv/actuators'] == published_commands
    assert controller_counts and max(controller_counts) <= published_commands
    assert counts['/hsv/state'] >= round(DURATION / 0.01) + 1
    # The recorded states decode to exactly what an independent subscriber received.
    states = [
        (stamp_ns(m.header.stamp), list(m.position), list(m.velocity))
        for topic, _, m in messages
        if topic == '/hsv/state'
    ]
    assert states == received
    # Every state was answered, and the answer is logged at the state's stamp.
    answered = {log_time for topic, log_time, _ in messages if topic == '/hsv/actuators'}
    assert {s[0] for s in states} == answered
    info = run_hsv('bag', 'info', bag, env=ros_env, check=True).stdout
    assert 'clean' in info
    # How the run ended, from the plant's run status recorded in the bag.
    assert f'run:         finished at t = {DURATION:.2f} s' in info
    # The scenario's step is in the controller's status, logged at the sample that applies it
    # (what `hsv plot` draws as the reference).
    recorded = flight(BagReader(bag))
    assert set(recorded.references) == {'theta'}  # pitch mode follows theta alone
    theta = recorded.references['theta']
    trim_theta = recorded.trim['theta']
    stepped = [
        (t, v) for t, v in zip(theta.t, theta.values, strict=True) if abs(v - trim_theta) > 1e-6
    ]
    assert stepped, 'no reference change recorded'
    assert stepped[0][0] == 2.0
    assert stepped[0][1] == pytest.approx(trim_theta + math.radians(2.0), abs=1e-10)


def test_a_stop_in_the_middle_of_a_run_loses_nothing(ros_env, tmp_path, nodes):
    """hsv_recording_plant stopped (SIGINT) in the middle of a lockstep run as fast as the
    machine goes: the bag is closed cleanly and holds every state from the first to the last
    the plant published, in order, all that an independent subscriber received, and the
    command answering each state the plant went on from."""
    bag = tmp_path / 'stopped'
    session = RosSession()
    probe = session.node
    try:
        recorder = start_recording_plant(
            ros_env, bag, tmp_path, {'start_paused': True}, {'discovery_period': 0.1}
        )
        nodes('hsv_controller', {'use_sim_time': True})
        wait_for(
            lambda: (
                recorder_matched(probe)
                and matched_readers(probe, 'hsv_plant', '/hsv/state', 2)
                and matched_readers(probe, 'hsv_controller', '/hsv/actuators', 2)
            ),
            60,
            'matching',
        )
        client = probe.create_client(SetBool, '/hsv_plant/pause')
        assert client.wait_for_service(timeout_sec=30)
        future = client.call_async(SetBool.Request(data=False))
        wait_for(future.done, 30, 'the plant to resume')
        wait_for(lambda: len(probe.states) > 300, 60, 'the run to go on')
        code, _, err = stop(recorder, signal.SIGINT)
        assert code == 0, err
        received = states_after_the_plant_left(probe)
    finally:
        session.close()

    messages = read_independently(bag)
    states = [
        (stamp_ns(m.header.stamp), list(m.position), list(m.velocity))
        for topic, _, m in messages
        if topic == '/hsv/state'
    ]
    stamps = [s[0] for s in states]
    assert stamps == [k * 10_000_000 for k in range(len(stamps))]
    assert len(states) >= len(received) > 300
    assert states[: len(received)] == received
    answered = {log_time for topic, log_time, _ in messages if topic == '/hsv/actuators'}
    assert set(stamps[:-1]) <= answered <= set(stamps)
    assert 'clean' in run_hsv('bag', 'info', bag, env=ros_env, check=True).stdout


def test_a_bad_parameter_of_either_node_stops_the_process_with_one_line(ros_env, tmp_path):
    """hsv_recording_plant: a bad plant parameter is the plant's one-line error (exit 2, before
    any bag directory exists); a bad recorder parameter the recorder's (exit 1)."""
    cases = (
        ('plant', {'velocity': -1.0}, {}, 2, 'hsv_plant: error: '),
        ('recorder', {}, {'queue_depth': 0}, 1, 'hsv_recording_plant: error: queue_depth'),
    )
    for name, plant, recorder, code, line in cases:
        bag = tmp_path / name
        process = start_recording_plant(ros_env, bag, tmp_path, plant, recorder)
        out, err = process.communicate(timeout=60)
        output = (out + err).strip()
        assert process.returncode == code, output
        assert output.startswith(line) and '\n' not in output, output
        assert not bag.exists()
