"""The bringup package's parameter files and launch file: one source of configuration.

The files live in ``ros2_ws/src/hsv_bringup/{config,launch}``. docker/compose.yaml, the ROS 2
launch file and the project's own launcher (``hsv up``) all load them. Installed by colcon
(the container, a ROS 2 workspace) they are in ``share/hsv_bringup``, found through the ament
index; in the venv's editable install there is no ament index, and they are read from the
source tree. Pure Python: no ROS import beyond ament_index_python, which may be absent.
"""

import pathlib

import yaml

PACKAGE = 'hsv_bringup'
# ros2_ws/src/hsv_bringup when this module runs from the source tree.
SOURCE_SHARE = pathlib.Path(__file__).resolve().parents[2]

# The parameter file of each node, in share/hsv_bringup/config.
NODE_PARAMS = {
    'hsv_plant': 'plant.yaml',
    'hsv_controller': 'controller.yaml',
    'gm_tuner': 'tuner.yaml',
    'hsv_recorder': 'recorder.yaml',
    'hsv_replay': 'replay.yaml',
    'hsv_foxglove': 'foxglove.yaml',
}
# Controller gains presets are the files gains_<preset>.yaml, loaded after controller.yaml.
GAINS_PREFIX = 'gains_'
DEFAULT_GAINS_PRESET = 'paper'
LAUNCH_FILE = 'hsv.launch.py'
# Shipped gain schedules are the files schedule_<name>.yaml (controller parameter files of
# `hsv schedule`, docs/scheduling.md): schedule_default.yaml is the default envelope's.
SCHEDULE_PREFIX = 'schedule_'


def share_directory() -> pathlib.Path:
    """share/hsv_bringup of the installed package, else the package's source directory."""
    try:
        from ament_index_python.packages import get_package_share_directory
    except ImportError:
        pass
    else:
        try:
            return pathlib.Path(get_package_share_directory(PACKAGE))
        except (LookupError, OSError):
            # PackageNotFoundError (a KeyError), or no AMENT_PREFIX_PATH at all (OSError).
            pass
    if (SOURCE_SHARE / 'config').is_dir():
        return SOURCE_SHARE
    raise FileNotFoundError(
        f'{PACKAGE} is neither in the ament index (AMENT_PREFIX_PATH) nor in a source tree'
    )


def config_file(name: str) -> pathlib.Path:
    """Path of config/<name>; FileNotFoundError listing the files that exist."""
    path = share_directory() / 'config' / name
    if not path.is_file():
        available = sorted(p.name for p in path.parent.glob('*.yaml'))
        raise FileNotFoundError(f'no parameter file {name!r} in {path.parent}: {available}')
    return path


def node_params_file(node: str) -> pathlib.Path:
    """The parameter file of ``node`` (a key of NODE_PARAMS)."""
    try:
        return config_file(NODE_PARAMS[node])
    except KeyError:
        raise ValueError(
            f'no parameter file for node {node!r}; nodes: {sorted(NODE_PARAMS)}'
        ) from None


def params_files(node: str, gains_preset: str = DEFAULT_GAINS_PRESET) -> list[pathlib.Path]:
    """The parameter files of ``node`` in load order: its own file, and for the controller
    then the gains preset. Give -p overrides after them: the last value of a name wins."""
    files = [node_params_file(node)]
    if node == 'hsv_controller':
        files.append(gains_file(gains_preset))
    return files


def gains_presets() -> list[str]:
    """Names of the gains presets that have a file (``paper`` for gains_paper.yaml, ...)."""
    config = share_directory() / 'config'
    return sorted(p.stem[len(GAINS_PREFIX) :] for p in config.glob(f'{GAINS_PREFIX}*.yaml'))


def gains_file(preset: str = DEFAULT_GAINS_PRESET) -> pathlib.Path:
    """The parameter file of a gains preset."""
    return config_file(f'{GAINS_PREFIX}{preset}.yaml')


def schedule_names() -> list[str]:
    """Names of the shipped schedules (``default`` for schedule_default.yaml, ...)."""
    config = share_directory() / 'config'
    return sorted(p.stem[len(SCHEDULE_PREFIX) :] for p in config.glob(f'{SCHEDULE_PREFIX}*.yaml'))


def schedule_file(name: str) -> pathlib.Path:
    """The parameter file of a shipped schedule."""
    return config_file(f'{SCHEDULE_PREFIX}{name}.yaml')


def launch_file(name: str = LAUNCH_FILE) -> pathlib.Path:
    """Path of launch/<name>."""
    path = share_directory() / 'launch' / name
    if not path.is_file():
        raise FileNotFoundError(f'no launch file {name!r} in {path.parent}')
    return path


def in_namespace(
    path: str | pathlib.Path, node: str, namespace: str, directory: str | pathlib.Path
) -> pathlib.Path:
    """``path`` for ``node`` started in ``namespace``: a copy in ``directory`` whose section
    for the bare node name (``hsv_plant:``, which ROS 2 applies to ``/hsv_plant`` only) is
    keyed by the node's full name (``/a/hsv_plant:``); other sections (``/**:``) stay. The
    path itself if nothing needs renaming."""
    document = yaml.safe_load(pathlib.Path(path).read_text())
    if not namespace or not isinstance(document, dict):
        return pathlib.Path(path)
    full = f'{namespace}/{node}'
    renamed = {(full if key in (node, f'/{node}') else key): v for key, v in document.items()}
    if renamed == document:
        return pathlib.Path(path)
    directory = pathlib.Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    copy = directory / f'{node}.{len(list(directory.iterdir()))}.{pathlib.Path(path).name}'
    copy.write_text(yaml.safe_dump(renamed, sort_keys=False))
    return copy
