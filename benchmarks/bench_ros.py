"""Benchmark of the ROS graph; run on demand (`make bench`).

Prints, measured in the same run on this machine:
- the real-time factor of the offline simulation of the 100 s altitude-velocity scenario;
- the real-time factor of the same scenario through hsv_plant + hsv_controller in lockstep
  (separate processes, DDS; the launcher watching /diagnostics only), and the ratio of the
  two; then the same run with the launcher also keeping every state and command, as
  ``hsv up --scenario`` does for its metrics (one more reader on the two busiest topics);
- one lockstep step against the bare DDS round trip of a JointState between two processes;
- the state-period jitter in real-time mode at RTF 1 (median and p99 of the wall-clock interval
  between consecutive /hsv/state messages, minus the 10 ms period).

The speed of a shared 2-core VM drifts by tens of percent from minute to minute, so the offline
and lockstep runs alternate, REPEATS times each, and the median and range are printed; the ratio
is that of the medians. ``--repeats N`` changes the count.
"""

import argparse
import os
import pathlib
import subprocess
import sys
import tempfile
import time

import numpy as np
import rclpy
from dds_echo import PING, PONG, endpoints
from hsv_bringup.launcher import NodeProcess, RosSession, executable, ros_arguments, stop_processes
from hsv_bringup.session import RunConfig, run_graph
from hsv_controller.gains import PAPER_GAINS
from hsv_controller.scenarios import scenario
from hsv_controller.simulation import simulate
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool

from hsv_sim import ros_common as rc


def offline_rtf(plan):
    started = time.perf_counter()
    simulate(plan, PAPER_GAINS)
    return plan.duration / (time.perf_counter() - started)


def lockstep_rtf(plan, collect):
    started = time.perf_counter()
    outcome = run_graph(RunConfig(scenario=plan.name, quiet=True, collect=collect))
    wall = time.perf_counter() - started
    assert outcome.completed, outcome.reason
    return plan.duration / outcome.run_seconds, outcome.run_seconds, wall


def dds_round_trip(count=5000):
    """Wall time (s) of one /hsv/state-like JointState sent to another rclpy process and back,
    through the same poller and QoS as the lockstep loop: the floor of one lockstep step,
    which takes three messages (state, /clock, actuators) and the numerics."""
    echo = subprocess.Popen([sys.executable, str(pathlib.Path(__file__).with_name('dds_echo.py'))])
    rclpy.init()
    node = Node('bench_ping')
    try:
        ping, pong, poller = endpoints(node, PING, PONG)
        deadline = time.monotonic() + 30.0
        while ping.get_subscription_count() < 1 or pong.get_publisher_count() < 1:
            assert time.monotonic() < deadline, 'the echo process did not connect'
            time.sleep(0.05)
        time.sleep(0.5)
        msg = rc.state_message(0.0, [0.0] * 7, [0.0] * 7)
        started = time.perf_counter()
        for _ in range(count):
            ping.publish(msg)
            assert poller.take(5.0) is not None, 'no echo'
        return (time.perf_counter() - started) / count
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        echo.wait(timeout=30.0)


def realtime_jitter(seconds=10.0):
    log_dir = tempfile.mkdtemp(prefix='bench_ros_')
    nodes = [
        NodeProcess(
            name,
            [executable(name), *ros_arguments(parameters)],
            pathlib.Path(log_dir) / f'{name}.log',
        )
        for name, parameters in (
            ('hsv_plant', {'time_mode': 'realtime', 'real_time_factor': 1.0, 'start_paused': True}),
            ('hsv_controller', {'use_sim_time': True}),
        )
    ]
    arrivals = []
    session = RosSession()
    try:
        session.node.create_subscription(
            JointState,
            rc.TOPIC_STATE,
            lambda _msg: arrivals.append(time.monotonic()),
            rc.STREAM_QOS,
        )
        for node in nodes:
            node.start(dict(os.environ))
        client = session.node.pause_client
        assert client.wait_for_service(timeout_sec=30.0)
        time.sleep(2.0)
        future = client.call_async(SetBool.Request(data=False))
        while not future.done():
            time.sleep(0.01)
        time.sleep(seconds)
    finally:
        session.close()
        stop_processes(nodes)
    intervals = np.diff(np.array(arrivals[10:])) - 0.01
    return np.median(intervals), np.percentile(np.abs(intervals), 99), len(arrivals)


REPEATS = 5


def spread(values):
    return f'median {np.median(values):.1f} (range {min(values):.1f} - {max(values):.1f})'


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeats', type=int, default=REPEATS, help='runs of each kind')
    repeats = max(1, parser.parse_args().repeats)
    os.environ.setdefault('ROS_DOMAIN_ID', '97')
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    plan = scenario('altitude-velocity')
    print(f'cores: {os.cpu_count()}; python {sys.version.split()[0]}', flush=True)
    offline, ros, runs, walls, collected = [], [], [], [], []
    for index in range(repeats):
        offline.append(offline_rtf(plan))
        rtf, run, wall = lockstep_rtf(plan, collect=False)
        ros.append(rtf)
        runs.append(run)
        walls.append(wall)
        collected.append(lockstep_rtf(plan, collect=True)[0])
        print(
            f'  run {index + 1}/{repeats}: offline RTF {offline[-1]:.1f}, lockstep ROS RTF '
            f'{rtf:.1f} ({run:.2f} s wall for 100 s, {wall:.1f} s with start-up and shut-down), '
            f'{collected[-1]:.1f} with the launcher keeping every state',
            flush=True,
        )
    print(f'offline simulation, 100 s at 100 Hz: real-time factor {spread(offline)}', flush=True)
    print(
        f'lockstep ROS run (plant + controller over DDS, 100 s at 100 Hz): real-time factor '
        f'{spread(ros)}; {np.median(runs):.2f} s wall for 100 s, {np.median(walls):.1f} s '
        'with start-up and shut-down',
        flush=True,
    )
    print(
        'the same with the launcher keeping every state and command (hsv up --scenario, '
        f'for the metrics): real-time factor {spread(collected)}',
        flush=True,
    )
    print(f'ratio offline / lockstep ROS: {np.median(offline) / np.median(ros):.1f}', flush=True)
    round_trip = dds_round_trip()
    step = np.median(runs) / round(plan.duration / 0.01)
    print(
        f'one lockstep step: {step * 1e6:.0f} us; a bare JointState round trip between two '
        f'rclpy processes: {round_trip * 1e6:.0f} us (the DDS floor of a step)',
        flush=True,
    )
    median, p99, count = realtime_jitter()
    print(
        f'real-time mode, RTF 1, {count} states: period jitter median {median * 1e3:+.3f} ms, '
        f'p99 |jitter| {p99 * 1e3:.3f} ms',
        flush=True,
    )


if __name__ == '__main__':
    main()
