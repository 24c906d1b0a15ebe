"""Attack, class 5 of issue 11: the plant's inputs, by rogue publishers in processes of their
own (tests/rogue_publisher.py) on a running graph over real DDS.

- actuator commands of 1e5, 1e200, nan, of the wrong length and beyond the elevator's travel
  on /hsv/actuators beside the controller of a real-time run: the plant ignores them (they are
  not its controller's), names the rogue on /diagnostics and in its status, flies on;
- the same commands to a plant with no controller (the rogue is then the topic's only driver):
  refused (absurd) or saturated at the actuator's limit, each reported; flown to the edge of
  the envelope, the plant stops with ERROR and why, alive, and published no NaN;
- a rogue answering every state in lockstep (racing the controller): ignored, and the run
  equals the offline simulation bit for bit;
- a rogue /hsv/trim (plausible numbers at another flight condition): the controller and the
  tuner do not re-trim, and say so; a rogue /hsv/state: reported.
"""

import contextlib
import signal
import subprocess
import sys
import time

import numpy as np
import rclpy
from attack import live_run, spin_until, states_still_come, wait_for
from cli import run_hsv
from conftest import REPO, VENV_BIN
from diagnostic_msgs.msg import DiagnosticArray
from hsv_controller.gains import PAPER_GAINS
from hsv_controller.scenarios import scenario
from hsv_controller.simulation import simulate
from hsv_sim.contract import run_status as rs
from hsv_sim.ros import runtime as rc
from hsv_sim.ros.input_sources import SUMMARY_INTERVAL
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from hsv_sim import ranges

ROGUE = REPO / 'tests' / 'rogue_publisher.py'
# The attack's commands, in turn: absurd (refused), non-finite, the wrong length, and beyond
# the elevator's travel (pi/2: saturated).
STATE_NAMES = 'V,alpha,q,h,theta,beta,beta_dot'
BAD_COMMANDS = ('1e5,0.2', '1e200,0.2', 'nan,0.2', '0.1', '3.0,0.2')


@contextlib.contextmanager
def rogue(env, tmp_path, node, *args):
    """tests/rogue_publisher.py running as node ``node`` (until the block ends)."""
    output = tmp_path / f'{node}.out'
    with output.open('w') as file:
        process = subprocess.Popen(
            [sys.executable, str(ROGUE), *args, '--node', node],
            stdout=file, stderr=subprocess.STDOUT, env=env,
        )  # fmt: skip
        try:
            wait_for(lambda: 'rogue: publishing' in output.read_text(), 120.0, f'{node} running')
            yield output
        finally:
            process.send_signal(signal.SIGINT)
            try:
                process.wait(60.0)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()


class Watcher:
    """/diagnostics and the run statuses, as a monitoring tool reads them."""

    def __init__(self, node):
        self.node = node
        self.diagnostics = []
        self.statuses = {}
        node.create_subscription(
            DiagnosticArray, '/diagnostics', lambda m: self.diagnostics.extend(m.status), 1000
        )
        node.create_subscription(String, '/hsv/status', self._on_status, rc.STATUS_READER_QOS)

    def _on_status(self, msg):
        status = rs.decode(msg.data)
        self.statuses[status[rs.NODE]] = status

    def said(self, level, node, fragment):
        return any(
            s.hardware_id == node
            and rc.level_number(s.level) == rc.level_number(level)
            and fragment in s.message
            for s in self.diagnostics
        )

    def wait_said(self, level, node, fragment, timeout=120.0):
        assert spin_until(self.node, lambda: self.said(level, node, fragment), timeout), (
            f'no {rc.level_name(level)} from {node} with {fragment!r}; got:\n'
            + '\n'.join(f'{s.hardware_id}: {s.message}' for s in self.diagnostics[-30:])
        )

    def wait_status(self, node, predicate, timeout=120.0):
        assert spin_until(self.node, lambda: predicate(self.statuses.get(node) or {}), timeout), (
            self.statuses.get(node)
        )
        return self.statuses[node]


def assert_flyable(states):
    """Every state finite and inside the envelope."""
    for msg in states:
        assert ranges.state_violation(list(msg.position)) is None, msg.position


