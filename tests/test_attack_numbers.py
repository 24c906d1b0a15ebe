"""Attack, class 4 of issue 11: numbers that parse but are absurd, at every interface.

Every numeric input has a stated range (hsv_sim.ranges, listed in docs/ros_interface.md),
checked where it enters. Clean outcome: on the command line, one line naming the option and
the range, exit code 2, nothing run; for a node's parameter at start-up, one line and exit 2;
set at run time on a running graph, the set is refused with the reason and the run goes on
unharmed with the old values.
"""

import math
import subprocess

import pytest
from attack import answer, live_run, states_still_come
from cli import assert_one_line_error, run_hsv
from conftest import VENV_BIN
from hsv_sim.ranges import RANGES
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient


@pytest.mark.parametrize(
    ('args', 'fragment'),
    [
        (('trim', '--velocity', '1e308'), '--velocity: must be in [1000, 8000] m/s, not 1e308'),
        (('trim', '--altitude', '1e12'), '--altitude: must be in [5000, 80000] m'),
        (('trim', '--velocity', '-5'), '--velocity: must be in'),
        (('tune', '--velocity', 'nan'), "'nan' is not a finite number"),
        (('simulate', '--duration', '1e12'), '--duration: must be in (0, 10000] s'),
        (('simulate', '--duration', '1e-300'), None),  # accepted: one sample
        (('simulate', '--cl-scale', '1e300'), '--cl-scale: must be in [0, 10]'),
        (('simulate', '--cd-scale', '-1'), '--cd-scale: must be in [0, 10]'),
        (('up', '--realtime', '--rtf', '1e-300'), '--rtf: must be in [0.001, 1000]'),
        (('up', '--rtf', 'inf'), "'inf' is not a finite number"),
        (('up', '--duration', '1e12'), '--duration: must be in [0, 1e+06] s'),
        (('up', '--max-rtf', '1e300'), '--max-rtf: must be in [0, 1000]'),
        (('up', '--foxglove', '--foxglove-port', '99999'), '--foxglove-port: must be in'),
        (('step', 'altitude', '+50', '--timeout', 'nan'), "--timeout: 'nan' is not a finite"),
        (('step', 'altitude', '+50', '--timeout', '-1'), '--timeout: must be in (0, 3600] s'),
        (('envelope', '--speeds', '4000', '5000', '1e-300'), 'more than 10000 grid points'),
        (('schedule', '--rounds', '1e3'), "--rounds: '1e3' is not a whole number"),
        (('robust', 'montecarlo', '--workers', '100000'), '--workers: must be in [1, 256]'),
        (('replay', '.', '--rate', '1e300'), '--rate: must be in [0.001, 1000]'),
        (('replay', '.', '--start', '-1'), '--start: must be in [0, 1e+06] s'),
        (('replay', '.', '--wait-for-subscribers', '-5'), '--wait-for-subscribers: must be in'),
        (('maneuver', '--schedule', 'x', '--duration', '1e12'), '--duration: must be in (0,'),
        # Grid ends beyond the envelope (a trim at 1e300 m/s overflowed) and grids whose axes
        # pass but whose product is days of trims.
        (('envelope', '--speeds', '1e300', '1e301', '1e299'), '--speeds: the grid 1e+300..'),
        (('schedule', '--altitudes', '1', '2', '1'), '--altitudes: the grid 1..2 must lie'),
        (
            ('envelope', '--speeds', '1000', '8000', '1', '--altitudes', '5000', '80000', '8'),
            '--speeds x --altitudes: 7001 x 9376 = 65641376 grid points, more than 40000',
        ),
        (('robust', 'interval', '--scan', '100000000'), '--scan: must be in [0, 1000000] points'),
        (('robust', 'interval', '--range', '1e-300', '1e300'), '--range: must be in [0.01, 10]'),
        (('robust', 'domain', '--box', '1e-300', '1e300', '1e-300', '1e300'), '--box: must be'),
        (('robust', 'domain', '--box', '0.5', '1e300', '0.5', '1.5'), '--box: must be in'),
        (('robust', 'montecarlo', '--samples', '1000000000000'), '--samples: must be in [1, 1'),
        (('robust', 'montecarlo', '--seed', '-1'), '--seed: must be in [0, 4294967295]'),
        (('robust', 'montecarlo', '--batch-size', '0'), '--batch-size: must be in [1, 100000]'),
        (('up', '--namespace', 'a' * 300), '--namespace: namespace '),
    ],
)
def test_an_absurd_number_on_the_command_line_is_one_line(tmp_path, args, fragment):
    result = run_hsv(*args, timeout=120)
    if fragment is None:  # the edge itself is inside the range
        assert result.returncode == 0, result.stderr
        return
    assert result.returncode == 2, result.stderr
    assert_one_line_error(result, fragment)
    assert result.stdout == ''


