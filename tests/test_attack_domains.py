"""Attack, class 2 of issue 11: two runs in one domain, and a rogue publisher in the run's.

- a second ``hsv up`` in the domain of a running one: refused in one line, exit code 4,
  nothing started (no child process, no temporary directory); ``hsv demo`` and ``hsv replay``
  there too, the previous demo's bag left as it was; the first run flies on and stops cleanly;
- two ``hsv up`` started at once in one domain (neither in the graph yet): one refused at
  once, the other runs;
- the same with ``--domain auto``: it moves to a free domain, says which first, and equals
  the offline simulation while the first run flies on;
- a rogue node in the domain of a lockstep scenario run publishes a run status claiming that
  the plant finished, actuator commands with wrong values and an ERROR in the plant's name on
  /diagnostics: the run ignores them all (its trajectory equals the offline simulation) and
  says how many it ignored.
"""

import fcntl
import json
import re
import signal
import subprocess
import threading

import numpy as np
from attack import Command, children, live_run, states_still_come, wait_for
from bag_helpers import write_bag
from cli import assert_one_line_error, run_hsv
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from hsv_bringup.ros import domains
from hsv_controller.gains import PAPER_GAINS
from hsv_controller.scenarios import scenario
from hsv_controller.simulation import simulate
from hsv_sim.contract import run_status as rs
from hsv_sim.ros import runtime as rc
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState
from std_msgs.msg import String

SCENARIO, DURATION = 'pitch-step', 4.0


def _finish(command, timeout=300.0):
    """The exit code of ``command``, and every child process it had meanwhile."""
    seen = set()
    while command.process.poll() is None:
        seen.update(children(command.pid))
        try:
            command.process.wait(0.1)
        except subprocess.TimeoutExpired:
            pass
        timeout -= 0.1
        assert timeout > 0, command.text()
    return command.process.returncode, seen


def _equals_offline(csv_path):
    offline = simulate(scenario(SCENARIO).with_duration(DURATION), PAPER_GAINS)
    run = np.loadtxt(csv_path, delimiter=',', skiprows=1)
    assert run.shape == (offline.t.size, 10)
    assert np.max(np.abs(run[:, 1:8] - offline.x)) <= 1e-9
    assert np.max(np.abs(run[:, 8:10] - offline.u)) <= 1e-9


def test_a_second_run_in_the_domain_is_refused_and_the_first_flies_on(ros_env, tmp_path):
    scratch = tmp_path / 'tmp'  # the second run's temporary directory: nothing may appear
    scratch.mkdir()
    domain = ros_env['ROS_DOMAIN_ID']
    with live_run(tmp_path, ros_env) as (first, node):
        second_env = {**ros_env, 'TMPDIR': str(scratch)}
        with Command(tmp_path, 'up', '--realtime', '--duration', '600', env=second_env) as second:
            code, started = _finish(second)
        assert code == domains.EXIT_IN_USE, second.text()
        assert not started
        assert list(scratch.iterdir()) == []
        lines = second.text().strip().splitlines()
        assert len(lines) == 1, lines
        assert re.fullmatch(
            rf'hsv: error: another run is using ROS_DOMAIN_ID {domain} \(nodes '
            r'(/hsv_\w+)(, /\w+)* seen\); stop it, or use --namespace NS, or --domain auto',
            lines[0],
        ), lines[0]
        # The other launching commands: refused before anything, the old demo bag kept.
        old_bag = tmp_path / 'demo' / 'bag'
        old_bag.mkdir(parents=True)
        (old_bag / 'metadata.yaml').write_text('a bag of a previous demo\n')
        (old_bag / 'bag_0.mcap').write_bytes(b'recorded before')
        write_bag(tmp_path / 'replayed')
        for args in (
            ('demo', '--out', tmp_path / 'demo', '--domain', domain),
            ('replay', tmp_path / 'replayed', '--domain', domain),
        ):
            refused = run_hsv(*args, env=second_env)
            assert refused.returncode == domains.EXIT_IN_USE, refused.stderr
            assert_one_line_error(refused, f'another run is using ROS_DOMAIN_ID {domain}')
            assert refused.stdout == '' and len(refused.stderr.splitlines()) == 1
        assert sorted(p.name for p in old_bag.iterdir()) == ['bag_0.mcap', 'metadata.yaml']
        assert sorted(p.name for p in (tmp_path / 'demo').iterdir()) == ['bag']
        assert list(scratch.iterdir()) == []
        # The first run is unharmed: its plant still publishes (live_run then stops it).
        assert len(states_still_come(node)) >= 10
        assert 'Traceback' not in first.text()


def test_two_runs_started_at_once_in_one_domain_one_is_refused(ros_env, tmp_path):
    """Started together, one of them runs and the other is refused, in the words of what it
    found: the other's lock file if it looked at the graph before the other's nodes were in
    it, else those nodes. Which, the machine's load decides (under load the loser's look at the
    graph can start seconds after the winner's, and see its launcher); the lock file alone is
    the next test's."""
    domain = ros_env['ROS_DOMAIN_ID']
    launch = ('up', '--realtime', '--duration', '600')
    with (
        Command(tmp_path, *launch, env=ros_env) as one,
        Command(tmp_path, *launch, env=ros_env) as other,
    ):
        wait_for(
            lambda: one.process.poll() is not None or other.process.poll() is not None,
            120.0,
            'one launcher refused',
        )
        refused, running = (one, other) if one.process.poll() is not None else (other, one)
        assert refused.process.returncode == domains.EXIT_IN_USE, refused.text()
        lines = refused.text().strip().splitlines()
        assert len(lines) == 1, lines
        assert re.fullmatch(
            rf'hsv: error: (another launch on this machine is starting or running a run in '
            rf'ROS_DOMAIN_ID {domain}|another run is using ROS_DOMAIN_ID {domain} \(nodes '
            r'/hsv_\w+(, /\w+)* seen\)); stop it, or use --namespace NS, or --domain auto',
            lines[0],
        ), lines[0]
        running.wait_for_text('running (')
        assert running.stop_with(signal.SIGINT) == 130
        assert 'Traceback' not in running.text()


