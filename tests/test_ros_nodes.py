"""The three nodes as separate processes over real DDS: lockstep reproduction, tuning service,
bad input, faults. The in-test probe is the launcher's own Supervisor node."""

import contextlib
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from attack import sockets
from cli import run_hsv
from conftest import VENV_BIN
from hsv_bringup.ros.launcher import (
    NodeProcess,
    RosSession,
    executable,
    ros_arguments,
    stop_processes,
)
from hsv_bringup.ros.session import RunConfig, matched_readers, run_graph
from hsv_controller.gains import PAPER_GAINS, Gains
from hsv_controller.scenarios import scenario
from hsv_controller.simulation import simulate
from hsv_sim.contract import run_status as rs
from hsv_sim.ros import runtime as rc
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
from std_msgs.msg import Float64
from std_srvs.srv import SetBool, Trigger

from hsv_controller import loops


def wait_for(predicate, timeout=30.0, what='condition'):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f'timed out waiting for {what}')


def call(node, service_type, name, request, timeout=30.0):
    client = node.create_client(service_type, name)
    assert client.wait_for_service(timeout_sec=timeout), f'{name} not available'
    future = client.call_async(request)
    wait_for(future.done, timeout, f'answer from {name}')
    return future.result()


def double(name, value):
    return Parameter(
        name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    )


def string(name, value):
    return Parameter(
        name=name, value=ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    )


def get_doubles(node, target, names):
    answer = call(
        node, GetParameters, f'/{target}/get_parameters', GetParameters.Request(names=names)
    )
    return {
        n: (v.double_value if v.type == ParameterType.PARAMETER_DOUBLE else v.integer_value)
        for n, v in zip(names, answer.values, strict=True)
    }


class Graph:
    """Node processes plus the probe; everything stopped at the end of the test."""

    def __init__(self, env, tmp_path):
        self.env, self.tmp_path, self.nodes = env, tmp_path, []
        self.session = RosSession()
        self.probe = self.session.node

    def start(self, name, parameters=None):
        node = NodeProcess(
            name,
            [executable(name), *ros_arguments(parameters or {})],
            self.tmp_path / f'{name}.{len(self.nodes)}.log',
        )
        node.start(self.env)
        self.nodes.append(node)
        return node

    def close(self):
        self.session.close()
        stop_processes(self.nodes)


@pytest.fixture
def graph(ros_env, tmp_path):
    g = Graph(ros_env, tmp_path)
    yield g
    g.close()


def received_states(probe):
    with probe._lock:
        return list(probe.states)


def test_lockstep_ros_run_reproduces_the_offline_simulation_bit_for_bit(ros_env, tmp_path):
    plan = scenario('altitude-velocity')
    offline = simulate(plan, PAPER_GAINS)
    runs = []
    for index, duration in enumerate((plan.duration, 20.0)):
        csv = tmp_path / f'run{index}.csv'
        result = run_hsv(
            'up', '--scenario', plan.name, '--duration', duration, '--csv', csv, env=ros_env
        )
        assert result.returncode == 0, result.stderr + result.stdout
        runs.append(np.loadtxt(csv, delimiter=',', skiprows=1))
    full, short = runs
    assert full.shape == (offline.t.size, 10)
    assert np.max(np.abs(full[:, 1:8] - offline.x)) <= 1e-9
    assert np.max(np.abs(full[:, 8:10] - offline.u)) <= 1e-9
    # A second run (shorter) is bit-identical to the first over its span.
    assert short.shape[0] == 2001
    assert np.array_equal(short, full[: short.shape[0]])
    # The metrics printed are those of the paper gains' run.
    assert 'h (m)' in result.stdout and 'V (m/s)' in result.stdout


