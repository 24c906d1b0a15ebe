"""Shared pieces of the container and bringup tests: the repository's container files read as
Docker and compose would read them, the packages' executables, and a parameter probe.

There is no Docker engine here, so a compose service is run as the container would run it:
its command, with the container's paths mapped to the repository's files, through
docker/entrypoint.sh, against the venv install.
"""

import ast
import pathlib
import re
import shutil
import signal
import subprocess
import time

import rclpy
import yaml
from conftest import REPO, VENV_BIN
from rcl_interfaces.srv import GetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import parameter_value_to_python

DOCKER = REPO / 'docker'
# The image flavours (compose.yaml: HSV_FLAVOUR) and their Dockerfiles.
DOCKERFILES = {'ros': DOCKER / 'ros.Dockerfile', 'pypi': DOCKER / 'pypi.Dockerfile'}
IMAGE_SETUP = DOCKER / 'image_setup.sh'
COMPOSE_FILE = DOCKER / 'compose.yaml'
ENTRYPOINT = DOCKER / 'entrypoint.sh'
BRINGUP = REPO / 'ros2_ws' / 'src' / 'hsv_bringup'
CONFIG = BRINGUP / 'config'
PACKAGE_DIRS = {
    'hsv_bag': REPO / 'hsv_bag',
    'hsv_sim': REPO / 'hsv_sim',
    'hsv_controller': REPO / 'hsv_controller',
    'gm_tuner': REPO / 'gm_tuner',
    'hsv_bringup': BRINGUP,
}
# The compose services that run a node, and the node (named like its executable).
SERVICE_NODES = {
    'plant': 'hsv_plant',
    'controller': 'hsv_controller',
    'tuner': 'gm_tuner',
    'recorder': 'hsv_recorder',
    'replay': 'hsv_replay',
    'foxglove': 'hsv_foxglove',
}
# Paths inside the images (docker/image_setup.sh) -> the repository files they hold.
CONTAINER_PATHS = {
    '/ws/config': CONFIG,
    '/ws/fastdds_udp.xml': DOCKER / 'fastdds_udp.xml',
}


# -- packages ------------------------------------------------------------------------------


def console_scripts():
    """{executable: (package, module)} from the console_scripts of the four setup.py files."""
    scripts = {}
    for package, directory in PACKAGE_DIRS.items():
        tree = ast.parse((directory / 'setup.py').read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.keyword) and node.arg == 'entry_points':
                entry_points = ast.literal_eval(node.value)
                for line in entry_points.get('console_scripts', []):
                    name, _, target = line.partition('=')
                    scripts[name.strip()] = (package, target.split(':')[0].strip())
    return scripts


# -- Dockerfile ----------------------------------------------------------------------------


def dockerfile_instructions(path=DOCKERFILES['ros']):
    """[(INSTRUCTION, arguments)] with continuation lines joined and comments dropped."""
    instructions = []
    pending = ''
    for line in path.read_text().splitlines():
        stripped = line.strip()
        if not pending and (not stripped or stripped.startswith('#')):
            continue
        if stripped.endswith('\\'):
            pending += stripped[:-1] + ' '
            continue
        keyword, _, arguments = (pending + stripped).partition(' ')
        instructions.append((keyword.upper(), arguments.strip()))
        pending = ''
    return instructions


# -- compose -------------------------------------------------------------------------------

_VARIABLE = re.compile(
    r'\$(?:\$|\{(?P<name>[A-Za-z_][A-Za-z0-9_]*)(?P<op>:?[-?])?(?P<arg>[^}]*)\})'
)


def interpolate(value, env):
    """Compose's variable interpolation of one string ($$, ${X}, ${X:-d}, ${X-d}, ${X:?e})."""

    def replace(match):
        if match.group(0) == '$$':
            return '$'
        name, op, arg = match.group('name', 'op', 'arg')
        present = name in env and (env[name] != '' or op is None or not op.startswith(':'))
        if present:
            return env[name]
        if op is None:
            return ''
        if op.endswith('?'):
            raise ValueError(f'required variable {name} is missing: {arg}')
        return arg

    return _VARIABLE.sub(replace, value)


def _interpolate_all(node, env):
    if isinstance(node, str):
        return interpolate(node, env)
    if isinstance(node, list):
        return [_interpolate_all(item, env) for item in node]
    if isinstance(node, dict):
        return {key: _interpolate_all(item, env) for key, item in node.items()}
    return node


def docker_compose_available():
    docker = shutil.which('docker')
    if docker is None:
        return False
    result = subprocess.run([docker, 'compose', 'version'], capture_output=True, check=False)
    return result.returncode == 0


