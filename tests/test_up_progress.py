"""What `hsv up` shows while it runs: the vehicle (h, V, theta) and the setpoints in force, in
a run that collects nothing (the README's first flight); and a launcher whose ROS thread fails
ends the run and says why instead of watching nothing."""

import math
import re
import signal
import time

import pytest
from attack import Command
from cli import run_hsv
from hsv_bringup.ros import session
from hsv_bringup.ros.launcher import RosSession
from hsv_sim.contract import run_status as rs

PROGRESS = re.compile(
    r't = +(?P<t>[\d.]+) s  h = +(?P<h>[\d.]+) m  V = +(?P<V>[\d.]+) m/s  '
    r'theta = +(?P<theta>-?[\d.]+) deg  \((?P<setpoints>[^)]*)\)'
)


def controller_status(mode_loops, **references):
    return {rs.REFERENCES: references, rs.FOLLOWING: list(mode_loops)}


def test_the_setpoints_in_force_are_shown_in_their_display_units():
    status = controller_status(('h', 'V'), theta=0.05, h=33550.0, V=4530.0)
    assert session.setpoints_text(status) == '  (h_d 33550.00 m, V_d 4530.00 m/s)'
    pitch = controller_status(('theta',), theta=0.05, h=33550.0, V=4530.0)
    assert session.setpoints_text(pitch) == f'  (theta_d {math.degrees(0.05):.2f} deg)'
    # Nothing to show before the controller has reported (or if its status lacks them).
    assert session.setpoints_text(None) == ''
    assert session.setpoints_text({rs.REFERENCES: {'h': 1.0}}) == ''


def progress_lines(text):
    return [match.groupdict() for match in PROGRESS.finditer(text)]


def test_hsv_up_shows_the_vehicle_and_the_setpoints_of_a_step(ros_env, tmp_path):
    with Command(tmp_path, 'up', '--realtime', '--duration', '600', env=ros_env) as up:
        up.wait_for_text('running (realtime)')
        deadline = time.monotonic() + 60.0
        while not progress_lines(up.text()):
            assert time.monotonic() < deadline, up.text()
            time.sleep(0.2)
        first = progress_lines(up.text())[0]
        # At the trim of the default flight condition (docs/model.md: alpha 2.847 deg, level).
        assert float(first['h']) == pytest.approx(33500.0, abs=0.5)
        assert float(first['V']) == pytest.approx(4500.0, abs=0.1)
        assert float(first['theta']) == pytest.approx(2.847, abs=0.01)
        assert first['setpoints'] == 'h_d 33500.00 m, V_d 4500.00 m/s'
        stepped = run_hsv('step', 'altitude', '+50', env=ros_env, timeout=120)
        assert stepped.returncode == 0, stepped.stderr
        deadline = time.monotonic() + 60.0
        while True:
            after = [p for p in progress_lines(up.text()) if p['setpoints'].startswith('h_d 33550')]
            # The vehicle climbs toward the new setpoint (the step settles in about 11 s).
            if after and float(after[-1]['h']) > 33510.0:
                break
            assert time.monotonic() < deadline, up.text()
            time.sleep(0.2)
        assert after[-1]['setpoints'] == 'h_d 33550.00 m, V_d 4500.00 m/s'
        assert up.stop_with(signal.SIGINT) == 128 + signal.SIGINT


def test_a_failed_ros_thread_ends_the_run_with_the_reason(ros_env):
    ros = RosSession(collect=False, run_id='0123456789abcdef')
    try:

        def fail():
            raise RuntimeError('the callback broke')

        ros.node.create_timer(0.01, fail)
        deadline = time.monotonic() + 30.0
        while ros.node.failure is None:
            assert time.monotonic() < deadline, 'the spin thread did not report its failure'
            time.sleep(0.05)
        assert 'the callback broke' in ros.node.failure
        config = session.RunConfig(quiet=True)
        assert session._supervise(config, ros.node, []) == (False, ros.node.failure)
    finally:
        ros.close()