@pytest.mark.parametrize(
    ('executable', 'parameter', 'fragment'),
    [
        ('hsv_plant', 'real_time_factor:=1e-300', 'real_time_factor must be in [0.001, 1000]'),
        ('hsv_plant', 'velocity:=1e308', 'velocity must be in [1000, 8000] m/s'),
        ('hsv_plant', 'cl_scale:=1e300', 'cl_scale must be in [0, 10]'),
        ('hsv_plant', 'duration:=1e12', 'duration must be in [0, 1e+06] s'),
        ('hsv_controller', 'delta_e_max:=1e300', 'delta_e_max must be in [-1.5708, 1.5708] rad'),
        ('hsv_controller', 'state_timeout:=-1.0', 'state_timeout must be in [0.01, 3600] s'),
    ],
)
def test_an_absurd_node_parameter_at_start_up_is_one_line(ros_env, executable, parameter, fragment):
    result = subprocess.run(
        [str(VENV_BIN / executable), '--ros-args', '-p', parameter],
        capture_output=True, text=True, env=ros_env, timeout=120,
    )  # fmt: skip
    assert result.returncode == 2, result.stdout + result.stderr
    output = (result.stdout + result.stderr).strip()
    assert 'Traceback' not in output and len(output.splitlines()) == 1, output
    assert fragment in output, output


RUN_TIME_ATTACKS = [
    ('hsv_plant', 'real_time_factor', 1e-300),
    ('hsv_plant', 'real_time_factor', 1e300),
    ('hsv_plant', 'velocity', 1e308),
    ('hsv_plant', 'altitude', -1e12),
    ('hsv_plant', 'cl_scale', 1e300),
    ('hsv_plant', 'density_scale', -1.0),
    ('hsv_plant', 'command_timeout', math.nan),
    ('hsv_plant', 'duration', 1e12),
    ('hsv_plant', 'control_period', 1e-300),
    ('hsv_controller', 'delta_e_max', 1e300),
    ('hsv_controller', 'delta_e_rate_max', 1e300),
    ('hsv_controller', 'beta_c_max', 1e12),
    ('hsv_controller', 'state_timeout', 1e-300),
    ('hsv_controller', 'kp_h', 1e300),
]


def test_absurd_parameters_set_on_a_running_graph_are_refused_and_the_run_goes_on(
    ros_env, tmp_path
):
    with live_run(tmp_path, ros_env) as (command, node):
        clients = {}
        for target, name, value in RUN_TIME_ATTACKS:
            if target not in clients:
                clients[target] = AsyncParameterClient(node, target)
                assert clients[target].wait_for_services(timeout_sec=60.0)
            future = clients[target].set_parameters([Parameter(name, value=value)])
            reply = answer(node, future).results[0]
            assert not reply.successful, (target, name, value)
            assert name.removesuffix('_scale') in reply.reason, reply.reason
        # The old values stay in force: the plant is still flying in real time at the trim
        # condition, its states arriving and finite.
        states = states_still_come(node, count=20)
        assert all(math.isfinite(v) for msg in states for v in msg.position)
        assert abs(states[-1].position[0] - 4500.0) < 50.0  # V near its trim
        stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in states]
        assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False))
    assert 'rejected parameter change' in command.text()  # reported on /diagnostics


def test_every_range_is_stated_in_the_ros_interface_document():
    from conftest import REPO

    text = (REPO / 'docs' / 'ros_interface.md').read_text()
    for quantity, allowed in RANGES.items():
        assert f'`{quantity}`' in text and allowed.describe() in text, quantity
