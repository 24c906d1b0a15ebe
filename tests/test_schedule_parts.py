"""The schedule's bookkeeping, on small hand-made grids: cells, nearest designed nodes, the
refinement of failing cells, coverage, and the region families' members, each number
worked out by hand from the definitions in docs/scheduling.md."""

import math

import numpy as np
import pytest
from gm_tuner.guarded_domain import trimmed_runs
from gm_tuner.region import Region
from gm_tuner.region_family import (
    BACKOFF,
    FLOORS,
    BeyondFloorError,
    RegionFamily,
    between,
    family_for,
    halfway,
    loosest,
)
from gm_tuner.scheduling import (
    CheckResult,
    cell_index,
    cell_regions,
    fill_missing,
    refine,
    refined_axis,
)
from hsv_sim.trim_map import classify

from gm_tuner import scheduling

AXIS = np.array([4000.0, 4500.0, 5000.0])


@pytest.mark.parametrize(
    ('value', 'index'),
    [(3000.0, 0), (4000.0, 0), (4499.0, 0), (4500.0, 1), (4999.0, 1), (5000.0, 1), (6000.0, 1)],
)
def test_a_value_lies_in_the_cell_that_starts_at_or_below_it_edges_clamped(value, index):
    assert cell_index(AXIS, value) == index


def test_a_one_node_axis_has_one_cell():
    assert cell_index(np.array([4500.0]), 3000.0) == 0 == cell_index(np.array([4500.0]), 9e3)


def test_every_node_takes_the_nearest_designed_node_first_on_ties():
    ok = np.array([[True, False, False], [False, False, True]])
    nearest = fill_missing(ok)
    assert nearest == {
        (0, 0): (0, 0),
        (0, 1): (0, 0),  # distance 1 to (0, 0), sqrt 2 to (1, 2)
        (0, 2): (1, 2),
        (1, 0): (0, 0),
        (1, 1): (1, 2),  # sqrt 2 to (0, 0), 1 to (1, 2)
        (1, 2): (1, 2),
    }
    tie = fill_missing(np.array([[True, False, True]]))
    assert tie[(0, 1)] == (0, 0)


def test_refined_axis_adds_every_midpoint():
    assert refined_axis([1.0, 2.0, 4.0]).tolist() == [1.0, 1.5, 2.0, 3.0, 4.0]
    assert refined_axis([3.0]).tolist() == [3.0]


def test_fill_beyond_adds_the_ends_and_a_point_every_three_steps_beyond_the_walk():
    grid = np.arange(0.0, 11.0)  # step 1: a point every 3
    assert sorted(scheduling._fill_beyond([5.0], grid)) == [0.0, 2.0, 8.0, 10.0]
    assert sorted(scheduling._fill_beyond([4.0, 6.0], grid)) == [0.0, 10.0]  # within 1.5 of them
    wide = np.arange(0.0, 21.0)
    assert sorted(scheduling._fill_beyond([10.0], wide)) == [0.0, 4.0, 7.0, 13.0, 16.0, 20.0]
    assert scheduling._fill_beyond([3.0], [7.0]) == [7.0]


def check_result(inside, trimmed):
    inside, trimmed = np.array(inside), np.array(trimmed)
    failing = {
        (float(v), float(h)): ['pitch']
        for (i, v) in enumerate([4000.0, 4500.0])
        for (j, h) in enumerate([33000.0, 34000.0])
        if trimmed[i, j] and not inside[i, j]
    }
    return CheckResult(
        np.array([4000.0, 4500.0]),
        np.array([33000.0, 34000.0]),
        trimmed,
        inside,
        np.where(inside, 0.1, -0.1),
        failing,
    )


def test_coverage_counts_the_trimmed_points_inside():
    check = check_result([[True, False], [False, False]], [[True, True], [True, False]])
    assert check.coverage == pytest.approx(1.0 / 3.0)
    assert check.failures() == [(4000.0, 34000.0), (4500.0, 33000.0)]
    document = check.as_dict()
    assert (document['trimmed_points'], document['inside_points']) == (3, 1)
    assert document['failures'][0] == {'V': 4000.0, 'h': 34000.0, 'stages': ['pitch']}
    nothing = check_result([[False, False], [False, False]], [[False, False], [False, False]])
    assert nothing.coverage == 0.0 and nothing.failures() == []


class _Schedule:
    def __init__(self, speeds, altitudes):
        self.speeds, self.altitudes = np.array(speeds), np.array(altitudes)


def test_refine_bisects_failing_cells_with_four_designed_corners_only():
    schedule = _Schedule([4000.0, 5000.0, 6000.0], [30000.0, 34000.0])
    designed = np.ones((3, 2), dtype=bool)
    check = check_result([[False, True], [True, True]], [[True, True], [True, True]])
    # (4000, 33000) fails: its cell is [4000, 5000] x [30000, 34000].
    speeds, altitudes = refine(schedule, check, designed, (100.0, 500.0))
    assert speeds == [4000.0, 4500.0, 5000.0, 6000.0]
    assert altitudes == [30000.0, 32000.0, 34000.0]
    # A cell already at twice the minimum step is not split; one with an undesigned corner
    # is not split either.
    assert refine(schedule, check, designed, (500.0, 2000.0)) == (
        [4000.0, 5000.0, 6000.0],
        [30000.0, 34000.0],
    )
    designed[1, 1] = False
    assert refine(schedule, check, designed, (100.0, 500.0)) == (
        [4000.0, 5000.0, 6000.0],
        [30000.0, 34000.0],
    )


