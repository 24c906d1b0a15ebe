"""docker/Dockerfile and its inputs, checked without a Docker engine: the base image, the
non-root user, the entrypoint, what it copies (present, not excluded by .dockerignore), and
the pinned libraries (docker/pins.py) against requirements.txt and the packages' imports."""

import ast
import fnmatch
import importlib.metadata
import importlib.util
import subprocess
import sys

import pytest
from conftest import REPO
from container_helpers import DOCKER, PACKAGE_DIRS, dockerfile_instructions


def load_pins_module():
    spec = importlib.util.spec_from_file_location('docker_pins', DOCKER / 'pins.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


pins = load_pins_module()
REQUIREMENTS = (REPO / 'requirements.txt').read_text()


def test_base_image_user_and_entrypoint():
    instructions = dockerfile_instructions()
    assert instructions[0] == ('FROM', 'ros:jazzy-ros-base')
    users = [args for keyword, args in instructions if keyword == 'USER']
    assert users and users[-1] not in ('root', '0'), 'the nodes must not run as root'
    assert ('ENTRYPOINT', '["/usr/local/bin/hsv-entrypoint"]') in instructions
    assert ('COPY', 'docker/entrypoint.sh /usr/local/bin/hsv-entrypoint') in instructions
    assert (DOCKER / 'entrypoint.sh').stat().st_mode & 0o111, 'entrypoint.sh is not executable'


def test_run_instructions_are_valid_bash():
    """The Dockerfile's SHELL is bash; each RUN must at least parse (bash -n)."""
    instructions = dockerfile_instructions()
    assert ('SHELL', '["/bin/bash", "-o", "pipefail", "-c"]') in instructions
    for keyword, command in instructions:
        if keyword == 'RUN':
            result = subprocess.run(
                ['bash', '-n', '-c', command], capture_output=True, text=True, check=False
            )
            assert result.returncode == 0, (command, result.stderr)


def dockerignore_patterns():
    lines = (REPO / '.dockerignore').read_text().splitlines()
    return [line.strip() for line in lines if line.strip() and not line.startswith('#')]


def ignored(path, patterns):
    """Whether .dockerignore excludes ``path`` or one of its parent directories."""
    parts = path.split('/')
    prefixes = ['/'.join(parts[: i + 1]) for i in range(len(parts))]
    return any(
        fnmatch.fnmatch(prefix, pattern) or fnmatch.fnmatch(prefix, pattern.removeprefix('**/'))
        for prefix in prefixes
        for pattern in patterns
    )


def test_copied_sources_exist_and_are_in_the_build_context():
    patterns = dockerignore_patterns()
    sources = [
        source
        for keyword, args in dockerfile_instructions()
        if keyword == 'COPY'
        for source in args.split()[:-1]
    ]
    assert sources
    for source in sources:
        assert (REPO / source).exists(), source
        assert not ignored(source, patterns), f'.dockerignore excludes {source}'
    # ... and what must stay out of the context is out.
    for path in ('.venv', '.git', 'bags', 'hsv_sim/hsv_sim.egg-info', 'ros2_ws/install'):
        assert ignored(path, patterns), path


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
    # mcap compresses with zstandard without the packages importing it themselves.
    assert 'zstandard' in container
