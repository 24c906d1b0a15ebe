"""Maneuvers as data (docs/scenarios.md): the shipped files, bad files refused in one line with
nothing flown, and a maneuver file flown offline and through the lockstep nodes with shaping.
"""

import re

import numpy as np
import pytest
from cli import assert_one_line_error, assert_up_flies_as_offline, run_hsv
from hsv_bringup.maneuver import shaping_parameters
from hsv_controller.gains import PAPER_GAINS, save_gains
from hsv_controller.maneuver_files import ManeuverError, load, parse, shipped
from hsv_controller.reference_model import recommended
from hsv_controller.scenarios import SCENARIOS, scenario
from hsv_controller.simulation import simulate
from hsv_sim.trim_map import trim_map

GOOD = """\
description: a short test maneuver
start: {V: 4600.0, h: 34000.0}
duration: 30.0
targets:
  - {time: 2.0, V: 4700.0, V_rate: 5.0}
  - {time: 10.0, h: 34500.0, h_rate: 25.0}
"""


@pytest.mark.parametrize(
    ('text', 'fragment'),
    [
        (GOOD.split('targets:')[0] + 'targets: []\n', 'targets must be a non-empty list'),
        (GOOD.split('targets:')[0] + 'targets: 5\n', 'targets must be a non-empty list'),
        (GOOD.replace('a short test maneuver', '[1, 2]'), 'description must be text'),
        (GOOD.replace('{V: 4600.0, h: 34000.0}', '{V: 4600.0}'), "start: missing key 'h'"),
        (GOOD.replace('V: 4600.0', 'V: -4600.0'), 'start V must be > 0, not -4600'),
        (GOOD.replace('time: 2.0', 'time: -1.0'), 'time must be in [0, duration 30 s), not -1'),
        (
            GOOD.replace('time: 2.0, V: 4700.0, V_rate: 5.0', 'time: 2.0'),
            'commands neither V nor h',
        ),
    ],
)
def test_the_parser_names_the_fault(text, fragment):
    with pytest.raises(ManeuverError, match=re.escape(fragment)):
        parse(text, 'bad', envelope=False)


def test_the_parsed_maneuver_holds_the_file_in_si():
    maneuver = parse(GOOD, 'good', envelope=False)
    assert maneuver.start == (4600.0, 34000.0) and maneuver.duration == 30.0
    assert maneuver.targets == ((2.0, 'V', 4700.0, 5.0), (10.0, 'h', 34500.0, 25.0))
    assert maneuver.description == 'a short test maneuver'


def test_shipped_maneuvers_are_named_scenarios_of_ramps():
    assert {'envelope-transit', 'envelope-corner', 'envelope-tour'} <= set(shipped())
    transit = SCENARIOS['envelope-transit']
    # Two ramps, not staircases: V to 5500 m/s at 5 m/s^2 from 20 s, h to 36.5 km at 20 m/s.
    assert [(s.time, s.loop, s.delta, s.rate) for s in transit.steps] == [
        (20.0, 'V', 1000.0, 5.0),
        (220.0, 'h', 3000.0, 20.0),
    ]
    corner = shipped()['envelope-corner']
    assert corner.start == (4500.0, 33500.0)
    ends = {loop: value for _, loop, value, _ in corner.targets}
    assert ends == {'V': 3000.0, 'h': 39000.0}


@pytest.mark.parametrize('name', ['envelope-transit', 'envelope-corner', 'envelope-tour'])
def test_shipped_maneuvers_stay_in_the_trimmed_envelope(name):
    """Every point of the target path lies in a cell of the trim map whose four corners trim
    (a second reading of the envelope, on the grid of docs/scheduling.md)."""
    maneuver = shipped()[name]
    grid = trim_map(
        np.arange(2500.0, 7001.0, 250.0), np.arange(26000.0, 44001.0, 1000.0), (-0.35, 0.35)
    )
    trimmed = grid.status == 'trim'
    path = maneuver.path()
    for (_, v0, h0), (_, v1, h1) in zip(path, path[1:], strict=False):
        for fraction in np.linspace(0.0, 1.0, 41):
            speed, altitude = v0 + fraction * (v1 - v0), h0 + fraction * (h1 - h0)
            i = min(np.searchsorted(grid.speeds, speed, side='right') - 1, grid.speeds.size - 2)
            j = min(
                np.searchsorted(grid.altitudes, altitude, side='right') - 1,
                grid.altitudes.size - 2,
            )
            assert trimmed[i : i + 2, j : j + 2].all(), (name, speed, altitude)