def test_rogue_publishers_on_a_running_graph_are_ignored_and_reported(ros_env, tmp_path):
    with live_run(tmp_path, ros_env, '--tune') as (command, node):
        watcher = Watcher(node)
        watcher.wait_status('hsv_controller', lambda s: s.get(rs.REFERENCES))
        references = dict(watcher.statuses['hsv_controller'][rs.REFERENCES])
        assert references['V'] == 4500.0 and references['h'] == 33500.0

        # Actuator commands beside the controller's: ignored, the rogue named.
        with rogue(ros_env, tmp_path, 'rogue_actuators', '/hsv/actuators', 'delta_e,beta_c',
                   *BAD_COMMANDS):  # fmt: skip
            watcher.wait_said(
                rc.WARN, 'hsv_plant', 'a second publisher on /hsv/actuators: /rogue_actuators'
            )
            watcher.wait_said(
                rc.WARN, 'hsv_plant', 'ignored a message on /hsv/actuators from /rogue_actuators'
            )
            status = watcher.wait_status(
                'hsv_plant', lambda s: (s.get(rs.IGNORED) or {}).get('/hsv/actuators', 0) > 10
            )
            assert status[rs.OTHER_PUBLISHERS]['/hsv/actuators'] == ['/rogue_actuators']
            states = states_still_come(node, count=50)
        assert_flyable(states)
        assert abs(states[-1].position[0] - 4500.0) < 5.0  # still at the trim, unharmed
        plant = watcher.statuses['hsv_plant']
        assert plant[rs.STATE] == rs.RUNNING and plant[rs.CLAMPED] == 0
        assert plant[rs.REJECTED].get('/hsv/actuators', 0) == 0  # none even looked at

        # A trim at another (plausible) flight condition: nobody re-trims.
        rogue_trim = '5000,0.05,0,34000,0.05,0.3,0.01,0.3'
        with rogue(ros_env, tmp_path, 'rogue_trim', '/hsv/trim', ','.join(rc.TRIM_NAMES),
                   rogue_trim, '--latched', '--period', '0.5'):  # fmt: skip
            for reader in ('hsv_controller', 'gm_tuner'):
                watcher.wait_said(rc.WARN, reader, 'a second publisher on /hsv/trim: /rogue_trim')
            watcher.wait_status(
                'hsv_controller', lambda s: (s.get(rs.IGNORED) or {}).get('/hsv/trim', 0) >= 2
            )
            # And a second publisher of states.
            state = '4000,0.05,0,30000,0.05,0.3,0'
            with rogue(ros_env, tmp_path, 'rogue_state', '/hsv/state', STATE_NAMES, state):
                watcher.wait_said(
                    rc.WARN, 'hsv_controller', 'a second publisher on /hsv/state: /rogue_state'
                )
                watcher.wait_status(
                    'hsv_controller',
                    lambda s: (s.get(rs.IGNORED) or {}).get('/hsv/state', 0) > 5,
                )
        controller = watcher.statuses['hsv_controller']
        assert controller[rs.REFERENCES] == references  # not re-trimmed at V 5000, h 34000
        assert controller[rs.STATE] == rs.READY
        assert not any(
            s.hardware_id == 'gm_tuner' and 'V 5000' in s.message for s in watcher.diagnostics
        )
        assert_flyable(states_still_come(node, count=20))
    assert 'a second publisher on /hsv/trim: /rogue_trim' in command.text()


def test_a_plant_driven_by_a_rogue_saturates_refuses_and_stops_at_the_envelope(ros_env, tmp_path):
    log = tmp_path / 'plant.log'
    with log.open('w') as file:
        plant = subprocess.Popen(
            [str(VENV_BIN / 'hsv_plant'), '--ros-args', '-p', 'time_mode:=realtime'],
            stdout=file, stderr=subprocess.STDOUT, env=ros_env,
        )  # fmt: skip
    rclpy.init()
    try:
        node = rclpy.create_node('monitor')
        watcher = Watcher(node)
        watcher.wait_status('hsv_plant', lambda s: s.get(rs.STATE) == rs.RUNNING)
        states = []
        node.create_subscription(JointState, '/hsv/state', states.append, 1000)
        with rogue(ros_env, tmp_path, 'rogue', '/hsv/actuators', 'delta_e,beta_c', *BAD_COMMANDS):
            watcher.wait_said(
                rc.WARN, 'hsv_plant', '/hsv/actuators is driven by /rogue, not /hsv_controller'
            )
            watcher.wait_said(rc.WARN, 'hsv_plant', 'delta_e = 3 clamped to 1.5708')
            watcher.wait_said(rc.WARN, 'hsv_plant', 'rejected actuator command: ')
            # Held at full elevator, the vehicle pitches out of the envelope: the plant stops.
            stopped = watcher.wait_status('hsv_plant', lambda s: s.get(rs.STATE) == rs.STOPPED)
            # A stopped plant still refuses (and counts) the rogue's garbage, told at most every
            # few seconds with the count so far.
            watcher.wait_said(rc.WARN, 'hsv_plant', ' in all)')
        assert 'left the envelope' in stopped[rs.REASON], stopped[rs.REASON]
        watcher.wait_said(rc.ERROR, 'hsv_plant', 'left the envelope')
        # Each bad command counted: three kinds refused, every fifth one saturated.
        final = watcher.statuses['hsv_plant']
        assert final[rs.REJECTED]['/hsv/actuators'] >= 3
        assert final[rs.CLAMPED] >= 1
        spin_until(node, lambda: False, 1.0)  # the last states in flight
        assert len(states) > 10
        assert_flyable(states)
        assert plant.poll() is None, 'the plant died instead of stopping'
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
        plant.send_signal(signal.SIGINT)
        plant.wait(60.0)
    text = log.read_text()
    assert 'Traceback' not in text, text
    assert 'rejected actuator command: ' in text and 'clamped to 1.5708' in text


