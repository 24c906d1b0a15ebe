"""Reading the project's YAML files (gains, regions, parameters) with one-line errors."""

import os
import pathlib
import sys
from typing import Any

import yaml


def read_yaml(path: str | os.PathLike, what: str, loader: type = yaml.SafeLoader) -> Any:
    """The document in the YAML file ``path``; ValueError naming ``what`` (e.g. 'gains file'),
    the path and the reason when the file is missing, unreadable or not valid YAML.

    loader: the PyYAML loader class (hsv_sim.params_file types numbers as rcl does).
    """
    path = pathlib.Path(path)
    try:
        return yaml.load(path.read_text(), Loader=loader)
    except OSError as exc:
        raise ValueError(f'cannot read {what} {path}: {exc.strerror}') from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' (line {mark.line + 1}, column {mark.column + 1})' if mark else ''
        reason = getattr(exc, 'problem', None) or str(exc).splitlines()[0]
        raise ValueError(f'{what} {path} is not valid YAML: {reason}{where}') from None


def ros_params_files(argv):
    """The paths after each ``--params-file`` of the ROS arguments in ``argv``."""
    paths = []
    in_ros_args = False
    arguments = iter(argv)
    for argument in arguments:
        if argument == '--ros-args':
            in_ros_args = True
        elif argument == '--':
            in_ros_args = False
        elif in_ros_args and argument == '--params-file':
            paths.append(next(arguments, ''))
    return paths


def check_params_files(argv):
    """ValueError naming the first ``--params-file`` of ``argv`` that rcl could not load (missing,
    unreadable, not YAML, not a map of node name -> parameters), with the reason.

    rcl would stop the node with a traceback and no line number; the node's ``main()`` checks
    first, so that the user reads one line.
    """
    for path in ros_params_files(argv):
        document = read_yaml(path, 'parameter file')
        if not isinstance(document, dict) or not all(
            isinstance(body, dict) for body in document.values()
        ):
            raise ValueError(
                f'parameter file {path}: expected a map of node name -> {{ros__parameters: ...}}'
            )


def exit_on_bad_params_file(name, argv=None):
    """Print ``name: error: ...`` and exit with code 2 if a parameter file of ``argv`` (default
    sys.argv) cannot be loaded."""
    try:
        check_params_files(sys.argv if argv is None else argv)
    except ValueError as exc:
        print(f'{name}: error: {exc}', file=sys.stderr, flush=True)
        raise SystemExit(2) from None