def test_tune_service_pushes_gains_and_an_infeasible_region_changes_nothing(graph):
    graph.start('hsv_plant', {'start_paused': True})
    graph.start(
        'hsv_controller',
        {'use_sim_time': True, 'k_a_alpha': 1.0, 'k_a_q': 1.0, 'scenario': 'altitude-velocity'},
    )
    graph.start('gm_tuner', {'use_sim_time': True})
    probe = graph.probe
    answer = call(probe, Trigger, '/gm_tuner/tune', Trigger.Request(), timeout=120.0)
    assert answer.success, answer.message
    report = json.loads(answer.message)
    names = list(report['gains'])
    pushed = get_doubles(probe, 'hsv_controller', names)
    assert pushed == pytest.approx(report['gains'], rel=1e-12)
    assert pushed['k_a_alpha'] == pytest.approx(4.0368, rel=0.01)  # paper preset reading
    assert any(stage['stage'] == 'pitch' for stage in report['stages'])

    # The controller flies the pushed gains: its first command (the steps of the scenario act
    # at t = 0) is the offline controller's with those gains, not with the ones it started with.
    def first_command(gains):
        plan = scenario('altitude-velocity')
        result = simulate(plan.with_duration(0.01), Gains(**gains))
        return result.u[0]

    call(probe, SetBool, '/hsv_plant/pause', SetBool.Request(data=False))
    wait_for(lambda: probe.commands, what='the first command')
    with probe._lock:
        flown = probe.commands[min(probe.commands)]
    assert flown == pytest.approx(first_command(pushed), abs=1e-12)
    initial = {**PAPER_GAINS.as_dict(), 'k_a_alpha': 1.0, 'k_a_q': 1.0}
    # (The elevator rate limit clips both first elevator commands alike; the throttle differs.)
    assert np.max(np.abs(np.array(flown) - first_command(initial))) > 1e-3
    call(probe, SetBool, '/hsv_plant/pause', SetBool.Request(data=True))

    # A region no gain can meet: the service fails and the controller keeps its gains.
    result = call(
        probe,
        SetParameters,
        '/gm_tuner/set_parameters',
        SetParameters.Request(parameters=[string('region_k_a_q', 'alpha=-50, omega=60')]),
    )
    assert result.results[0].successful
    answer = call(probe, Trigger, '/gm_tuner/tune', Trigger.Request(), timeout=120.0)
    assert not answer.success
    assert 'k_a_q' in json.loads(answer.message)['error']
    assert get_doubles(probe, 'hsv_controller', names) == pushed


def test_bad_input_is_rejected_reported_and_harmless(graph):
    graph.start('hsv_plant')
    graph.start('hsv_controller', {'use_sim_time': True})
    probe = graph.probe
    wait_for(lambda: len(received_states(probe)) > 50, what='the lockstep run to start')
    before = get_doubles(probe, 'hsv_controller', ['kp_h', 'k_a_alpha'])
    bad_parameters = [
        [double('kp_h', math.nan)],
        [double('k_a_alpha', 1e6)],
        [string('k_a_alpha', 'four')],
        [string('mode', 'hover')],
        [double('delta_e_min', 1.0)],  # above delta_e_max
    ]
    for parameters in bad_parameters:
        result = call(
            probe,
            SetParameters,
            '/hsv_controller/set_parameters',
            SetParameters.Request(parameters=parameters),
        )
        assert not result.results[0].successful
        assert result.results[0].reason
    plant_result = call(
        probe,
        SetParameters,
        '/hsv_plant/set_parameters',
        SetParameters.Request(parameters=[double('cl_scale', math.inf)]),
    )
    assert not plant_result.results[0].successful
    assert get_doubles(probe, 'hsv_controller', ['kp_h', 'k_a_alpha']) == before

    publishers = {
        loop: probe.create_publisher(Float64, topic, rc.COMMAND_QOS)
        for topic, loop in loops.LAW.setpoint_topics().items()
    }
    wait_for(
        lambda: all(p.get_subscription_count() for p in publishers.values()), what='controller'
    )
    for loop, value in (('h', math.nan), ('V', math.inf), ('h', 1e7), ('V', -5.0), ('theta', 3.0)):
        publishers[loop].publish(Float64(data=value))
    # A burst of 1000 valid setpoints is absorbed without breaking the lockstep.
    trim_h = probe.trim['h']
    for i in range(1000):
        publishers['h'].publish(Float64(data=trim_h + 10.0 + i * 0.001))
    count = len(received_states(probe))
    wait_for(lambda: len(received_states(probe)) > count + 300, what='the run to go on')

    # Rejected setpoints are told as rejected states are: the first at once, the others
    # counted in the next summary (a flood must not become one WARN per message).
    wait_for(
        lambda: any('rejected setpoint' in m and '(5 in all)' in m for m in probe.messages()),
        what='the count of the rejected setpoints',
    )
    text = ' | '.join(m for m in probe.messages() if 'rejected' in m)
    for fragment in ('kp_h', 'k_a_alpha', 'hover', 'finite', 'delta_e'):
        assert fragment in text, text
    assert 'cl_scale' in text
    states = received_states(probe)
    stamps = sorted({s[0] for s in states})
    steps = np.diff(stamps)
    assert np.all(steps == steps[0]), 'the lockstep skipped or repeated a period'
    assert all(np.all(np.isfinite(s[1])) for s in states)
    # The run-status contract counts each rejected input where it came in, with the reason.
    plant = probe.plant_status()
    assert plant[rs.STATE] == rs.RUNNING
    assert plant[rs.REJECTED] == {rs.PARAMETERS: 1}
    assert 'cl_scale' in plant[rs.LAST_REJECTION]['reason']
    setpoint = {loop: topic for topic, loop in loops.LAW.setpoint_topics().items()}
    wait_for(
        lambda: probe.run_status('hsv_controller')[rs.REJECTED].get(setpoint['h']) == 2,
        what='the controller status to count the rejected setpoints',
    )
    controller = probe.run_status('hsv_controller')
    assert controller[rs.REJECTED] == {
        rs.PARAMETERS: 5,
        setpoint['h']: 2,
        setpoint['V']: 2,
        setpoint['theta']: 1,
    }
    # The last setpoint of the burst is the one in force.
    wait_for(
        lambda: (
            probe.run_status('hsv_controller')[rs.REFERENCES]['h'] == trim_h + 10.0 + 999 * 0.001
        ),
        what='the last setpoint of the burst in the controller status',
    )


