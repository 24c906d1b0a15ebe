"""Attack, class 6 of issue 11: hostile files (not UTF-8, a YAML alias bomb, YAML 1.1's
reading of numbers).

Clean outcome: one line naming the file and the place, exit code 2, within a bounded time
(the bomb is refused before it is expanded; its error does not quote the structure); a number
written as ``1e300`` is read as a number and refused by its range, not as a string.
"""

import subprocess

import pytest
from cli import assert_one_line_error, run_hsv
from conftest import VENV_BIN

# Nine levels of ten aliases each: 10^9 items once walked.
BOMB = 'a: &a ["x","x","x","x","x","x","x","x","x","x"]\n' + ''.join(
    f'{chr(98 + i)}: &{chr(98 + i)} [' + ','.join([f'*{chr(97 + i)}'] * 10) + ']\n'
    for i in range(9)
)


def test_a_regions_file_that_is_not_utf8_names_the_file_and_the_byte(tmp_path):
    regions = tmp_path / 'regions.yaml'
    regions.write_bytes(b'pitch: {alpha: -0.02, xi: 0.1, omega: 5}\nouter: \xff\xfe\n')
    result = run_hsv('tune', '--regions', regions)
    assert result.returncode == 2
    assert_one_line_error(result, f'regions file {regions} is not UTF-8 text: byte 0xff')
    assert '(line 2)' in result.stderr


@pytest.mark.parametrize('how', ['regions', 'gains'])
def test_a_yaml_alias_bomb_is_refused_at_once_in_one_short_line(tmp_path, how):
    bomb = tmp_path / 'bomb.yaml'
    if how == 'regions':
        bomb.write_text(BOMB)
        args = ('tune', '--regions', bomb)
    else:
        bomb.write_text(
            '/**:\n  ros__parameters:\n'
            + ''.join('    ' + line + '\n' for line in BOMB.splitlines())
        )
        args = ('simulate', '--gains', bomb)
    result = run_hsv(*args, timeout=60)  # a bomb walked would take hours
    assert result.returncode == 2
    assert_one_line_error(result, str(bomb), 'expands to more than 100000 YAML nodes')
    assert len(result.stderr) < 400


def test_a_node_refuses_a_bomb_as_its_parameter_file(ros_env, tmp_path):
    bomb = tmp_path / 'bomb.yaml'
    bomb.write_text(
        '/**:\n  ros__parameters:\n' + ''.join('    ' + line + '\n' for line in BOMB.splitlines())
    )
    result = subprocess.run(
        [str(VENV_BIN / 'gm_tuner'), '--ros-args', '--params-file', str(bomb)],
        capture_output=True, text=True, env=ros_env, timeout=60,
    )  # fmt: skip
    output = (result.stdout + result.stderr).strip()
    assert result.returncode == 2, output
    assert len(output.splitlines()) == 1 and 'expands to more than 100000 YAML nodes' in output, (
        output
    )


def test_a_gain_of_1e300_is_read_as_a_number_and_refused_by_its_range(tmp_path):
    gains = tmp_path / 'gains.yaml'
    gains.write_text('hsv_controller:\n  ros__parameters:\n    kp_h: 1e300\n')
    result = run_hsv('simulate', '--gains', gains)
    assert result.returncode == 2
    assert_one_line_error(result, 'kp_h', 'out of bounds')


def test_a_region_of_1e300_is_read_as_a_number(tmp_path):
    regions = tmp_path / 'regions.yaml'
    regions.write_text('pitch: {alpha: -1e300, xi: 0.1, omega: 5}\n')
    result = run_hsv('tune', '--regions', regions)
    assert result.returncode == 2
    assert_one_line_error(result, f'regions file {regions}, stage pitch')
    assert 'str' not in result.stderr.splitlines()[-1]


# The first line of /etc/shadow as it looks (a made-up hash).
SECRET_LINE = 'root:$6$Qw3rTy$0123456789abcdefSECRET:20228:0:99999:7:::'


@pytest.mark.parametrize(
    'args',
    [
        ('simulate', '--gains', '{file}'),
        ('robust', 'interval', '--gains', '{file}'),
        ('up', '--gains', '{file}'),
        ('maneuver', '--schedule', '{file}'),
        ('tune', '--regions', '{file}'),
    ],
    ids=['simulate-gains', 'robust-gains', 'up-gains', 'maneuver-schedule', 'tune-regions'],
)
def test_an_error_about_a_file_never_quotes_what_the_file_holds(tmp_path, args):
    secret = tmp_path / 'shadow'
    secret.write_text(SECRET_LINE + '\ndaemon:*:20228:0:99999:7:::\n')
    result = run_hsv(*(a.format(file=secret) for a in args), timeout=120)
    assert result.returncode == 2, result.stderr
    assert_one_line_error(result, str(secret))
    assert 'SECRET' not in result.stderr and '99999' not in result.stderr, result.stderr
