"""package.xml against the code: every import has its run dependency, every dependency a use.

The imports of each ament_python package (its module tree and its launch files) are read
with the ast module, mapped to rosdep keys, and compared with the package's exec_depend /
depend entries. Also: the LICENSE file is the Apache-2.0 text every package.xml declares.
"""

import ast
import pathlib
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
# Import name -> rosdep key, for every third-party module the packages import. ROS packages
# (rclpy, message and interface packages, launch) are keyed by their own name.
ROSDEP_KEYS = {
    'numpy': 'python3-numpy',
    'scipy': 'python3-scipy',
    'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib',
    'mcap': 'python3-mcap',
    'zstandard': 'python3-zstandard',
    'dask': 'python3-dask',
    'distributed': 'python3-distributed',
    'numba': 'python3-numba',
    # Debian packages no pyarrow: rosdep's pip key (requirements.txt pins it).
    'pyarrow': 'python3-pyarrow-pip',
    # No distribution packages the Foxglove SDK: rosdep's pip key (requirements.txt pins it).
    'foxglove': 'python3-foxglove-sdk-pip',
}
ROS_PACKAGES = {
    'rclpy',
    'ament_index_python',
    'launch',
    'launch_ros',
    'builtin_interfaces',
    'rcl_interfaces',
    'rosgraph_msgs',
    'std_msgs',
    'sensor_msgs',
    'diagnostic_msgs',
    'std_srvs',
}
# Run dependencies a package needs without importing them itself, and why.
USED_WITHOUT_IMPORT = {
    # The recorder and replay load message classes by type name (hsv_bag.ros.messages).
    'std_msgs': 'message classes loaded by type name from recorded topics',
    # mcap compresses the bag's chunks with zstd through this module.
    'python3-zstandard': "mcap's zstd chunk compression",
    # dask.distributed (the Monte Carlo engine's cluster) is this distribution's module.
    'python3-distributed': 'dask.distributed, the cluster of the Monte Carlo engine',
}
RUN_DEPENDENCY_TAGS = ('depend', 'exec_depend')


def manifests():
    listed = subprocess.run(
        ['git', 'ls-files', '-z', '*package.xml'],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    paths = [ROOT / name for name in listed.split('\0') if name]
    # ros2_ws/src links the packages: one manifest per real directory.
    return sorted({path.resolve() for path in paths})


def package_name(manifest):
    return ET.parse(manifest).getroot().findtext('name')


def run_dependencies(manifest):
    root = ET.parse(manifest).getroot()
    return {element.text.strip() for tag in RUN_DEPENDENCY_TAGS for element in root.iter(tag)}


def package_sources(manifest):
    directory = manifest.parent
    sources = list((directory / package_name(manifest)).rglob('*.py'))
    sources += list((directory / 'launch').glob('*.py'))
    return sorted(sources)


def imported_modules(source):
    """Top-level names of the absolute imports of one file."""
    names = set()
    for node in ast.walk(ast.parse(source.read_text(), filename=str(source))):
        if isinstance(node, ast.Import):
            names.update(alias.name.partition('.')[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.partition('.')[0])
    return names


def required_keys(manifest, project_packages):
    """{rosdep key: files importing it} for the imports of the package, or KeyError text."""
    own = package_name(manifest)
    keys, unknown = {}, {}
    for source in package_sources(manifest):
        for module in imported_modules(source):
            if module in sys.stdlib_module_names or module == own:
                continue
            if module in project_packages or module in ROS_PACKAGES:
                key = module
            elif module in ROSDEP_KEYS:
                key = ROSDEP_KEYS[module]
            else:
                unknown.setdefault(module, []).append(source.name)
                continue
            keys.setdefault(key, []).append(source.relative_to(manifest.parent).as_posix())
    return keys, unknown


MANIFESTS = manifests()
PROJECT_PACKAGES = {package_name(m) for m in MANIFESTS}
IDS = [package_name(m) for m in MANIFESTS]


def test_every_package_is_checked():
    assert {'hsv_sim', 'hsv_controller', 'gm_tuner', 'hsv_bringup'} <= PROJECT_PACKAGES
    assert all(package_sources(m) for m in MANIFESTS)


@pytest.mark.parametrize('manifest', MANIFESTS, ids=IDS)
def test_every_import_has_a_known_rosdep_key(manifest):
    _, unknown = required_keys(manifest, PROJECT_PACKAGES)
    assert unknown == {}, 'add the rosdep key of these imports to ROSDEP_KEYS'


@pytest.mark.parametrize('manifest', MANIFESTS, ids=IDS)
def test_every_import_is_a_declared_run_dependency(manifest):
    keys, _ = required_keys(manifest, PROJECT_PACKAGES)
    declared = run_dependencies(manifest)
    missing = {key: files for key, files in keys.items() if key not in declared}
    assert missing == {}, f'{manifest.relative_to(ROOT)} lacks <exec_depend> for these'


@pytest.mark.parametrize('manifest', MANIFESTS, ids=IDS)
def test_every_declared_run_dependency_is_used(manifest):
    keys, _ = required_keys(manifest, PROJECT_PACKAGES)
    unused = run_dependencies(manifest) - set(keys) - set(USED_WITHOUT_IMPORT)
    assert unused == set(), f'{manifest.relative_to(ROOT)} declares what it does not import'


def test_the_import_reader_sees_every_form(tmp_path):
    source = tmp_path / 'module.py'
    source.write_text(
        'import numpy as np\n'
        'import os.path\n'
        'from sensor_msgs.msg import JointState\n'
        'from . import sibling\n'
        'def later():\n'
        '    import matplotlib.pyplot\n'
    )
    assert imported_modules(source) == {'numpy', 'os', 'sensor_msgs', 'matplotlib'}


@pytest.mark.parametrize('manifest', MANIFESTS, ids=IDS)
def test_package_declares_the_license_of_the_license_file(manifest):
    assert ET.parse(manifest).getroot().findtext('license') == 'Apache-2.0'


def test_license_file_is_the_full_apache_2_text():
    text = (ROOT / 'LICENSE').read_text()
    assert 'Apache License\n                           Version 2.0, January 2004' in text
    assert 'TERMS AND CONDITIONS FOR USE, REPRODUCTION, AND DISTRIBUTION' in text
    # All nine sections of the terms and the appendix.
    for section in range(1, 10):
        assert f'\n   {section}. ' in text or f'\n      {section}. ' in text
    assert 'END OF TERMS AND CONDITIONS' in text
    assert 'APPENDIX: How to apply the Apache License to your work.' in text
