"""A parameter file that rcl could not load (missing, not YAML, not a map of nodes) stops
every node executable with one line naming the file and the reason, exit code 2, before
rcl would print its traceback."""

import subprocess

import pytest
from conftest import VENV_BIN
from hsv_sim.contract.params_file import check_params_files, ros_params_files

NODES = (
    'hsv_plant',
    'hsv_controller',
    'gm_tuner',
    'hsv_recorder',
    'hsv_replay',
    'hsv_recording_plant',
)


def test_params_files_are_read_from_the_ros_arguments_only():
    argv = ['node', '--params-file', 'not_ros.yaml', '--ros-args', '--params-file', 'a.yaml']
    argv += ['-p', 'x:=1', '--params-file', 'b.yaml', '--', '--params-file', 'c.yaml']
    assert ros_params_files(argv) == ['a.yaml', 'b.yaml']


def test_a_good_file_passes(tmp_path):
    good = tmp_path / 'good.yaml'
    good.write_text('hsv_plant:\n  ros__parameters:\n    velocity: 4500.0\n')
    check_params_files(['node', '--ros-args', '--params-file', str(good)])


BAD_YAML = 'hsv_plant:\n  ros__parameters:\n    velocity: [4500\n'


def run_node(node, path, env):
    result = subprocess.run(
        [str(VENV_BIN / node), '--ros-args', '--params-file', str(path)],
        env=env, capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert result.returncode == 2, result
    output = (result.stdout + result.stderr).strip()
    assert output.startswith(f'{node}: error: ') and '\n' not in output, output
    assert str(path) in output, output
    return output


@pytest.mark.parametrize('node', NODES)
def test_every_node_gives_one_line_and_exit_code_2(node, tmp_path, ros_env):
    path = tmp_path / 'params.yaml'
    path.write_text(BAD_YAML)
    assert 'is not valid YAML' in run_node(node, path, ros_env)


@pytest.mark.parametrize(
    ('content', 'reason'),
    [
        (None, 'cannot read parameter file'),
        (BAD_YAML, "is not valid YAML: expected ',' or ']'"),
        ('- 1\n- 2\n', 'expected a map of node name'),
        ('hsv_plant: 3\n', 'expected a map of node name'),
    ],
)
def test_the_line_says_what_is_wrong(content, reason, tmp_path, ros_env):
    path = tmp_path / 'params.yaml'
    if content is not None:
        path.write_text(content)
    assert reason in run_node('hsv_controller', path, ros_env)
