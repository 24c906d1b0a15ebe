"""The checks of the nodes' input messages, alone (no ROS): actuator commands saturated or
refused, states and trims checked for plausibility, and a model that fails numerically
stopping the plant (issue 11, class 5; the attacks are in test_attack_inputs.py)."""

import math

import numpy as np
import pytest
from hsv_sim.contract import interface
from hsv_sim.plant import Plant
from hsv_sim.ros.input_sources import Tally
from hsv_sim.trim import trim

from hsv_sim import ranges

NAMES = interface.ACTUATOR_NAMES
HALF_TURN = math.pi / 2  # the elevator's travel each way (ranges 'elevator_deflection')


@pytest.mark.parametrize(
    ('command', 'expected', 'clamped'),
    [
        ((0.01, 0.3), [0.01, 0.3], []),
        ((HALF_TURN, 2.0), [HALF_TURN, 2.0], []),  # the limits themselves
        ((3.0, 0.3), [HALF_TURN, 0.3], ['delta_e = 3 clamped to 1.5708']),
        ((-3.0, -1.0), [-HALF_TURN, 0.0], ['delta_e = -3 clamped', 'beta_c = -1 clamped to 0']),
        ((0.0, 19.9), [0.0, 2.0], ['beta_c = 19.9 clamped to 2']),
    ],
)
def test_a_command_beyond_an_actuator_saturates_at_its_limit(command, expected, clamped):
    result, notes = ranges.saturate_command(NAMES, command)
    assert result == expected
    assert len(notes) == len(clamped)
    for note, fragment in zip(notes, clamped, strict=True):
        assert note.startswith(fragment), note


@pytest.mark.parametrize(
    ('command', 'fragment'),
    [
        ((1e5, 0.3), 'delta_e = 100000 is not a command for the range [-1.5708, 1.5708] rad'),
        ((1e200, 0.3), 'delta_e = 1e+200'),
        ((math.nan, 0.3), 'delta_e = nan'),
        ((0.0, math.inf), 'beta_c = inf'),
        ((0.0, -20.5), 'beta_c = -20.5 is not a command for the range [0, 2] (refused beyond 20)'),
    ],
)
def test_an_absurd_command_is_refused_not_clamped(command, fragment):
    with pytest.raises(ValueError, match='is not a command') as error:
        ranges.saturate_command(NAMES, command)
    assert fragment in str(error.value)


def test_the_controllers_limits_are_inside_the_actuators_ranges():
    """So that the plant never clamps a command of our own controller (lockstep stays equal
    to the offline run): its default limits and the ranges its limit parameters allow."""
    from hsv_controller.controller import ActuatorLimits

    limits = ActuatorLimits()
    command = [limits.delta_e[0], limits.beta_c[0]]
    assert ranges.saturate_command(NAMES, command) == (command, [])
    command = [limits.delta_e[1], limits.beta_c[1]]
    assert ranges.saturate_command(NAMES, command) == (command, [])


def _trim_values(point):
    return dict(zip(interface.TRIM_NAMES, [*point.x[:6], *point.u], strict=True))


def test_the_plants_trims_are_plausible_across_the_envelope():
    for speed, altitude in ((4500.0, 33500.0), (3000.0, 25000.0), (6000.0, 40000.0)):
        assert ranges.trim_violation(_trim_values(trim(speed, altitude))) is None


@pytest.mark.parametrize(
    ('name', 'value', 'fragment'),
    [
        ('V', 1e5, 'trim V = 100000 outside [1000, 8000] m/s'),
        ('h', -1.0, 'trim h = -1 outside'),
        ('alpha', math.radians(40.0), 'trim alpha = 40 deg outside [-5, 20] deg'),
        ('beta', 5.0, 'trim beta = 5 outside [0.0, 2.0]'),
        ('q', 0.3, 'not a level trim: q = 0.3, level flight has 0'),
        ('beta_c', 0.9, 'not a level trim: beta_c = 0.9'),
        ('delta_e', 3.0, 'trim delta_e = 3 outside'),
    ],
)
def test_an_implausible_trim_is_refused_with_the_reason(name, value, fragment):
    values = _trim_values(trim(4500.0, 33500.0))
    values[name] = value
    reason = ranges.trim_violation(values)
    assert reason is not None and fragment in reason, reason


def test_a_theta_that_is_not_alpha_is_not_a_level_trim():
    values = _trim_values(trim(4500.0, 33500.0))
    values['theta'] = values['alpha'] + 0.01
    assert 'not a level trim: theta' in ranges.trim_violation(values)


def test_a_state_outside_the_envelope_is_implausible():
    point = trim(4500.0, 33500.0)
    assert ranges.state_violation(point.x) is None
    x = point.x.copy()
    x[3] = 1e6
    assert ranges.state_violation(x) == (
        'implausible state: h = 1e+06 left the envelope [5000, 80000]'
    )


def test_a_model_that_fails_numerically_stops_the_plant_with_the_reason():
    point = trim(4500.0, 33500.0)

    def failing(model, x, u, duration):
        return np.array([math.exp(1e6)])  # OverflowError: math range error

    plant = Plant(point.model, point.x, point.u, 0.01, 0.01, propagator=failing)
    stop = plant.step(list(point.u))
    assert stop.reason == 'numerical failure of the model: OverflowError: math range error'
    assert stop.time == 0.01
    # Nothing moved: the last good state and time stay, and later steps give the same stop.
    assert plant.step_index == 0 and np.array_equal(plant.x, point.x)
    assert plant.step(list(point.u)) is stop


def test_a_tally_reports_the_first_at_once_then_the_count_at_most_every_interval():
    reports = []
    tally = Tally(reports.append, interval=3600.0)
    for index in range(5):
        tally.add(f'bad {index}')
    assert reports == ['bad 0']  # the others within the interval are counted, not told
    assert tally.count == 5
    tally = Tally(reports.append, interval=0.0)
    tally.add('x')
    tally.add('y')
    tally.flush()  # nothing new: no report
    assert reports[1:] == ['x', 'y (2 in all)']


@pytest.mark.parametrize(
    ('quantity', 'value', 'expected'),
    [('samples', 3, 3), ('workers', 4.0, 4), ('seed', 0, 0), ('refinement_rounds', 10.0, 10)],
)
def test_an_integer_range_takes_whole_numbers_as_int(quantity, value, expected):
    checked = ranges.check(quantity, value)
    assert checked == expected and type(checked) is int


@pytest.mark.parametrize(('quantity', 'value'), [('samples', 2.5), ('workers', 1.0001)])
def test_an_integer_range_refuses_fractions(quantity, value):
    with pytest.raises(ValueError, match=f'{quantity} must be a whole number, not {value:g}'):
        ranges.check(quantity, value)


def test_a_real_range_returns_a_float_and_names_the_value():
    checked = ranges.check('multiplier_search', 2)
    assert checked == 2.0 and type(checked) is float
    with pytest.raises(ValueError, match=r'--range must be in \[0.01, 10\], not 11'):
        ranges.check('multiplier_search', 11, '--range')
    with pytest.raises(ValueError, match='samples must be a number, not True'):
        ranges.check('samples', True)