def test_a_launch_whose_nodes_are_not_in_the_graph_yet_refuses_a_second(ros_env, tmp_path):
    """A launch holds its vehicle's lock file from before it starts a node: a second launch
    that finds the graph empty is refused by the lock alone (the lock held here, by this test,
    as a launch still starting its nodes holds it)."""
    domain = ros_env['ROS_DOMAIN_ID']
    with (
        domains.locks_directory()
        .joinpath(domains._vehicle_lock_name(int(domain), ''))
        .open('a') as lock
    ):
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        with Command(tmp_path, 'up', '--realtime', '--duration', '600', env=ros_env) as second:
            code, started = _finish(second)
    assert code == domains.EXIT_IN_USE, second.text()
    assert not started
    assert second.text().strip().splitlines() == [
        f'hsv: error: another launch on this machine is starting or running a run in '
        f'ROS_DOMAIN_ID {domain}; stop it, or use --namespace NS, or --domain auto'
    ]


def test_domain_auto_moves_to_a_free_domain_and_both_runs_are_right(ros_env, tmp_path):
    csv = tmp_path / 'moved.csv'
    with live_run(tmp_path, ros_env) as (first, node):
        with Command(
            tmp_path, 'up', '--domain', 'auto', '--scenario', SCENARIO,
            '--duration', DURATION, '--csv', csv, env=ros_env,
        ) as moved:  # fmt: skip
            code, _ = _finish(moved)
        assert code == 0, moved.text()
        first_line = moved.text().splitlines()[0]
        found = re.fullmatch(r'hsv up: running in ROS_DOMAIN_ID (\d+) \((.*)\)', first_line)
        assert found, first_line
        assert found.group(1) != ros_env['ROS_DOMAIN_ID']
        assert 'ignored' not in moved.text()
        _equals_offline(csv)
        assert len(states_still_come(node)) >= 10


WRONG_COMMAND = [0.1, 0.5]  # delta_e rad, beta_c: in range, not the controller's


class Rogue:
    """A node that claims, in the run's domain, that the plant finished, publishes wrong
    actuator commands and an ERROR in the plant's name.

    On each command of the controller, a wrong one with the stamp of the controller's
    previous command: a launcher that took it would keep it in place of the controller's (the
    later of two messages of one stamp wins), while the plant in lockstep, which takes only
    the answer to its current state, has stepped past that stamp already (the controller
    answered the next state). (A wrong command of the current stamp, or a wrong state, would
    race the plant's and the controller's own inputs: the nodes' checks, class 5.)
    """

    def __init__(self, node):
        self.status = node.create_publisher(String, rc.TOPIC_STATUS, rc.STATUS_QOS)
        self.commands = node.create_publisher(JointState, rc.TOPIC_ACTUATORS, rc.STREAM_QOS)
        self.diagnostics = node.create_publisher(DiagnosticArray, rc.TOPIC_DIAGNOSTICS, 10)
        self.published = 0
        self._previous = None
        node.create_subscription(JointState, rc.TOPIC_ACTUATORS, self._echo, rc.STREAM_QOS)
        node.create_timer(0.05, self._claim)

    def _echo(self, msg):
        if list(msg.position) == WRONG_COMMAND:
            return  # one of ours
        if self._previous is not None:
            self.commands.publish(
                JointState(
                    header=self._previous.header, name=list(msg.name), position=WRONG_COMMAND
                )
            )
            self.published += 1
        self._previous = msg

    def _claim(self):
        for run_id in (None, 'not-this-run'):
            document = rs.decode(rs.encode('hsv_plant', rs.FINISHED, 1.0, reason='rogue claim'))
            document[rs.RUN_ID] = run_id
            self.status.publish(String(data=json.dumps(document)))
        lie = DiagnosticStatus(level=rc.ERROR, name='hsv_plant: simulation', message='rogue')
        self.diagnostics.publish(DiagnosticArray(status=[lie]))


def test_a_rogue_publisher_in_the_domain_is_ignored_and_reported(ros_env, tmp_path):
    import rclpy

    csv = tmp_path / 'run.csv'
    rclpy.init()
    executor = SingleThreadedExecutor()
    try:
        node = rclpy.create_node('rogue_publisher')
        rogue = Rogue(node)
        executor.add_node(node)
        spinner = threading.Thread(target=executor.spin, daemon=True)
        spinner.start()
        with Command(
            # At real-time pace: the rogue has matched the controller's commands long before
            # the end (in lockstep the pace changes no number).
            tmp_path, 'up', '--scenario', SCENARIO, '--duration', DURATION, '--csv', csv,
            '--max-rtf', '1', env=ros_env,
        ) as run:  # fmt: skip
            code, _ = _finish(run)
        executor.shutdown()
        spinner.join(timeout=10.0)
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
    text = run.text()
    assert code == 0, text
    assert rogue.published > 0
    _equals_offline(csv)
    # Neither lie is told (the plant itself names the rogue as a second publisher of commands).
    assert 'rogue claim' not in text and 'simulation: rogue' not in text
    found = re.search(
        r'\[WARN \] hsv_launcher: ignored (\d+) commands, (\d+) run statuses and (\d+) '
        r'diagnostics from publishers this run did not start',
        text,
    )
    assert found, text
    assert all(int(count) > 0 for count in found.groups())
