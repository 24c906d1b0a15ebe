"""Each compose service's command, run as its container would run it but outside Docker:
through docker/entrypoint.sh (a stand-in ROS setup, the venv as the workspace), with the
service's Fast DDS profile, loading the same parameter files from ros2_ws/src/hsv_bringup.
The node starts and holds exactly the parameters of its files and -p overrides."""

import importlib.util
import pathlib

import pytest
from conftest import VENV_BIN
from container_helpers import (
    SERVICE_NODES,
    console_scripts,
    entrypoint_env,
    expected_parameters,
    get_parameters,
    load_compose,
    run_through_entrypoint,
    stop,
)
from hsv_bag.ros.messages import encode
from hsv_bag.writer import BagWriter
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64

BAG_NAME = 'replay_input'
NS = 1_000_000_000


def write_bag(directory):
    """A small bag for the replay service: a setpoint and /clock over 60 s of log time, so
    that the replay is still running when the test reads its parameters."""
    with BagWriter(directory) as bag:
        bag.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
        bag.add_topic('/hsv/cmd/altitude', 'std_msgs/msg/Float64')
        for seconds in (0, 60):
            clock = Clock()
            clock.clock.sec = seconds
            bag.write('/clock', encode(clock), seconds * NS)
        bag.write('/hsv/cmd/altitude', encode(Float64(data=33550.0)), 1 * NS)


@pytest.mark.parametrize('service', list(SERVICE_NODES))
def test_service_command_starts_its_node_with_its_parameters(service, ros_env, tmp_path):
    (tmp_path / 'bags').mkdir()
    if service == 'replay':
        write_bag(tmp_path / 'bags' / BAG_NAME)
    spec = load_compose({'HSV_BAG': BAG_NAME})['services'][service]
    if service == 'foxglove':
        # Outside its container: any free port, this machine only (never 8765, never the
        # network); the later -p wins, as it would in the container.
        spec['command'] += ['-p', 'port:=0', '-p', 'address:=127.0.0.1']
    node = SERVICE_NODES[service]
    module = console_scripts()[node][1]
    if importlib.util.find_spec(module) is None:
        pytest.skip(f'{module} (the {node} node) is not in this tree yet')
    expected = expected_parameters(node, spec['command'])
    env = entrypoint_env(ros_env, tmp_path, service=spec)
    process = run_through_entrypoint(spec['command'], env, cwd=tmp_path)
    try:
        actual = get_parameters(node, list(expected), process=process)
        # exec: the entrypoint's process is now the node, with the sourced environment.
        proc = pathlib.Path(f'/proc/{process.pid}')
        cmdline = proc.joinpath('cmdline').read_bytes().split(b'\0')
        environ = proc.joinpath('environ').read_bytes().split(b'\0')
    finally:
        code, _, err = stop(process)
    mismatched = {n: (v, actual[n]) for n, v in expected.items() if v != actual[n]}
    assert not mismatched, f'{node}: (file, node) {mismatched}'
    assert str(VENV_BIN / spec['command'][0]).encode() in cmdline
    assert b'HSV_FAKE_ROS_SETUP=sourced' in environ
    assert f'VIRTUAL_ENV={VENV_BIN.parent}'.encode() in environ
    assert 'XMLPARSER' not in err, f'the Fast DDS profile did not load: {err}'
    assert code in (0, -2, 130), f'{node} did not stop cleanly on SIGINT ({code}): {err}'


def test_entrypoint_refuses_a_missing_setup_script(ros_env, tmp_path):
    env = entrypoint_env(ros_env, tmp_path)
    env['HSV_WORKSPACE_SETUP'] = str(tmp_path / 'install' / 'setup.bash')
    marker = tmp_path / 'ran'
    process = run_through_entrypoint(['touch', str(marker)], env, cwd=tmp_path)
    _, err = process.communicate(timeout=30)
    assert process.returncode == 1
    assert f'setup script {tmp_path}/install/setup.bash not found' in err
    assert not marker.exists()