def test_a_setpoint_sent_once_as_soon_as_its_subscriber_appears_is_flown(graph):
    """A client does what ROS users do: waits for a subscriber on /hsv/cmd/altitude and
    publishes once. The controller is up before it can fly (no plant, so no trim yet): the
    setpoint is held, said so, and flown once the plant comes. Plant and controller are
    processes of their own over DDS; the containers run this same code."""
    controller = graph.start('hsv_controller', {'use_sim_time': True})
    probe = graph.probe
    publisher = probe.create_publisher(Float64, '/hsv/cmd/altitude', rc.COMMAND_QOS)
    wait_for(lambda: publisher.get_subscription_count() >= 1, 60.0, 'the setpoint subscriber')
    target = 33500.0 + 50.0  # the plant's default trim altitude + 50 m
    publisher.publish(Float64(data=target))
    # The controller's log, not /diagnostics: its one 'held' status is volatile, lost to the
    # probe if the controller's writer has not matched the probe's reader yet.
    wait_for(
        lambda: 'held until the trim arrives' in controller.log_path.read_text(),
        60.0,
        'the controller to say it holds the setpoint',
    )
    # Started paused, resumed once its states reach the probe as well as the controller: a
    # plant that ran at once could fly its first steps before the probe's subscription had
    # matched (the first state received was then 27 m up the climb).
    graph.start('hsv_plant', {'duration': 60.0, 'start_paused': True})
    wait_for(
        lambda: matched_readers(probe, 'hsv_plant', '/hsv/state', 2),
        60.0,
        "the plant's states matched by the controller and the probe",
    )
    call(probe, SetBool, '/hsv_plant/pause', SetBool.Request(data=False))
    wait_for(
        lambda: (s := probe.plant_status()) is not None and s[rs.STATE] == rs.FINISHED,
        300.0,
        'the 60 s run to finish',
    )
    heights = [position[3] for _, position, _ in received_states(probe)]
    assert heights[0] == pytest.approx(33500.0, abs=1e-6)
    # The altitude loop took the step: h within a few metres of it after 60 s (left at the
    # trim, it would stay 50 m short).
    assert heights[-1] - 33500.0 > 40.0, heights[-1]
    assert controller.alive(), controller.tail()
    log = controller.log_path.read_text()
    assert 'held' in log and 'now applied' in log, log
    assert 'rejected setpoint' not in log, log


def test_controller_and_plant_faults(graph):
    graph.start('hsv_plant', {'command_timeout': 0.5})
    controller = graph.start('hsv_controller', {'use_sim_time': True})
    probe = graph.probe
    wait_for(lambda: len(received_states(probe)) > 50, what='the lockstep run to start')
    controller.process.kill()
    wait_for(
        lambda: probe.plant_status() and probe.plant_status()[rs.CONTROLLER_LOST],
        what='the plant to report the controller lost',
    )
    wait_for(
        lambda: rc.level_name(probe.diagnostic_status('hsv_plant')[0]) == 'WARN',
        what='the plant WARN on /diagnostics',
    )
    count = len(received_states(probe))
    wait_for(lambda: len(received_states(probe)) > count + 20, what='the plant to keep publishing')
    held = [s[0] for s in received_states(probe)[-5:]]
    assert held == sorted(held)
    assert any('holding the trim command' in m for m in probe.messages('hsv_plant'))
    graph.start('hsv_controller', {'use_sim_time': True})
    wait_for(lambda: not probe.plant_status()[rs.CONTROLLER_LOST], what='lockstep to resume')

    plant = graph.nodes[0]
    plant.process.kill()
    wait_for(
        lambda: (s := probe.run_status('hsv_controller')) and s[rs.STATE] == rs.STALE,
        timeout=15.0,
        what='the controller to report stale state',
    )
    wait_for(
        lambda: any('stale state' in m for m in probe.messages('hsv_controller')),
        what='the stale state on /diagnostics',
    )


