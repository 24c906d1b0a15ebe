"""The two Dockerfiles (docker/ros.Dockerfile, docker/pypi.Dockerfile) and their inputs,
checked as text: the base images, the steps they share (docker/image_setup.sh), the non-root
user, the entrypoint, the build context (.dockerignore), and the pinned libraries
(docker/pins.py) against requirements.txt and the packages' imports. The pypi flavour is also
built and run for real by tests/test_container_run.py (make test-container)."""

import ast
import importlib.metadata
import importlib.util
import re
import subprocess
import sys

import pytest
from conftest import REPO
from container_helpers import (
    DOCKER,
    DOCKERFILES,
    IMAGE_SETUP,
    PACKAGE_DIRS,
    dockerfile_instructions,
)


def load_pins_module():
    spec = importlib.util.spec_from_file_location('docker_pins', DOCKER / 'pins.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


pins = load_pins_module()
REQUIREMENTS = (REPO / 'requirements.txt').read_text()
SHARED_FROM = ('COPY', '. /ws/src')  # from here on, the flavours are the same


def test_base_images():
    assert dockerfile_instructions(DOCKERFILES['ros'])[0] == ('FROM', 'ros:jazzy-ros-base')
    pypi = dockerfile_instructions(DOCKERFILES['pypi'])
    # the base is a build argument, by default an official Python image
    assert pypi[:2] == [('ARG', 'BASE_IMAGE=python:3.12-slim'), ('FROM', '${BASE_IMAGE}')]


@pytest.mark.parametrize('flavour', sorted(DOCKERFILES))
def test_user_and_entrypoint(flavour):
    instructions = dockerfile_instructions(DOCKERFILES[flavour])
    users = [args for keyword, args in instructions if keyword == 'USER']
    assert users and users[-1] not in ('root', '0'), 'the nodes must not run as root'
    assert ('ENTRYPOINT', '["/usr/local/bin/hsv-entrypoint"]') in instructions
    setup = IMAGE_SETUP.read_text()
    assert 'install -m 0755 "$source/docker/entrypoint.sh" /usr/local/bin/hsv-entrypoint' in setup
    assert (DOCKER / 'entrypoint.sh').stat().st_mode & 0o111, 'entrypoint.sh is not executable'
    assert IMAGE_SETUP.stat().st_mode & 0o111, 'image_setup.sh is not executable'


def test_flavours_share_the_workspace_user_and_runtime():
    """After ROS 2 and the venv (flavour-specific), both run the same steps and end alike."""
    tails = []
    for path in DOCKERFILES.values():
        instructions = dockerfile_instructions(path)
        tails.append(instructions[instructions.index(SHARED_FROM) :])
    assert tails[0] == tails[1]
    steps = ' '.join(args for keyword, args in tails[0] if keyword == 'RUN')
    assert 'image_setup.sh workspace' in steps and 'image_setup.sh user' in steps
    for flavour, path in DOCKERFILES.items():
        assert ('RUN', f'/tmp/hsv/image_setup.sh python {flavour} /tmp/hsv/requirements.txt') in (
            dockerfile_instructions(path)
        )


@pytest.mark.parametrize('flavour', sorted(DOCKERFILES))
def test_run_instructions_are_valid_bash(flavour):
    """The Dockerfiles' SHELL is bash; each RUN must at least parse (bash -n), as must the
    scripts they and the container test run."""
    instructions = dockerfile_instructions(DOCKERFILES[flavour])
    assert ('SHELL', '["/bin/bash", "-o", "pipefail", "-c"]') in instructions
    commands = [command for keyword, command in instructions if keyword == 'RUN']
    commands += [(DOCKER / name).read_text() for name in ('image_setup.sh', 'provision.sh')]
    for command in commands:
        result = subprocess.run(
            ['bash', '-n', '-c', command], capture_output=True, text=True, check=False
        )
        assert result.returncode == 0, (command, result.stderr)


def dockerignore_patterns():
    lines = (REPO / '.dockerignore').read_text().splitlines()
    return [line.strip() for line in lines if line.strip() and not line.startswith('#')]


def _pattern_regex(pattern):
    """A .dockerignore pattern (Go filepath.Match, plus ``**``) as a regular expression."""
    out, i = '', 0
    while i < len(pattern):
        if pattern.startswith('**/', i):
            out, i = out + '(.*/)?', i + 3
        elif pattern.startswith('**', i):
            out, i = out + '.*', i + 2
        elif pattern[i] == '*':
            out, i = out + '[^/]*', i + 1
        elif pattern[i] == '?':
            out, i = out + '[^/]', i + 1
        else:
            out, i = out + re.escape(pattern[i]), i + 1
    return re.compile(out + '$')


def in_context(path, patterns):
    """Whether ``path`` is sent to the builder: as Docker decides, the last pattern that
    matches the path or one of its parent directories wins; ``!`` patterns let it in."""
    parts = path.split('/')
    prefixes = ['/'.join(parts[: i + 1]) for i in range(len(parts))]
    included = True
    for pattern in patterns:
        negated = pattern.startswith('!')
        regex = _pattern_regex(pattern.removeprefix('!'))
        if any(regex.match(prefix) for prefix in prefixes):
            included = negated
    return included


def linked_packages():
    """The package directories that ros2_ws/src holds or links to, relative to the root."""
    source = REPO / 'ros2_ws' / 'src'
    return sorted(
        str(entry.resolve().relative_to(REPO)) for entry in source.iterdir() if entry.is_dir()
    )


def test_build_context_holds_what_the_images_use_and_nothing_else():
    patterns = dockerignore_patterns()
    copied = [
        source
        for path in DOCKERFILES.values()
        for keyword, args in dockerfile_instructions(path)
        if keyword == 'COPY'
        for source in args.split()[:-1]
    ]
    assert '.' in copied, 'the images copy the context, which .dockerignore narrows'
    needed = [source for source in copied if source != '.']
    needed += ['docker/entrypoint.sh', 'docker/fastdds_udp.xml', 'ros2_ws/src/hsv_bringup']
    for package in linked_packages():
        needed += [package, f'{package}/setup.py', f'{package}/package.xml']
    for path in needed:
        assert (REPO / path).exists(), path
        assert in_context(path, patterns), f'.dockerignore keeps {path} out of the images'
    for path in (
        '.venv', '.git', 'bags', 'results', 'tests', 'README.md', 'docker/compose.yaml',
        'hsv_sim/hsv_sim.egg-info', 'hsv_sim/hsv_sim/__pycache__', 'ros2_ws/install',
        'hsv_sim/build',
    ):  # fmt: skip
        assert not in_context(path, patterns), f'{path} is in the build context'


def test_a_package_left_out_of_the_context_is_noticed():
    patterns = dockerignore_patterns()
    assert in_context('hsv_sim/setup.py', patterns)
    assert not in_context('hsv_sim/setup.py', [p for p in patterns if p != '!hsv_sim'])
    assert not in_context('new_package/setup.py', patterns)


def test_container_pins_are_the_requirements_pins():
    selected = pins.container_pins(REQUIREMENTS)
    assert [line.split('==')[0] for line in selected] == list(pins.CONTAINER_PACKAGES)
    for line in selected:
        assert line in REQUIREMENTS.splitlines(), line
    result = subprocess.run(
        [sys.executable, str(DOCKER / 'pins.py'), str(REPO / 'requirements.txt')],
        capture_output=True,
        text=True,
        check=True,
    )
    assert result.stdout.split() == selected


def test_pypi_flavour_pins_ros_from_the_same_wheels_as_the_venv():
    """ROS 2 (with its extras), colcon and the run-time libraries; no test or lint tools."""
    selected = pins.container_pins(REQUIREMENTS, pins.SELECTIONS['pypi'])
    assert all(line in REQUIREMENTS.splitlines() for line in selected), selected
    assert 'ros-jazzy-rclpy[fastrtps]==' in selected[0]
    names = {pins.normalize(line.split('==')[0].split('[')[0]) for line in selected}
    assert not names & {'pytest', 'ruff', 'rosbags'}
    result = subprocess.run(
        [sys.executable, str(DOCKER / 'pins.py'), '--select', 'pypi', 'requirements.txt'],
        cwd=REPO, capture_output=True, text=True, check=True,
    )  # fmt: skip
    assert result.stdout.split() == selected


def test_a_package_without_a_pin_is_an_error():
    with pytest.raises(ValueError, match=r"\['scipy'\]"):
        pins.container_pins('numpy==2.0\nscipy>=1\n', packages=('numpy', 'scipy'))


def imported_top_level_modules(directory):
    modules = set()
    for path in directory.rglob('*.py'):
        if 'test' in path.relative_to(directory).parts or path.name == 'setup.py':
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                modules.update(alias.name.split('.')[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                modules.add(node.module.split('.')[0])
    return modules


def test_container_packages_cover_every_third_party_import():
    """Each module the packages import is the standard library's, the project's, ROS 2's
    (provided by the image; ros-* wheels in the venv), or installed from the pins. The launch
    file's launch and launch_ros come with ROS 2 too."""
    distributions = importlib.metadata.packages_distributions()
    container = {pins.normalize(name) for name in pins.CONTAINER_PACKAGES}
    uncovered = {}
    for directory in PACKAGE_DIRS.values():
        for module in imported_top_level_modules(directory):
            if module in sys.stdlib_module_names or module in PACKAGE_DIRS:
                continue
            if module in ('launch', 'launch_ros'):
                continue
            names = {pins.normalize(name) for name in distributions.get(module, [])}
            if any(name.startswith('ros-') for name in names) or names & container:
                continue
            uncovered[module] = sorted(names)
    assert not uncovered, f'imported, but neither ROS 2 nor in CONTAINER_PACKAGES: {uncovered}'
    # mcap compresses with zstandard, numba compiles with llvmlite, without the packages
    # importing them themselves.
    assert 'zstandard' in container and 'llvmlite' in container