def load_compose(env=None):
    """The compose model as PyYAML reads it (merge keys resolved), variables interpolated from
    ``env`` (default: none set, i.e. the file's defaults). `docker compose config` normalizes
    differently (long volume syntax, absolute paths), so the structure tests read the file."""
    env = {} if env is None else dict(env)
    return _interpolate_all(yaml.safe_load(COMPOSE_FILE.read_text()), env)


def host_path(container_path, paths=CONTAINER_PATHS):
    """The file here behind a path inside the image (``paths``: image prefix -> local)."""
    for prefix, local in paths.items():
        if container_path == prefix or container_path.startswith(prefix + '/'):
            return pathlib.Path(str(local) + container_path[len(prefix) :])
    raise KeyError(f'{container_path} is not a path the tests know inside the image')


def params_files(command):
    """The container paths after each --params-file of a node command."""
    return [command[i + 1] for i, arg in enumerate(command) if arg == '--params-file']


def overrides(command):
    """{name: value} of the -p name:=value arguments of a node command (YAML-typed)."""
    return {
        name: yaml.safe_load(value)
        for name, _, value in (
            command[i + 1].partition(':=') for i, arg in enumerate(command) if arg == '-p'
        )
    }


def file_parameters(path):
    """{node name: {parameter: value}} of a ROS 2 parameter file."""
    document = yaml.safe_load(pathlib.Path(path).read_text())
    return {node: body['ros__parameters'] for node, body in document.items()}


def expected_parameters(node, command):
    """The parameters that ``command`` should give ``node``: its files in order, then -p."""
    expected = {}
    for container_path in params_files(command):
        expected.update(file_parameters(host_path(container_path)).get(node, {}))
    expected.update(overrides(command))
    return expected


# -- running a service's command outside Docker ----------------------------------------------


def fake_ros_setup(directory):
    """A stand-in for /opt/ros/jazzy/setup.bash: the venv already has ROS 2 (PyPI wheels)."""
    path = pathlib.Path(directory) / 'fake_ros_setup.bash'
    path.write_text('export HSV_FAKE_ROS_SETUP=sourced\n')
    return path


def entrypoint_env(ros_env, directory, workspace_setup=VENV_BIN / 'activate', service=None):
    """Environment for docker/entrypoint.sh outside Docker: the test's ROS domain, a fake ROS
    setup, the venv as the workspace, and the DDS settings of ``service`` (paths mapped)."""
    env = dict(ros_env)
    env['HSV_ROS_SETUP'] = str(fake_ros_setup(directory))
    env['HSV_WORKSPACE_SETUP'] = str(workspace_setup)
    for name, value in (service or {}).get('environment', {}).items():
        # The test's own domain and LOCALHOST discovery stay: no traffic leaves the machine.
        if name not in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE'):
            env[name] = str(host_path(value)) if value.startswith('/ws/') else str(value)
    return env


def run_through_entrypoint(command, env, cwd, paths=CONTAINER_PATHS):
    """Start ``command`` (a compose command, container paths mapped) via the entrypoint."""
    mapped = [str(host_path(arg, paths)) if arg.startswith('/ws/') else arg for arg in command]
    return subprocess.Popen(
        ['bash', str(ENTRYPOINT), *mapped],
        env=env,
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def stop(process, timeout=15):
    """SIGINT, then SIGKILL after ``timeout``; returns (returncode, stdout, stderr)."""
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
    try:
        out, err = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        process.kill()
        out, err = process.communicate()
    return process.returncode, out, err


# -- parameter probe ---------------------------------------------------------------------------


def get_parameters(node, names, process=None, timeout=30.0):
    """{name: value} of ``node``'s parameters through /<node>/get_parameters (None: not set).

    A probe node in its own context; fails early if ``process`` (the node's) has ended.
    """
    context = rclpy.Context()
    rclpy.init(context=context)
    executor = None
    probe = None
    try:
        probe = rclpy.create_node('test_parameter_probe', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(probe)
        client = probe.create_client(GetParameters, f'/{node}/get_parameters')
        deadline = time.monotonic() + timeout
        while not client.wait_for_service(timeout_sec=0.2):
            if process is not None and process.poll() is not None:
                raise AssertionError(
                    f'{node} ended ({process.returncode}): {process.stderr.read()}'
                )
            if time.monotonic() > deadline:
                raise AssertionError(f'no /{node}/get_parameters within {timeout} s')
        future = client.call_async(GetParameters.Request(names=list(names)))
        executor.spin_until_future_complete(future, timeout_sec=timeout)
        assert future.done(), f'/{node}/get_parameters did not answer'
        values = [parameter_value_to_python(v) for v in future.result().values]
        return dict(zip(names, values, strict=True))
    finally:
        if executor is not None:
            executor.shutdown()
        if probe is not None:
            probe.destroy_node()
        rclpy.try_shutdown(context=context)