def test_wrong_sign_gains_stop_the_run_with_error_and_no_nan(graph):
    graph.start('hsv_plant')
    graph.start(
        'hsv_controller',
        {'use_sim_time': True, 'k_a_alpha': -4.0, 'k_a_q': -2.0, 'scenario': 'altitude-velocity'},
    )
    probe = graph.probe
    wait_for(
        lambda: (s := probe.plant_status()) and s[rs.STATE] == rs.STOPPED,
        timeout=60.0,
        what='the plant to stop',
    )
    status = probe.plant_status()
    message = status[rs.REASON]
    # The status holds the last good state, one period before the refused one.
    assert message.startswith(f'simulation stopped at t = {status[rs.SIM_TIME] + 0.01:.2f} s')
    # /diagnostics says the same to people (it may arrive after the run status).
    wait_for(
        lambda: (d := probe.diagnostic_status('hsv_plant')) and rc.level_name(d[0]) == 'ERROR',
        what='the plant ERROR on /diagnostics',
    )
    # The offline simulation of the same gains stops at t = 0.9 s on alpha > 20 deg.
    assert 'left the envelope' in message and 'alpha' in message
    assert 't = 0.9' in message
    assert all(
        np.all(np.isfinite(s[1])) and np.all(np.isfinite(s[2])) for s in received_states(probe)
    )
    pause = call(probe, SetBool, '/hsv_plant/pause', SetBool.Request(data=False))
    assert pause.success


def test_hsv_step_sends_relative_and_absolute_setpoints(graph, ros_env):
    graph.start('hsv_plant')
    graph.start('hsv_controller', {'use_sim_time': True})
    probe = graph.probe
    wait_for(lambda: len(received_states(probe)) > 20, what='the lockstep run to start')
    trim_h = probe.trim['h']
    sent = run_hsv('step', 'altitude', '+50', env=ros_env)
    assert sent.returncode == 0, sent.stderr
    assert f'data={trim_h + 50.0!r}' in sent.stdout

    def reference_h():
        status = probe.run_status('hsv_controller')
        return status and status.get(rs.REFERENCES, {}).get('h')

    wait_for(lambda: reference_h() == trim_h + 50.0, what='the controller to take the step')
    # Relative to the current setpoint, not to the trim.
    again = run_hsv('step', 'altitude', '+25', env=ros_env)
    assert f'data={trim_h + 75.0!r}' in again.stdout, again.stderr
    absolute = run_hsv('step', 'pitch', '=3deg', env=ros_env)
    assert f'data={math.radians(3.0)!r}' in absolute.stdout, absolute.stderr
    rejected = run_hsv('step', 'velocity', '--absolute', '-5', env=ros_env)
    assert rejected.returncode != 0 and 'rejected setpoint' in rejected.stderr
    assert 'Traceback' not in rejected.stderr


def test_realtime_mode_holds_the_last_command_and_tracks_a_pitch_step(ros_env, tmp_path):
    csv = tmp_path / 'realtime.csv'
    result = run_hsv(
        'up',
        '--realtime',
        '--rtf',
        '5',
        '--scenario',
        'pitch-step',
        '--duration',
        '4',
        '--csv',
        csv,
        env=ros_env,
    )
    assert result.returncode == 0, result.stderr + result.stdout
    table = np.loadtxt(csv, delimiter=',', skiprows=1)
    t, theta = table[:, 0], table[:, 5]
    assert t[-1] == pytest.approx(4.0)
    assert np.allclose(np.diff(t), 0.01)
    trim_theta = theta[0]
    # The commands arrive asynchronously (zero-order hold), yet the loop closes: theta
    # follows the 2 deg step of t = 2 s and has come most of the way by t = 4 s.
    assert abs(theta[t < 2.0] - trim_theta).max() < math.radians(0.01)
    assert theta[-1] - trim_theta == pytest.approx(math.radians(2.0), rel=0.2)


