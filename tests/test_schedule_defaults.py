"""The schedule's documented defaults (docs/scheduling.md: ``--rounds`` rounds, default 0;
``--mesh-rounds`` 4, ``--mesh-nodes`` 800, ``--mesh-design between``: the shipped schedule's),
read from the library and from the CLI a user runs."""

import inspect

from gm_tuner.scheduling import design_schedule
from hsv_bringup.cli import build_parser

DOCUMENTED = {'rounds': 0, 'mesh_rounds': 4, 'mesh_nodes': 800, 'mesh_design': 'between'}


def test_the_documented_defaults_in_the_library_and_the_cli():
    parameters = inspect.signature(design_schedule).parameters
    parsed = build_parser(['schedule']).parse_args(['schedule'])
    for name, value in DOCUMENTED.items():
        assert parameters[name].default == value, name
        assert getattr(parsed, name) == value, name