def test_a_ramp_is_flown_as_a_ramp_of_the_target():
    result = simulate(scenario('envelope-transit').with_duration(130.0))
    # Halfway through the speed ramp (t = 120 s) the target is 5000 m/s, between samples
    # a straight line (no stairs).
    k = 12000
    assert result.target('V')[k] == pytest.approx(5000.0, abs=1e-6)
    steps = np.diff(result.target('V')[2001:12000])
    assert np.allclose(steps, 5.0 * 0.01, rtol=0, atol=1e-9)


BAD = [
    ('not: [yaml', 'not YAML'),
    ('- just\n- a list\n', 'must be a mapping, not list'),
    (GOOD.replace('duration: 30.0\n', ''), "missing key 'duration'"),
    (GOOD.replace('V_rate: 5.0', 'V_rate: -5.0'), 'V_rate (m/s^2) must be > 0, not -5'),
    (GOOD.replace('h_rate: 25.0', 'h_rate: 0'), 'h_rate (m/s) must be > 0, not 0'),
    (GOOD.replace('time: 10.0', 'time: 1.0'), 'target 2 time 1 s is not after the previous 2 s'),
    (GOOD.replace('V: 4700.0', 'V: .nan'), 'target 1 V (m/s) must be finite, not nan'),
    (GOOD.replace('h: 34500.0', 'h: .inf'), 'must be finite, not inf'),
    (GOOD.replace('h: 34500.0', 'h: 60000.0'), 'h 47150 m at t = 536 s, outside the trimmed'),
    (GOOD.replace(', V_rate: 5.0', ''), 'target 1: V without V_rate'),
    (GOOD.replace('time: 2.0', 'time: 2.0, speed: 1'), "unknown key 'speed'"),
    (GOOD.replace('time: 2.0', 'time: true'), 'target 1 time must be a number, not True'),
    (GOOD.replace('time: 10.0', 'time: 40.0'), 'time must be in [0, duration 30 s), not 40'),
]


@pytest.mark.parametrize(('text', 'fragment'), BAD)
def test_a_bad_maneuver_file_is_refused_in_one_line_and_nothing_is_flown(tmp_path, text, fragment):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(ManeuverError) as error:
        load(path)
    assert fragment in str(error.value) and '\n' not in str(error.value)
    out = tmp_path / 'out'
    result = run_hsv('maneuver', '--scenario', path, '--out', out)
    assert result.returncode == 2
    assert_one_line_error(result, fragment)
    assert not out.exists()  # nothing flown, nothing written


def test_every_command_refuses_a_bad_maneuver_file(tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text(GOOD.replace('V_rate: 5.0', 'V_rate: -1.0'))
    for command in (('simulate',), ('up',)):
        result = run_hsv(*command, '--scenario', path)
        assert result.returncode == 2
        assert_one_line_error(result, 'V_rate (m/s^2) must be > 0')


def test_the_target_path_follows_ramps_and_overlapping_commands():
    maneuver = parse(
        'start: {V: 4500, h: 33500}\nduration: 100\ntargets:\n'
        '  - {time: 0, V: 4600, V_rate: 10}\n  - {time: 5, h: 33600, h_rate: 20}\n',
        'overlap',
    )
    # V ramps 0..10 s, h 5..10 s: the path bends at 5 s and ends at 10 s.
    assert maneuver.path()[1:] == [
        (0.0, 4500.0, 33500.0),
        (5.0, 4550.0, 33500.0),
        (10.0, 4600.0, 33600.0),
        (10.0, 4600.0, 33600.0),
    ]


def test_a_maneuver_file_with_shaping_flies_in_lockstep_as_offline(ros_env, tmp_path):
    path = tmp_path / 'short.yaml'
    path.write_text(GOOD)
    plan = scenario(str(path))
    shaping = recommended()
    offline = simulate(plan, PAPER_GAINS, shaping=shaping)
    unshaped = simulate(plan, PAPER_GAINS)
    # The maneuver's own start: the trim at 4600 m/s, 34 km.
    assert offline.x[0, 0] == 4600.0 and offline.x[0, 3] == 34000.0
    gains_file = tmp_path / 'controller.yaml'
    save_gains(gains_file, PAPER_GAINS, shaping_parameters(shaping))
    assert_up_flies_as_offline(path, gains_file, offline, ros_env, tmp_path)
    # Shaping changed the run (so the comparison is not the unshaped run's).
    assert np.max(np.abs(offline.u - unshaped.u)) > 1e-4


def test_unknown_fixed_gains_are_refused_in_one_line(tmp_path):
    out = tmp_path / 'out'
    result = run_hsv('maneuver', '--fixed', 'nope', '--out', out)
    assert result.returncode == 2
    assert_one_line_error(result, 'cannot read gains file nope', 'presets: paper, tuned')
    assert not out.exists()