def test_hsv_up_without_scenario_or_csv_adds_no_reader_to_the_lockstep_loop(ros_env):
    """An open run keeps no trajectory: the launcher watches /diagnostics only (it would
    otherwise be one more reader of every state and command, and hold them all in memory)."""
    import rclpy
    from sensor_msgs.msg import JointState

    rclpy.init()
    try:
        # A plain reader of both streams (a Supervisor here would be another run's launcher,
        # which hsv up refuses to share the domain with).
        probe = rclpy.create_node('reader_probe')
        for topic in (rc.TOPIC_STATE, rc.TOPIC_ACTUATORS):
            probe.create_subscription(JointState, topic, lambda _msg: None, 10)
        # At real-time pace: the probe has discovered the nodes' readers long before the end.
        command = [str(VENV_BIN / 'hsv'), 'up', '--duration', '3', '--max-rtf', '1']
        run = subprocess.Popen(
            command, env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        readers = {rc.TOPIC_STATE: 0, rc.TOPIC_ACTUATORS: 0}
        while run.poll() is None:
            for topic in readers:
                readers[topic] = max(readers[topic], probe.count_subscribers(topic))
            time.sleep(0.02)
        out, err = run.communicate()
        probe.destroy_node()
    finally:
        rclpy.try_shutdown()
    assert run.returncode == 0, err + out
    assert 'finished at t = 3.00 s' in err
    # The readers: the controller (state) or the plant (commands), and this test's probe.
    assert readers == {rc.TOPIC_STATE: 2, rc.TOPIC_ACTUATORS: 2}


def _cmdline(pid):
    try:
        with open(f'/proc/{pid}/cmdline', 'rb') as cmdline:
            return cmdline.read()
    except FileNotFoundError:
        return b''


def _gone(pid):
    """True once ``pid`` has exited (a zombie left for init to reap counts as exited)."""
    try:
        with open(f'/proc/{pid}/stat') as stat:
            return stat.read().rsplit(')', 1)[1].split()[0] == 'Z'
    except FileNotFoundError:
        return True


@pytest.mark.skipif(not shutil.which('setpriv'), reason='util-linux setpriv is not installed')
def test_nodes_stop_when_their_launcher_is_killed(ros_env, tmp_path):
    launcher = subprocess.Popen(
        [
            sys.executable,
            '-c',
            'import os, sys, time; from hsv_bringup.ros.launcher import NodeProcess, executable; '
            f"node = NodeProcess('hsv_plant', [executable('hsv_plant')], "
            f"__import__('pathlib').Path({str(tmp_path / 'plant.log')!r})); "
            'node.start(dict(os.environ)); print(node.process.pid, flush=True); time.sleep(120)',
        ],
        env=ros_env,
        stdout=subprocess.PIPE,
        text=True,
    )
    plant = int(launcher.stdout.readline())
    try:
        # Running as the node (past setpriv and the bootstrapper's re-exec) and up: its DDS
        # participant has opened its sockets.
        wait_for(lambda: b'hsv_plant' in _cmdline(plant), what='the plant to start')
        wait_for(lambda: sockets(plant) >= 1 or _gone(plant), 60.0, 'the plant in ROS')
        assert not _gone(plant)
        launcher.send_signal(signal.SIGKILL)
        launcher.wait()
        wait_for(lambda: _gone(plant), timeout=15.0, what='the orphaned plant to stop')
    finally:
        for pid in (launcher.pid, plant):
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        launcher.wait()


def test_lockstep_pace_cap_holds_the_run_to_its_real_time_factor(ros_env, monkeypatch):
    """max_real_time_factor (hsv up --max-rtf, no cap by default): a 1 s lockstep run at most
    2x real time lasts at least 0.5 s of wall time, and stays exact."""
    for name, value in ros_env.items():
        monkeypatch.setenv(name, value)
    outcome = run_graph(
        RunConfig(scenario='pitch-step', duration=1.0, max_real_time_factor=2.0, quiet=True)
    )
    assert outcome.completed, outcome.reason
    # 0.5 s from the plant's first step; the launcher starts its watch a little later (it
    # waits for the answer to its unpause call). Uncapped, this run takes about 0.04 s.
    assert outcome.run_seconds >= 0.45
    offline = simulate(scenario('pitch-step'), PAPER_GAINS)
    assert outcome.x.shape == (101, 7)
    assert np.array_equal(outcome.x, offline.x[:101])
    bad = run_hsv('up', '--max-rtf', '-1', env=ros_env)
    assert bad.returncode == 2 and '--max-rtf: must be in [0, 1000]' in bad.stderr
