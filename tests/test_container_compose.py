"""docker/compose.yaml: accepted by `docker compose config` where the compose plugin exists,
and checked for the structure compose requires; every command names an installed executable
and every file it loads exists; HSV_FLAVOUR picks the Dockerfile and the image. (It is run for
real by tests/test_container_run.py, make test-container.)"""

import subprocess

import pytest
from conftest import VENV_BIN
from container_helpers import (
    COMPOSE_FILE,
    CONFIG,
    DOCKERFILES,
    IMAGE_SETUP,
    SERVICE_NODES,
    console_scripts,
    docker_compose_available,
    dockerfile_instructions,
    entrypoint_env,
    get_parameters,
    host_path,
    load_compose,
    params_files,
    run_through_entrypoint,
    stop,
)
from hsv_bringup.ros import config_files
from hsv_controller.schedule import load_schedule

# Keys of a service that this file may use (a subset of the compose specification's).
SERVICE_KEYS = {
    'image', 'build', 'command', 'environment', 'volumes', 'profiles', 'init', 'stop_signal',
    'stop_grace_period', 'stdin_open', 'tty', 'ports', 'deploy', 'depends_on',
}  # fmt: skip
# The services of the montecarlo profile and the executable each runs (not ROS nodes).
MONTE_CARLO_SERVICES = {'dask-scheduler': 'dask', 'dask-worker': 'dask', 'montecarlo': 'hsv'}
DISCOVERY_RANGES = {'SUBNET', 'LOCALHOST', 'OFF', 'SYSTEM_DEFAULT'}


@pytest.fixture(scope='module')
def compose():
    return load_compose()


