"""The shipped default schedule (config/schedule_default.yaml, docs/scheduling.md) is what the
code computes: nodes redesigned here give its gains and regions to the last digit."""

import json

import pytest
from cli import assert_one_line_error, run_hsv
from gm_tuner.presets import preset
from gm_tuner.scheduling import achieved_preset, design_point, without_alternatives
from hsv_bringup.cli import common
from hsv_bringup.ros import config_files
from hsv_controller.schedule import load_schedule
from hsv_sim.trim import TrimError, trim

PRESET = without_alternatives(preset('cascade-integral'))
SHIPPED = config_files.schedule_file('default')
REGIONS = json.loads(config_files.config_file('schedule_default_regions.json').read_text())


def _picks(schedule):
    """(i, j) of three trimmed nodes: the design point, the first made in an adapted region
    and the fastest, lowest node."""
    speeds, altitudes = list(schedule.speeds), list(schedule.altitudes)
    picks = [(speeds.index(4500.0), altitudes.index(33500.0))]
    nominal = REGIONS['regions'][picks[0][0]][picks[0][1]]
    adapted = [
        (i, j)
        for i in range(len(speeds))
        for j in range(len(altitudes))
        if REGIONS['regions'][i][j] != nominal
    ]
    picks.append(adapted[0])
    picks.append((len(speeds) - 1, 0))
    return picks


def test_the_shipped_schedule_is_what_the_code_computes():
    schedule = load_schedule(SHIPPED)
    assert REGIONS['speeds'] == schedule.speeds.tolist()
    assert REGIONS['altitudes'] == schedule.altitudes.tolist()
    for i, j in _picks(schedule):
        speed, altitude = float(schedule.speeds[i]), float(schedule.altitudes[j])
        design = design_point(PRESET, speed, altitude)
        assert design.gains is not None, design.reason
        assert design.gains == schedule.node_gains(i, j), (speed, altitude)
        assert [r.as_dict() for r in design.regions] == REGIONS['regions'][i][j]


def test_a_node_without_a_design_is_one_the_code_cannot_design_from_the_open_loop():
    schedule = load_schedule(SHIPPED)
    missing = [
        (float(speed), float(altitude))
        for i, speed in enumerate(schedule.speeds)
        for j, altitude in enumerate(schedule.altitudes)
        if not REGIONS['designed'][i][j]
    ]
    trimless = 0
    for speed, altitude in missing:
        try:
            trim(speed, altitude)
        except TrimError:
            trimless += 1
            continue
        # Trimmed: from the open loop the cascade ends beyond a floor there (a file made
        # without design_point's second start lacks such a node; tests/test_schedule_stalls.py
        # designs one from the nominal design).
        design = design_point(PRESET, speed, altitude, second_start=False)
        assert design.gains is None, (speed, altitude)
        assert 'needs a region looser than the floor' in design.reason
    assert trimless > 0


def test_the_default_schedule_is_used_by_name():
    assert common.schedule_path('default') == str(SHIPPED)
    assert common.schedule_path('my/schedule.yaml') == 'my/schedule.yaml'
    here = achieved_preset(PRESET, REGIONS, 4500.0, 33500.0)
    assert [spec.region for spec in here.stages][2].alpha == pytest.approx(-0.02)
    assert_one_line_error(
        run_hsv('maneuver', '--schedule', 'nonesuch', '--duration', 1), 'nonesuch'
    )
