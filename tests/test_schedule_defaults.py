"""The schedule's documented defaults (docs/scheduling.md: ``--rounds`` rounds, default 0, the
shipped schedule's), read from the library and from the CLI a user runs."""

import inspect

from gm_tuner.scheduling import design_schedule
from hsv_bringup.cli import build_parser

DOCUMENTED_ROUNDS = 0


def test_no_refinement_round_by_default_in_the_library_and_the_cli():
    assert inspect.signature(design_schedule).parameters['rounds'].default == DOCUMENTED_ROUNDS
    parser = build_parser(['schedule'])
    assert parser.parse_args(['schedule']).rounds == DOCUMENTED_ROUNDS
