"""The points where a two-parameter domain's guardian map vanishes on the box's edges: on
the edge, and where the closed loop's eigenvalues (computed directly) cross the region's
boundary along it."""

import numpy as np
import pytest
from gm_tuner.presets import OUTER_REGION
from gm_tuner.robust.domain import two_parameter_domain
from gm_tuner.robust.multipliers import ClosedLoopFamily
from hsv_controller.gains import PAPER_GAINS

NAMES = ('cl_scale', 'cd_scale')
BOX = ((0.5, 1.5), (0.5, 1.5))


@pytest.fixture(scope='module')
def edge_zeros():
    family = ClosedLoopFamily(PAPER_GAINS)
    domain = two_parameter_domain(family, NAMES, OUTER_REGION, BOX, lines=3, rays=4, grid=3)
    return family, domain.box_edge_zeros


def _inside(family, point):
    return bool(OUTER_REGION.contains(family.eigenvalues(dict(zip(NAMES, point, strict=True)))))


def test_each_edge_zero_lies_on_an_edge_where_the_poles_cross_the_region(edge_zeros):
    family, points = edge_zeros
    assert points  # the slow pair's damping crosses the outer region's inside the box
    for point in points:
        point = np.asarray(point)
        (low, high) = np.array(BOX).T
        assert np.all(low - 1e-12 <= point) and np.all(point <= high + 1e-12), point
        on_bound = np.isclose(point, low, atol=1e-12) | np.isclose(point, high, atol=1e-12)
        assert on_bound.any(), point
        # Along the edge (the coordinate not on a bound), the poles leave the region here.
        along = np.flatnonzero(~on_bound) if not on_bound.all() else np.array([0])
        step = np.zeros(2)
        step[along[0]] = 1e-6
        assert _inside(family, point - step) != _inside(family, point + step), point
