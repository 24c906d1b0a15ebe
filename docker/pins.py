"""Print the pins from requirements.txt that a container image installs with pip.

Two selections, one per image flavour (docker/image_setup.sh):

- ``runtime`` (docker/ros.Dockerfile): the ROS image provides ROS 2 itself (rclpy, the
  message packages, rosbag2, colcon), which requirements.txt takes from PyPI wheels for the
  venv; the image adds the run-time Python libraries that the nodes import.
- ``pypi`` (docker/pypi.Dockerfile): ROS 2 and colcon from the same PyPI wheels as the
  venv, and the run-time libraries.

Both are read from requirements.txt at exactly the versions that the venv and CI test, so
that there is one list of versions; the test and lint tools stay out of the images.

Usage: python3 pins.py [--select runtime|pypi] requirements.txt > pins.txt (standard
library only: it runs before anything is installed).
"""

import argparse
import re
import sys

# Distribution names, as PyPI spells them. tests/test_container_image.py checks that they
# cover every third-party module the packages import.
CONTAINER_PACKAGES = (
    'numpy',
    'scipy',
    'mcap',
    'zstandard',
    'foxglove-sdk',
    'PyYAML',
    'matplotlib',
    'dask',
    'distributed',
    'numba',
    'llvmlite',
    'pyarrow',
)
# ROS 2 and the workspace's build tool, from PyPI in the pypi flavour (extras kept).
ROS_WHEELS = ('ros-jazzy-rclpy', 'ros-jazzy-common-interfaces', 'colcon-common-extensions')
SELECTIONS = {'runtime': CONTAINER_PACKAGES, 'pypi': ROS_WHEELS + CONTAINER_PACKAGES}

PIN = re.compile(r'^\s*([A-Za-z0-9][A-Za-z0-9._-]*)(\[[^\]]*\])?\s*==\s*([^\s;#]+)')


def normalize(name):
    """PEP 503 normalized distribution name."""
    return re.sub(r'[-_.]+', '-', name).lower()


def read_pins(text):
    """{normalized name: 'name[extras]==version'} for every exact pin in a requirements text."""
    pins = {}
    for line in text.splitlines():
        match = PIN.match(line)
        if match:
            name, extras, version = match.groups()
            pins[normalize(name)] = f'{name}{extras or ""}=={version}'
    return pins


def container_pins(text, packages=CONTAINER_PACKAGES):
    """The pins of ``packages``; ValueError naming any package that has no exact pin."""
    pins = read_pins(text)
    missing = [name for name in packages if normalize(name) not in pins]
    if missing:
        raise ValueError(f'no exact pin (name==version) in requirements for: {missing}')
    return [pins[normalize(name)] for name in packages]


def main(argv):
    parser = argparse.ArgumentParser(prog='pins.py', description=__doc__.splitlines()[0])
    parser.add_argument('--select', choices=sorted(SELECTIONS), default='runtime')
    parser.add_argument('requirements')
    args = parser.parse_args(argv[1:])
    with open(args.requirements, encoding='utf-8') as stream:
        text = stream.read()
    try:
        print('\n'.join(container_pins(text, SELECTIONS[args.select])))
    except ValueError as exc:
        print(f'pins.py: {exc}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
