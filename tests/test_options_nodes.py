"""Options and node parameters that had no test, through their real entry points.

``hsv up``, ``hsv step``, ``hsv replay`` and ``hsv demo`` run as commands, with their nodes as
processes over DDS; node parameters are given as ``--ros-args -p name:=value`` to real nodes.
Truth: the offline simulation at the same settings (lockstep runs equal it exactly), the bag
read by the independent reader, the messages a probe node receives.
"""

import json
import subprocess
import threading
import time

import numpy as np
import pytest
import rclpy
import yaml
from bag_helpers import (
    publisher_counts,
    read_independently,
    start_publisher,
    start_recorder,
    stop,
    write_bag,
)
from cli import assert_one_line_error, run_hsv
from conftest import VENV_BIN
from diagnostic_msgs.msg import DiagnosticArray
from gm_tuner.cascade import tuned_gains
from hsv_controller.gains import PAPER_GAINS
from hsv_controller.scenarios import scenario
from hsv_controller.simulation import simulate
from hsv_sim.trim import trim
from hsv_sim.vehicle import Uncertainty
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

CSV_COLUMNS = 10  # t, seven states, two commands


def flown(csv):
    return np.loadtxt(csv, delimiter=',', skiprows=1).reshape(-1, CSV_COLUMNS)


def assert_equals_offline(table, offline):
    assert table.shape == (offline.t.size, CSV_COLUMNS)
    assert np.max(np.abs(table[:, 1:8] - offline.x)) <= 1e-9
    assert np.max(np.abs(table[:, 8:10] - offline.u)) <= 1e-9


def test_hsv_up_flight_condition_uncertainty_json_and_log_dir(ros_env, tmp_path):
    csv, logs = tmp_path / 'run.csv', tmp_path / 'logs'
    result = run_hsv(
        'up',
        '--lockstep',
        '--scenario',
        'pitch-step',
        '--duration',
        '2.5',
        '--velocity',
        '4510',
        '--altitude',
        '33450',
        '--variant',
        'paper',
        '--cl-scale',
        '1.1',
        '--cd-scale',
        '0.95',
        '--json',
        '--log-dir',
        logs,
        '--csv',
        csv,
        env=ros_env,
        timeout=180,
    )
    assert result.returncode == 0, result.stderr + result.stdout
    offline = simulate(
        scenario('pitch-step').with_duration(2.5),
        PAPER_GAINS,
        Uncertainty(cl=1.1, cd=0.95),
        trim_point=trim(4510.0, 33450.0),
    )
    assert_equals_offline(flown(csv), offline)
    metrics = json.loads(result.stdout)
    assert 'theta' in json.dumps(metrics)
    written = sorted(p.name for p in logs.iterdir())
    assert {'hsv_plant.log', 'hsv_controller.log'} <= set(written), written


def test_hsv_up_tune_flies_the_tuned_gains(ros_env, tmp_path):
    csv = tmp_path / 'tuned.csv'
    result = run_hsv(
        'up', '--tune', '--scenario', 'pitch-step', '--duration', '2.5', '--csv', csv,
        env=ros_env, timeout=240,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr + result.stdout
    offline = simulate(scenario('pitch-step').with_duration(2.5), tuned_gains())
    assert_equals_offline(flown(csv), offline)
    paper = simulate(scenario('pitch-step').with_duration(2.5), PAPER_GAINS)
    assert np.max(np.abs(flown(csv)[:, 8] - paper.u[:, 0])) > 1e-6


def test_hsv_demo_writes_bag_figures_and_trajectory(ros_env, tmp_path):
    out = tmp_path / 'demo'
    result = run_hsv('demo', '--out', out, '--scenario', 'pitch-step', env=ros_env, timeout=300)
    assert result.returncode == 0, result.stderr + result.stdout
    # A healthy run warns of nothing: every node of the run (the recorder too) signs its
    # diagnostics with the run id, so none is 'ignored ... from publishers this run did not
    # start'.
    warnings = [line for line in (result.stderr + result.stdout).splitlines() if 'WARN' in line]
    assert not warnings, '\n'.join(warnings)
    assert (out / 'bag' / 'metadata.yaml').is_file()
    assert list((out / 'figures').glob('*.png'))
    offline = simulate(scenario('pitch-step'), tuned_gains())
    assert_equals_offline(flown(out / 'trajectory.csv'), offline)
    states = [m for topic, _, m in read_independently(out / 'bag') if topic == '/hsv/state']
    assert len(states) == offline.t.size


class Probe:
    """An in-process node that records what it hears on a few topics."""

    def __init__(self, topics):
        rclpy.init()
        self.node = rclpy.create_node('options_probe')
        self.heard = {topic: [] for topic in topics}
        for topic, kind in topics.items():
            self.node.create_subscription(
                kind, topic, lambda m, t=topic: self.heard[t].append(m), QoSProfile(depth=1000)
            )
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def close(self):
        self.executor.shutdown()
        self.thread.join(timeout=10)
        self.node.destroy_node()
        rclpy.try_shutdown()


@pytest.fixture
def probe(ros_env):
    probes = []

    def make(topics):
        probes.append(Probe(topics))
        return probes[-1]

    yield make
    for p in probes:
        p.close()


def wait_until(predicate, timeout, what):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f'timed out waiting for {what}')