def test_the_cell_regions_are_the_loosest_of_its_corners():
    tight, loose = Region(alpha=-0.5, xi=0.7), Region(alpha=-0.1, xi=0.3, omega=9.0)
    regions = [[(tight, None), (tight, None)], [(loose, None), (tight, tight)]]
    schedule = _Schedule([4000.0, 5000.0], [30000.0, 34000.0])
    pitch, outer = cell_regions(schedule, regions, 4500.0, 32000.0)
    assert outer is None  # a stage held fixed at one corner is held fixed in the cell
    assert (pitch.alpha, pitch.xi, pitch.omega) == (-0.1, 0.3, None)  # tight has no disk
    corner = cell_regions(schedule, [[(tight,), (tight,)], [(loose,), (tight,)]], 4000.0, 3e4)
    assert (corner[0].alpha, corner[0].xi) == (-0.1, 0.3)


def test_loosest_and_between_by_hand():
    a, b = Region(alpha=-0.4, xi=0.6, omega=5.0), Region(alpha=-0.2, xi=0.8, omega=7.0)
    both = loosest([a, b])
    assert (both.alpha, both.xi, both.omega) == (-0.2, 0.6, 7.0)
    half = between(a, b)
    assert (half.alpha, half.xi, half.omega) == pytest.approx((-0.3, 0.7, 7.0))
    assert between(Region(alpha=-0.4), Region(xi=0.5)).alpha is None
    middle = halfway([a, b])  # a new mesh node's seed between its edge's ends
    assert (middle.alpha, middle.xi, middle.omega) == pytest.approx((-0.3, 0.7, 7.0))
    partly = halfway([Region(alpha=-0.4, xi=0.5), Region(alpha=-0.2, omega=3.0)])
    assert (partly.alpha, partly.xi, partly.omega) == (pytest.approx(-0.3), None, None)


def test_a_member_holds_the_settled_poles_with_the_backoff():
    family = RegionFamily(Region(alpha=-0.5, xi=0.7, omega=20.0), FLOORS['pitch'])
    poles = np.array([-0.3 + 0.3j, -0.3 - 0.3j, -2.0])  # damping 1 / sqrt 2 = 0.7071
    member = family.member(poles)
    assert member.alpha == pytest.approx((1 - BACKOFF) * -0.3)
    assert member.xi == 0.7 and member.omega == 20.0
    lightly = np.array([-0.3 + 0.6j, -0.3 - 0.6j])  # damping 1 / sqrt 5
    assert family.member(lightly).xi == pytest.approx((1 - BACKOFF) / math.sqrt(5.0))
    inside = family.member(np.array([-1.0, -2.0]))
    assert (inside.alpha, inside.xi) == (-0.5, 0.7)
    with pytest.raises(BeyondFloorError, match='floor Re s < -0.002'):
        family.member(np.array([0.1, -1.0]))
    with pytest.raises(BeyondFloorError, match='beyond the disk'):
        family.member(np.array([-25.0, -1.0]))


def test_families_exist_for_the_pitch_and_outer_stages_with_a_target():
    target = Region(alpha=-0.5)
    assert family_for('pitch', target) == RegionFamily(target, FLOORS['pitch'])
    assert family_for('outer', target).floor == FLOORS['outer']
    assert family_for('pitch', None) is None and family_for('alpha', target) is None
    assert 'to the floor' in family_for('outer', target).describe()


def test_a_trimmed_run_ends_where_the_trim_does_and_untrimmed_nodes_start_none():
    """V = 4500 m/s: trims up to 40 km, not at 47.5 km (throttle) nor 60 km (lift)."""
    limits = (-math.inf, math.inf)
    altitudes = [30000.0, 33500.0, 40000.0, 47500.0, 60000.0]
    trimmed = [classify(4500.0, h, limits)[0] is not None for h in altitudes]
    assert trimmed == [True, True, True, False, False]
    (run,) = trimmed_runs('h', 4500.0, altitudes, trimmed)
    low, high = run
    assert low == 30000.0 and 40000.0 < high < 47500.0
    # The end is the trim boundary to 1e-6 of the bracket: trimmed there, not just beyond.
    assert classify(4500.0, high, limits)[0] is not None
    assert classify(4500.0, high + 1e-5 * 7500.0, limits)[0] is None
    # Every node trimmed: one run over the whole line, no bisection.
    assert trimmed_runs('h', 4500.0, altitudes[:3], trimmed[:3]) == [(30000.0, 40000.0)]
    assert trimmed_runs('h', 4500.0, altitudes[3:], trimmed[3:]) == []
