"""The schedule's breakpoints on a small envelope: the speeds are the walk along V's design
points and the envelope's edges, the altitudes the walk along h's, each inside its own axis's
range (a speed axis holding an altitude would be a node no vehicle flies); no refinement
round beyond those asked for, even where the check finds the coverage short; and the check
points whose cell has four designed corners, against the cell found from the nodes."""

import dataclasses
import math

import numpy as np
import pytest
from gm_tuner.presets import preset
from gm_tuner.scheduling import design_schedule
from hsv_sim.trim_map import trim_map

ELEVATOR = (math.radians(-20.0), math.radians(20.0))
# Wide enough that the nodes of the first walks leave part of the check grid uncovered, and
# a check grid fine enough (125 m/s, 875 m) that a refinement round would add nodes.
SPEEDS, ALTITUDES = [4000.0, 4500.0, 5000.0], [30000.0, 33500.0, 37000.0]
CHECK_SPEEDS, CHECK_ALTITUDES = np.linspace(4000.0, 5000.0, 9), np.linspace(30000.0, 37000.0, 9)


@pytest.fixture(scope='module')
def result():
    grid = trim_map(SPEEDS, ALTITUDES, ELEVATOR)
    return design_schedule(
        grid,
        preset('cascade'),
        (4500.0, 33500.0),
        rounds=0,
        mesh_rounds=0,  # the tensor grid's own rounds (local refinement: test_schedule_refinement)
        check_speeds=CHECK_SPEEDS,
        check_altitudes=CHECK_ALTITUDES,
    )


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


def test_a_check_point_counts_as_designed_where_its_cell_has_four_designed_corners(result):
    # One node without gains, by hand: (5000 m/s, 30 km), a corner of one cell only.
    designed = np.ones_like(result.designed)
    designed[2, 0] = False
    cells = dataclasses.replace(result, designed=designed).designed_cells()
    speeds, altitudes = result.schedule.speeds, result.schedule.altitudes
    for a, v in enumerate(result.check.speeds):
        for b, h in enumerate(result.check.altitudes):
            if v in speeds or h in altitudes:
                continue  # on a node line: which cell holds it is a convention
            i = int(np.searchsorted(speeds, v)) - 1  # the nodes either side of v, and of h
            j = int(np.searchsorted(altitudes, h)) - 1
            corners = designed[np.ix_([i, i + 1], [j, j + 1])]
            assert cells[a, b] == corners.all(), (v, h)
    # (4750 m/s, 30.875 km): in the cell of the undesigned corner.
    assert not cells[list(CHECK_SPEEDS).index(4750.0), list(CHECK_ALTITUDES).index(30875.0)]
