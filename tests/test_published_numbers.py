"""The code's table of the paper's numbers (hsv_sim.paper_values) against a transcription.

Reports, ``hsv trim`` and the gain presets print the paper's column from hsv_sim.paper_values;
a typo there would pass every test that reads its expected value from the same table.
"""

import math

import published
import pytest
from hsv_controller.gains import paper_gains
from hsv_controller.loops import PAPER_LAW

from hsv_sim import paper_values


def test_flight_condition():
    assert paper_values.FLIGHT_CONDITION == published.FLIGHT_CONDITION


def test_trim():
    assert math.degrees(paper_values.TRIM['alpha']) == pytest.approx(2.845, rel=1e-12)
    assert math.degrees(paper_values.TRIM['delta_e']) == pytest.approx(-0.564, rel=1e-12)
    assert paper_values.TRIM['beta_c'] == published.TRIM_BETA_C
    assert published.TRIM_DEGREES == {'alpha': 2.845, 'delta_e': -0.564}


def test_roots():
    assert paper_values.OPEN_LOOP_ROOTS == published.OPEN_LOOP_ROOTS
    assert paper_values.SHORT_PERIOD_ROOTS == published.SHORT_PERIOD_ROOTS
    assert paper_values.LONG_TERM_ROOTS == published.LONG_TERM_ROOTS


def test_gains_and_the_paper_preset():
    assert paper_values.GAINS == published.GAINS
    assert paper_gains(PAPER_LAW).as_dict() == published.GAINS  # the paper's law's ten