def test_docker_compose_config_accepts_the_file():
    if not docker_compose_available():
        pytest.skip('the docker compose plugin is not installed: the structure tests stand in')
    result = subprocess.run(
        ['docker', 'compose', '-f', str(COMPOSE_FILE), '--profile', '*', 'config', '--quiet'],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stderr


def test_structure(compose):
    assert set(compose) <= {'name', 'services', 'volumes', 'networks'} | {
        key for key in compose if key.startswith('x-')
    }
    assert set(compose['services']) == {*SERVICE_NODES, 'cli', *MONTE_CARLO_SERVICES}
    for name, service in compose['services'].items():
        assert set(service) <= SERVICE_KEYS, (name, set(service) - SERVICE_KEYS)
        assert service['init'] is True, f'{name}: the stop signal must reach the node'
        assert all(isinstance(arg, str) for arg in service.get('command', [])), name
        assert isinstance(service['environment'], dict), name
        for volume in service.get('volumes', []):
            source, target = volume.split(':')[:2]
            assert source and target.startswith('/'), (name, volume)


@pytest.mark.parametrize('flavour', [None, *sorted(DOCKERFILES)])
def test_flavour_picks_the_dockerfile_and_the_image(flavour):
    compose = load_compose({} if flavour is None else {'HSV_FLAVOUR': flavour})
    flavour = flavour or 'ros'  # the default: the ros2 command line in the containers
    for name, service in compose['services'].items():
        assert service['image'] == f'hsv-sim:jazzy-{flavour}', name
        dockerfile = (
            COMPOSE_FILE.parent / service['build']['context'] / service['build']['dockerfile']
        )
        assert dockerfile.resolve() == DOCKERFILES[flavour], name
        args = service['build']['args']
        assert set(args) == {'HSV_UID', 'HSV_GID', 'BASE_IMAGE'}, name
        assert args['BASE_IMAGE'] == 'python:3.12-slim', name


def test_base_image_of_the_pypi_flavour_is_configurable():
    compose = load_compose({'HSV_FLAVOUR': 'pypi', 'HSV_BASE_IMAGE': 'ubuntu:24.04'})
    assert compose['services']['plant']['build']['args']['BASE_IMAGE'] == 'ubuntu:24.04'


def test_profiles(compose):
    services = compose['services']
    default = {name for name, service in services.items() if not service.get('profiles')}
    assert default == {'plant', 'controller', 'tuner'}
    assert services['recorder']['profiles'] == ['record']
    assert services['replay']['profiles'] == ['replay']
    assert services['cli']['profiles'] == ['tools']
    assert services['foxglove']['profiles'] == ['foxglove']
    for name in MONTE_CARLO_SERVICES:
        assert services[name]['profiles'] == ['montecarlo'], name


def test_commands_name_installed_executables(compose):
    scripts = console_scripts()
    for name, service in compose['services'].items():
        command = service.get('command')
        if command is None:
            continue  # the image's default command (bash)
        if name in MONTE_CARLO_SERVICES:
            assert command[0] == MONTE_CARLO_SERVICES[name], name
            assert (VENV_BIN / command[0]).is_file(), f'{command[0]} is not in the venv'
            continue
        executable = command[0]
        assert executable == SERVICE_NODES[name], name
        assert executable in scripts, f'{name}: {executable} is no console script of a package'
        assert (VENV_BIN / executable).is_file(), f'{executable} is not installed in the venv'
        assert command[1] == '--ros-args', name


def test_nodes_load_the_bringup_parameter_files(compose):
    for name, service in compose['services'].items():
        if name in SERVICE_NODES:
            expected = config_files.params_files(SERVICE_NODES[name])
            assert [host_path(p) for p in params_files(service['command'])] == expected, name


def test_loaded_files_exist_in_the_image(compose):
    setup = IMAGE_SETUP.read_text()
    # /ws/config is the installed share directory of hsv_bringup, linked by image_setup.sh;
    # the Fast DDS profile is installed beside it.
    assert 'ln -s /ws/install/hsv_bringup/share/hsv_bringup/config /ws/config' in setup
    assert 'install -m 0644 "$source/docker/fastdds_udp.xml" /ws/fastdds_udp.xml' in setup
    for name, service in compose['services'].items():
        for path in params_files(service.get('command', [])):
            assert host_path(path).is_file(), f'{name}: {path} has no file in the repository'
        profile = service['environment']['FASTRTPS_DEFAULT_PROFILES_FILE']
        assert profile == '/ws/fastdds_udp.xml' and host_path(profile).is_file(), name


def test_environment_defaults_are_safe(compose):
    for name, service in compose['services'].items():
        environment = service['environment']
        domain = int(environment['ROS_DOMAIN_ID'])
        # 0 is every ROS system's default; Linux allows 0..101 with the default port range.
        assert 0 < domain <= 101, name
        # The containers have separate loopbacks: LOCALHOST would cut them apart.
        assert environment['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET', name
        assert environment['RMW_IMPLEMENTATION'] == 'rmw_fastrtps_cpp', name


def test_environment_is_configurable_from_the_host():
    compose = load_compose({'ROS_DOMAIN_ID': '7', 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'OFF'})
    for service in compose['services'].values():
        assert service['environment']['ROS_DOMAIN_ID'] in (7, '7')
        assert service['environment']['ROS_AUTOMATIC_DISCOVERY_RANGE'] in DISCOVERY_RANGES


def test_bags_volume_is_the_recorders_default_directory(compose):
    # The recorder writes to bags/ under its working directory: the images' last WORKDIR.
    for path in DOCKERFILES.values():
        instructions = dockerfile_instructions(path)
        workdirs = [args for keyword, args in instructions if keyword == 'WORKDIR']
        for name in ('recorder', 'replay', 'cli'):
            volumes = compose['services'][name]['volumes']
            assert [v.split(':')[1] for v in volumes] == [f'{workdirs[-1]}/bags'], name
            assert volumes[0].split(':')[0] == '../bags', name  # bags/ of the repository


def test_plant_time_mode_is_configurable():
    compose = load_compose({'HSV_TIME_MODE': 'lockstep', 'HSV_RTF': '4', 'HSV_MAX_RTF': '15'})
    command = compose['services']['plant']['command']
    assert 'time_mode:=lockstep' in command and 'real_time_factor:=4' in command
    assert 'max_real_time_factor:=15' in command
    assert 'max_real_time_factor:=0.0' in load_compose()['services']['plant']['command']


def test_replay_pace_and_start_are_configurable():
    command = load_compose({'HSV_BAG': 'run1', 'HSV_REPLAY_RATE': '5', 'HSV_REPLAY_WAIT': '1'})[
        'services'
    ]['replay']['command']
    assert {'bag:=bags/run1', 'rate:=5', 'wait_for_subscribers:=1'} <= set(command)
    defaults = load_compose()['services']['replay']['command']
    assert {'rate:=1.0', 'wait_for_subscribers:=0'} <= set(defaults)


def test_foxglove_serves_the_host_only_on_its_loopback(compose):
    service = compose['services']['foxglove']
    # Inside, every interface of the container's network; outside, 127.0.0.1 alone.
    assert 'address:=0.0.0.0' in service['command']
    (port,) = service['ports']
    published = port if isinstance(port, str) else f'{port["host_ip"]}:{port["published"]}'
    assert published.startswith('127.0.0.1:'), port


def test_montecarlo_profile_points_the_client_at_its_scheduler():
    compose = load_compose({'HSV_DASK_WORKERS': '3', 'HSV_MC_SAMPLES': '40', 'HSV_MC_BATCH': '5'})
    services = compose['services']
    scheduler = services['dask-scheduler']['command']
    port = scheduler[scheduler.index('--port') + 1]
    address = f'tcp://dask-scheduler:{port}'
    assert services['dask-worker']['command'][2] == address
    assert services['dask-worker']['deploy']['replicas'] in (3, '3')
    client = services['montecarlo']['command']
    assert client[client.index('--scheduler') + 1] == address
    assert client[client.index('--samples') + 1] == '40'
    assert client[client.index('--batch-size') + 1] == '5'
    assert client[:3] == ['hsv', 'robust', 'montecarlo']
    assert 'ports' not in services['dask-scheduler']  # nothing published on the host


def test_schedule_is_the_controllers_and_none_by_default():
    services = load_compose()['services']
    # None by default: the paper's scenario with its fixed gains.
    assert services['controller']['environment']['HSV_SCHEDULE'] == 'none'
    for name, service in services.items():
        assert name == 'controller' or 'HSV_SCHEDULE' not in service['environment'], name
    chosen = load_compose({'HSV_SCHEDULE': 'default'})['services']['controller']
    assert chosen['environment']['HSV_SCHEDULE'] == 'default'
    assert chosen['environment']['ROS_DOMAIN_ID'] == '42'  # the shared environment kept


def _controller_through_entrypoint(ros_env, tmp_path, schedule):
    spec = load_compose({'HSV_SCHEDULE': schedule})['services']['controller']
    env = entrypoint_env(ros_env, tmp_path, service=spec)
    env['HSV_CONFIG_DIR'] = str(CONFIG)  # /ws/config in the image
    return run_through_entrypoint(spec['command'], env, tmp_path)


@pytest.mark.parametrize('by', ['name', 'file'])
def test_controller_service_flies_the_schedule_of_hsv_schedule(ros_env, tmp_path, by):
    """HSV_SCHEDULE=default (or the file itself): the controller node holds the shipped
    schedule's parameters, read back from the node and compared with the file."""
    shipped = config_files.schedule_file('default')
    process = _controller_through_entrypoint(
        ros_env, tmp_path, 'default' if by == 'name' else str(shipped)
    )
    mesh = ['schedule.mesh_speeds', 'schedule.mesh_altitudes', 'schedule.mesh_triangles']
    names = ['schedule.speeds', 'schedule.altitudes', 'schedule.kp_theta', *mesh]
    try:
        actual = get_parameters('hsv_controller', names, process=process)
    finally:
        stop(process)
    expected = load_schedule(shipped)
    assert list(actual['schedule.speeds']) == expected.speeds.tolist()
    assert list(actual['schedule.altitudes']) == expected.altitudes.tolist()
    # The grid's nodes speed-major (hsv_controller.schedule), then the mesh nodes'.
    nodes = [(i, j) for i in range(expected.speeds.size) for j in range(expected.altitudes.size)]
    flown = [expected.node_gains(i, j)['kp_theta'] for i, j in nodes]
    grid_nodes = len(nodes)
    flown += [expected.node_gains(n)['kp_theta'] for n in range(grid_nodes, expected.node_count)]
    assert list(actual['schedule.kp_theta']) == flown
    assert list(actual['schedule.mesh_speeds']) == expected.mesh_speeds.tolist()
    assert list(actual['schedule.mesh_altitudes']) == expected.mesh_altitudes.tolist()
    assert list(actual['schedule.mesh_triangles']) == expected.mesh_triangles.ravel().tolist()
    assert expected.mesh_speeds.size > 0  # the shipped schedule has triangulated cells


def test_an_unknown_schedule_is_a_one_line_error(ros_env, tmp_path):
    process = _controller_through_entrypoint(ros_env, tmp_path, 'nonesuch')
    try:
        _, err = process.communicate(timeout=60)  # it exits before starting the node
    finally:
        stop(process)
    assert process.returncode == 2
    assert err.strip().splitlines() == [
        f'entrypoint: HSV_SCHEDULE=nonesuch: no schedule file {CONFIG}/schedule_nonesuch.yaml'
    ]
