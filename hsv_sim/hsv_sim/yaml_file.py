"""Reading the project's YAML files (gains, regions, parameters) with one-line errors."""

import os
import pathlib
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