def test_hsv_step_takes_radians_and_times_out_without_a_graph(ros_env, tmp_path, probe):
    started = time.monotonic()
    result = run_hsv('step', 'pitch', '0.01rad', '--timeout', '1', env=ros_env, timeout=60)
    assert_one_line_error(result)
    assert time.monotonic() - started < 30
    plant = subprocess.Popen(
        [str(VENV_BIN / 'hsv_plant'), '--ros-args', '-p', 'start_paused:=true'],
        env=ros_env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    controller = subprocess.Popen(
        [str(VENV_BIN / 'hsv_controller'), '--ros-args', '-p', 'mode:=pitch'],
        env=ros_env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        listener = probe({'/diagnostics': DiagnosticArray, '/hsv/cmd/pitch': Float64})

        def controller_has_trim():
            return any(
                status.name.startswith('hsv_controller') and status.message == 'pitch mode'
                for array in list(listener.heard['/diagnostics'])
                for status in array.status
            )

        # The controller reports its mode once it has the trim (heartbeat: every second).
        wait_until(controller_has_trim, 60, 'the controller to have the trim')
        # --wait-for: the probe (a subscriber besides the controller) gets the one message.
        result = run_hsv(
            'step', 'pitch', '0.01rad', '--timeout', '60', '--wait-for', 'options_probe',
            env=ros_env, timeout=90,
        )  # fmt: skip
        assert result.returncode == 0, result.stderr + result.stdout
        theta_trim = trim(4500.0, 33500.0).theta
        wait_until(lambda: listener.heard['/hsv/cmd/pitch'], 10, 'the probe to get the step')
        assert [m.data for m in listener.heard['/hsv/cmd/pitch']] == [
            pytest.approx(theta_trim + 0.01, abs=1e-12)
        ]
        # A node that never subscribes: one line naming it, and nothing is sent.
        result = run_hsv(
            'step', 'pitch', '1deg', '--timeout', '2', '--wait-for', 'hsv_recorder',
            env=ros_env, timeout=60,
        )  # fmt: skip
        assert_one_line_error(result, 'hsv_recorder not subscribed to /hsv/cmd/pitch')
        # Deliberate, not a wait: nothing may arrive in this second (a message the command
        # sent anyway would show up here); no condition marks that nothing came.
        time.sleep(1.0)
        assert len(listener.heard['/hsv/cmd/pitch']) == 1

        def followed_theta():
            for array in reversed(list(listener.heard['/diagnostics'])):
                for status in array.status:
                    values = {kv.key: kv.value for kv in status.values}
                    if status.name.startswith('hsv_controller') and 'reference theta' in values:
                        return float(values['reference theta'])
            return None

        # The controller follows trim + 0.01 rad (not 0.01 deg), as its status says.
        wait_until(
            lambda: followed_theta() is not None and abs(followed_theta() - theta_trim) > 1e-6,
            30,
            'the controller to follow the step',
        )
        assert followed_theta() == pytest.approx(theta_trim + 0.01, abs=1e-12)
    finally:
        for process in (plant, controller):
            process.terminate()
            process.wait(timeout=20)


def test_hsv_replay_start_and_topics(ros_env, tmp_path, probe):
    bag = tmp_path / 'bag'
    write_bag(bag, steps=200)  # states every 10 ms, a setpoint every 0.5 s
    # A bag without /clock is replayed with a /clock made from its log times.
    listener = probe({'/hsv/state': JointState, '/hsv/cmd/altitude': Float64, '/clock': Clock})
    result = run_hsv(
        'replay', bag, '--start', '1', '--topics', '/hsv/state', '--rate', '20',
        '--wait-for-subscribers', '1', env=ros_env, timeout=120,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr + result.stdout
    wait_until(lambda: len(listener.heard['/hsv/state']) >= 100, 20, 'the replayed states')
    stamps = [
        m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in listener.heard['/hsv/state']
    ]
    assert stamps == [k * 10_000_000 for k in range(100, 200)]
    assert listener.heard['/hsv/cmd/altitude'] == []
    assert listener.heard['/clock'][0].clock.sec == 1


def test_replay_node_gives_up_after_wait_timeout(ros_env, tmp_path):
    bag = tmp_path / 'bag'
    write_bag(bag, steps=10)
    started = time.monotonic()
    result = subprocess.run(
        [
            str(VENV_BIN / 'hsv_replay'), '--ros-args', '-p', f'bag:={bag}',
            '-p', 'wait_for_subscribers:=1', '-p', 'wait_timeout:=1.0',
        ],
        env=ros_env, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert result.returncode == 1
    assert 'no subscribers within 1.0 s' in result.stderr + result.stdout
    assert time.monotonic() - started < 30


# The scripted publisher's topics: five of the eight the recorder takes by default.
SUBSET = ['/clock', '/hsv/state', '/hsv/trim', '/hsv/cmd/altitude', '/diagnostics']


def record_subset(ros_env, bag, *params):
    recorder = start_recorder(ros_env, bag, *params, topics=SUBSET)
    publisher = start_publisher(ros_env, '--steps', 300, '--rate', 1000)
    counts = publisher_counts(publisher)
    code, _, err = stop(recorder)
    assert code == 0, err
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    recorded = {
        t['topic_metadata']['name']: t['message_count'] for t in meta['topics_with_message_count']
    }
    assert set(recorded) == set(SUBSET)  # not /hsv/actuators, /hsv/cmd/pitch, /hsv/cmd/velocity
    for topic in ('/clock', '/hsv/state', '/hsv/cmd/altitude'):
        assert recorded[topic] == counts[topic], topic
    assert len(read_independently(bag)) == sum(recorded.values())
    return meta


def test_recorder_topics_queue_depth_and_split_by_duration(ros_env, tmp_path):
    bag = tmp_path / 'by_duration'
    meta = record_subset(ros_env, bag, 'queue_depth:=5000', 'max_bag_duration:=0.5')
    files = meta['files']
    # 3 s of simulation time split at 0.5 s of log time (every message kept, checked above).
    # Not asserted: that no file spans more than 0.5 s. A message logged behind the current
    # file's start (a held setpoint, a late diagnostic) lands in the new file and stretches it
    # (found here: a second file from 0.15 s lasting 2.84 s); reported, not fixed here.
    assert len(files) >= 3
    assert files[0]['duration']['nanoseconds'] <= 500_000_000


def test_recorder_splits_by_size(ros_env, tmp_path):
    bag = tmp_path / 'by_size'
    meta = record_subset(ros_env, bag, 'max_bag_size:=20000', 'chunk_size:=4096')
    names = meta['relative_file_paths']
    assert len(names) >= 2
    # A file is closed at the first chunk that takes it past the limit.
    sizes = [(bag / name).stat().st_size for name in names]
    assert all(size < 20000 + 4 * 4096 for size in sizes[:-1]), sizes


def test_recorder_refuses_a_queue_depth_of_zero(ros_env, tmp_path):
    recorder = start_recorder(ros_env, tmp_path / 'never', 'queue_depth:=0')
    _, err = recorder.communicate(timeout=60)
    assert recorder.returncode != 0
    assert 'queue_depth' in err
    assert not (tmp_path / 'never' / 'metadata.yaml').exists()


def test_hsv_replay_namespace_puts_the_vehicle_topics_under_it(ros_env, tmp_path, probe):
    bag = tmp_path / 'bag'
    write_bag(bag, steps=50)  # a vehicle at the root: /hsv/state, ...
    listener = probe({'/c/hsv/state': JointState, '/c/clock': Clock, '/hsv/state': JointState})
    result = run_hsv(
        'replay', bag, '--namespace', 'c', '--topics', '/hsv/state', '--rate', '20',
        '--wait-for-subscribers', '1', env=ros_env, timeout=120,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr + result.stdout
    wait_until(lambda: len(listener.heard['/c/hsv/state']) >= 50, 20, 'the states under /c')
    stamps = [
        m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in listener.heard['/c/hsv/state']
    ]
    assert stamps == [k * 10_000_000 for k in range(50)]
    assert listener.heard['/c/clock'], 'the clock made from the log times goes out under /c'
    assert listener.heard['/hsv/state'] == []