def test_a_rogue_racing_the_controller_in_lockstep_changes_nothing(ros_env, tmp_path):
    plan = scenario('pitch-step')
    offline = simulate(plan, PAPER_GAINS)
    csv = tmp_path / 'run.csv'
    with rogue(ros_env, tmp_path, 'rogue', '/hsv/actuators', 'delta_e,beta_c', '0.05,0.3',
               '--answer-states') as output:  # fmt: skip
        # At most twice real time, so that the rogue surely answers while the run goes on.
        result = run_hsv(
            'up', '--scenario', plan.name, '--duration', plan.duration, '--max-rtf', '2',
            '--csv', csv, '--log-dir', tmp_path / 'logs', env=ros_env, timeout=600,
        )  # fmt: skip
    assert result.returncode == 0, result.stderr + result.stdout
    sent = int(output.read_text().split('rogue: sent ')[1].split()[0])
    assert sent > 100, f'the rogue answered only {sent} states'
    # Reported by the plant (in its log: the launcher may not yet read /diagnostics then).
    plant_log = (tmp_path / 'logs' / 'hsv_plant.log').read_text()
    assert 'a second publisher on /hsv/actuators: /rogue' in plant_log, plant_log
    run = np.loadtxt(csv, delimiter=',', skiprows=1)
    assert run.shape == (offline.t.size, 10)
    assert np.array_equal(run[:, 1:8], offline.x)
    assert np.array_equal(run[:, 8:10], offline.u)


def test_a_flood_of_bad_setpoints_is_counted_and_told_in_a_few_lines(ros_env, tmp_path):
    """50 Hz of refused setpoints for 5 s: each counted in the controller's status, told as the
    rogue states and commands are (the first at once, then a count every few seconds), not
    one WARN line each."""
    from std_msgs.msg import Float64

    with live_run(tmp_path, ros_env) as (command, node):
        watcher = Watcher(node)
        publisher = node.create_publisher(Float64, '/hsv/cmd/altitude', rc.COMMAND_QOS)
        assert spin_until(node, lambda: publisher.get_subscription_count() >= 1, 60.0)
        sent, started = 0, time.monotonic()
        for _ in range(250):  # 5 s at 50 Hz (longer on a loaded machine: measured below)
            publisher.publish(Float64(data=1e9))  # far beyond the accepted offset from trim
            sent += 1
            spin_until(node, lambda: False, 0.02)
        topic = '/hsv/cmd/altitude'
        watcher.wait_status(
            'hsv_controller', lambda s: (s.get(rs.REJECTED) or {}).get(topic) == sent, 60.0
        )
        watcher.wait_said(rc.WARN, 'hsv_controller', 'rejected setpoint: ')
        seconds = time.monotonic() - started
    log = (tmp_path / 'logs' / 'hsv_controller.log').read_text()
    told = [line for line in log.splitlines() if 'rejected setpoint' in line]
    # The first at once, then at most one line per summary interval of the flood's duration,
    # each with the count so far.
    assert 1 <= len(told) <= 2 + seconds / SUMMARY_INTERVAL, '\n'.join(told)
    assert all(line.endswith(' in all)') for line in told[1:]), told
