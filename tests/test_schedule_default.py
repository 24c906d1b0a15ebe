"""The shipped default schedule (config/schedule_default.yaml, docs/scheduling.md) is what the
code computes: nodes redesigned here give its gains and regions to the last digit."""

import json

import pytest
from cli import assert_one_line_error, run_hsv
from gm_tuner.presets import preset
from gm_tuner.scheduling import (
    NOMINAL_START,
    achieved_preset,
    design_point,
    without_alternatives,
)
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


def test_a_node_without_a_design_is_one_the_code_cannot_design_either():
    schedule = load_schedule(SHIPPED)
    missing = [
        (float(speed), float(altitude))
        for i, speed in enumerate(schedule.speeds)
        for j, altitude in enumerate(schedule.altitudes)
        if not REGIONS['designed'][i][j]
    ]
    trimmed = []
    for speed, altitude in missing:
        try:
            trim(speed, altitude)
        except TrimError:
            continue
        trimmed.append((speed, altitude))
    assert (4000.0, 34500.0) in [(v, round(h)) for v, h in trimmed]
    speed, altitude = next((v, h) for v, h in trimmed if v == 4000.0)
    design = design_point(PRESET, speed, altitude)
    # From the open loop the cascade stalls there beyond the floor; the nominal design's
    # gains, design_point's second start, give it a design (tests/test_schedule_stalls.py).
    assert design.gains is not None and design.start == NOMINAL_START


def test_the_default_schedule_is_used_by_name():
    assert common.schedule_path('default') == str(SHIPPED)
    assert common.schedule_path('my/schedule.yaml') == 'my/schedule.yaml'
    here = achieved_preset(PRESET, REGIONS, 4500.0, 33500.0)
    assert [spec.region for spec in here.stages][2].alpha == pytest.approx(-0.02)
    assert_one_line_error(
        run_hsv('maneuver', '--schedule', 'nonesuch', '--duration', 1), 'nonesuch'
    )
