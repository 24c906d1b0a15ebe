"""`colcon build` of ros2_ws, as the image runs it (there with /opt/ros sourced, here with the
venv's colcon), into a temporary build and install base; the installed workspace then serves
the entrypoint exactly as /ws/install does in the container."""

import pathlib
import subprocess

import pytest
from conftest import VENV_BIN
from container_helpers import (
    BRINGUP,
    CONFIG,
    CONTAINER_PATHS,
    ENTRYPOINT,
    PACKAGE_DIRS,
    console_scripts,
    entrypoint_env,
    get_parameters,
    load_compose,
    run_through_entrypoint,
    stop,
)
from hsv_bringup.ros import config_files


@pytest.fixture(scope='module')
def install(tmp_path_factory):
    base = tmp_path_factory.mktemp('colcon')
    result = subprocess.run(
        [
            str(VENV_BIN / 'colcon'),
            '--log-base',
            str(base / 'log'),
            'build',
            '--base-paths',
            str(BRINGUP.parent),
            '--build-base',
            str(base / 'build'),
            '--install-base',
            str(base / 'install'),
        ],  # fmt: skip
        cwd=base,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    return base / 'install'


def test_builds_every_package(install):
    assert sorted(p.name for p in install.iterdir() if p.is_dir()) == sorted(PACKAGE_DIRS)
    for executable, (package, _) in console_scripts().items():
        script = install / package / 'lib' / package / executable
        assert script.is_file(), script
        assert script.read_text().startswith(f'#!{VENV_BIN}/python'), script


def test_share_holds_the_launch_and_parameter_files(install):
    share = install / 'hsv_bringup' / 'share' / 'hsv_bringup'
    launch = share / 'launch' / config_files.LAUNCH_FILE
    assert launch.read_bytes() == (BRINGUP / 'launch' / config_files.LAUNCH_FILE).read_bytes()
    sources = sorted([*CONFIG.glob('*.yaml'), *CONFIG.glob('*.xml'), *CONFIG.glob('*.json')])
    assert sorted(p.name for p in (share / 'config').iterdir()) == [p.name for p in sources]
    for source in sources:
        assert (share / 'config' / source.name).read_bytes() == source.read_bytes()


def run_in_workspace(install, ros_env, tmp_path, *command):
    """``command`` through the entrypoint with the built workspace as /ws/install."""
    env = entrypoint_env(ros_env, tmp_path, workspace_setup=install / 'setup.bash')
    return subprocess.run(
        ['bash', str(ENTRYPOINT), *command],
        env=env,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    ).stdout.split()


def test_entrypoint_puts_the_workspace_executables_on_path(install, ros_env, tmp_path):
    for executable, (package, _) in console_scripts().items():
        found = run_in_workspace(install, ros_env, tmp_path, 'sh', '-c', f'command -v {executable}')
        assert found == [str(install / package / 'lib' / package / executable)]


def test_installed_config_files_resolve_the_installed_share(install, ros_env, tmp_path):
    code = 'from hsv_bringup.ros import config_files as c; print(c.__file__, c.gains_file())'
    module, gains = run_in_workspace(install, ros_env, tmp_path, 'python', '-c', code)
    assert module.startswith(str(install / 'hsv_bringup' / 'lib'))
    assert gains == str(install / 'hsv_bringup/share/hsv_bringup/config/gains_paper.yaml')


def test_plant_service_runs_from_the_workspace_install(install, ros_env, tmp_path):
    """The compose plant command as in the container: the installed executable, found on
    PATH, with the installed parameter file."""
    spec = load_compose()['services']['plant']
    share = install / 'hsv_bringup' / 'share' / 'hsv_bringup'
    paths = {**CONTAINER_PATHS, '/ws/config': share / 'config'}
    env = entrypoint_env(ros_env, tmp_path, workspace_setup=install / 'setup.bash', service=spec)
    process = run_through_entrypoint(spec['command'], env, tmp_path, paths)
    try:
        actual = get_parameters('hsv_plant', ['velocity', 'time_mode'], process=process)
        cmdline = pathlib.Path(f'/proc/{process.pid}/cmdline').read_bytes().split(b'\0')
    finally:
        stop(process)
    assert actual == {'velocity': 4500.0, 'time_mode': 'realtime'}
    assert str(install / 'hsv_sim' / 'lib' / 'hsv_sim' / 'hsv_plant').encode() in cmdline
