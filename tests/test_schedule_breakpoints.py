"""The schedule's breakpoints on a small envelope: the speeds are the walk along V's design
points and the envelope's edges, the altitudes the walk along h's, each inside its own axis's
range (a speed axis holding an altitude would be a node no vehicle flies); and no refinement
round beyond those asked for, even where the check finds the coverage short."""

import math

import pytest
from gm_tuner.presets import preset
from gm_tuner.scheduling import design_schedule
from hsv_sim.trim_map import trim_map

ELEVATOR = (math.radians(-20.0), math.radians(20.0))
# Wide enough that the nodes of the first walks leave part of the check grid uncovered.
SPEEDS, ALTITUDES = [4000.0, 4500.0, 5000.0], [30000.0, 33500.0, 37000.0]


@pytest.fixture(scope='module')
def result():
    grid = trim_map(SPEEDS, ALTITUDES, ELEVATOR)
    return design_schedule(grid, preset('cascade'), (4500.0, 33500.0), rounds=0)


def test_each_axis_holds_its_own_walks_points_inside_its_range(result):
    walk_v, walk_h = result.walks
    assert (walk_v.axis, walk_h.axis) == ('V', 'h')
    speeds, altitudes = list(result.schedule.speeds), list(result.schedule.altitudes)
    assert set(walk_v.points) <= set(speeds) and set(walk_h.points) <= set(altitudes)
    assert SPEEDS[0] <= min(speeds) and max(speeds) <= SPEEDS[-1]
    assert ALTITUDES[0] <= min(altitudes) and max(altitudes) <= ALTITUDES[-1]
    assert speeds == sorted(speeds) and altitudes == sorted(altitudes)


def test_no_round_beyond_those_asked_for_even_with_the_coverage_short(result):
    assert result.rounds == 0
    assert 0.0 < result.check.coverage < 1.0, result.check.coverage
