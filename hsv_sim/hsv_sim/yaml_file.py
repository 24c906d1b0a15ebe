"""Reading the project's YAML files (gains, regions, parameters) with one-line errors."""

import pathlib

import yaml


def read_yaml(path, what):
    """The document in the YAML file ``path``; ValueError naming ``what`` (e.g. 'gains file'),
    the path and the reason when the file is missing, unreadable or not valid YAML."""
    path = pathlib.Path(path)
    try:
        return yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ValueError(f'cannot read {what} {path}: {exc.strerror}') from None
    except yaml.YAMLError as exc:
        raise ValueError(f'{what} {path} is not valid YAML: {exc}'.splitlines()[0]) from None
