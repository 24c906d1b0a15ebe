"""The trim map's grid checks and bookkeeping, against numbers written out by hand.

The envelope is V in [1000, 8000] m/s and h in [5000, 80000] m (docs/ros_interface.md:
`speed`, `altitude`); a grid axis has at most 10 000 points, a grid 40 000 (`grid_points`,
`grid_product`).
"""

import math

import numpy as np
import pytest
from hsv_sim.trim import trim
from hsv_sim.trim_map import TRIMMED, TrimMap, check_grid, classify, grid_axis, trim_map

ELEVATOR = (math.radians(-20.0), math.radians(20.0))


def test_grid_axis_steps_from_low_to_high_and_includes_high_on_the_step():
    assert grid_axis(4000.0, 5000.0, 250.0).tolist() == [4000.0, 4250.0, 4500.0, 4750.0, 5000.0]
    assert grid_axis(4000.0, 4900.0, 250.0).tolist() == [4000.0, 4250.0, 4500.0, 4750.0]
    assert grid_axis(4000.0, 4000.0, 250.0).tolist() == [4000.0]
    # 0.1 steps: (0.3 - 0) / 0.1 is 2.9999999999999996 in doubles; the end is still included.
    assert grid_axis(0.1, 0.4, 0.1).size == 4
    assert grid_axis(1.0, 10_000.0, 1.0).size == 10_000  # grid_points, the most an axis has


@pytest.mark.parametrize(
    ('arguments', 'fragment'),
    [
        ((4000.0, 5000.0, 0.0), 'need step > 0 and high >= low'),
        ((4000.0, 5000.0, -1.0), 'need step > 0 and high >= low'),
        ((5000.0, 4000.0, 100.0), 'need step > 0 and high >= low'),
        ((4000.0, math.inf, 100.0), 'must be finite numbers'),
        ((math.nan, 5000.0, 100.0), 'must be finite numbers'),
        ((4000.0, '5000', 100.0), 'must be finite numbers'),
        ((1.0, 10_001.0, 1.0), 'more than 10000 grid points'),
    ],
)
def test_grid_axis_refuses_bad_ranges(arguments, fragment):
    with pytest.raises(ValueError, match=fragment):
        grid_axis(*arguments, name='speeds')


@pytest.mark.parametrize(
    ('low', 'high', 'fine'),
    [
        (1000.0, 8000.0, True),
        (999.0, 4000.0, False),
        (4000.0, 8001.0, False),
        (900.0, 900.0, False),
    ],
)
def test_grid_axis_ends_lie_in_the_quantitys_range(low, high, fine):
    if fine:
        axis = grid_axis(low, high, 500.0, quantity='speed')
        assert axis[0] == 1000.0 and axis[-1] == 8000.0
    else:
        with pytest.raises(ValueError, match=r'must lie within \[1000, 8000\] m/s'):
            grid_axis(low, high, 500.0, name='speeds', quantity='speed')


def test_check_grid_takes_the_envelope_and_at_most_40000_points():
    speeds, altitudes = check_grid([1000.0, 8000.0], [5000.0, 80000.0])
    assert speeds.dtype == float and altitudes.tolist() == [5000.0, 80000.0]
    fine = np.linspace(1000.0, 8000.0, 200)
    assert check_grid(fine, np.linspace(5000.0, 80000.0, 200))[0].size == 200  # 40 000
    with pytest.raises(ValueError, match=r'200 x 201 = 40200 grid points, more than 40000'):
        check_grid(fine, np.linspace(5000.0, 80000.0, 201))
    with pytest.raises(ValueError, match=r'v x h: 200 x 201'):
        check_grid(fine, np.linspace(5000.0, 80000.0, 201), names=('v', 'h'))


@pytest.mark.parametrize(
    ('speeds', 'altitudes', 'fragment'),
    [
        ([], [33500.0], 'speed grid must be a non-empty list'),
        ([[4500.0]], [33500.0], 'speed grid must be a non-empty list'),
        ([4500.0, math.nan], [33500.0], 'speed grid must hold finite positive values'),
        ([4500.0], [-1.0, 33500.0], r'altitude grid must hold finite positive values \(m\)'),
        ([4500.0], [33500.0, 0.0], 'altitude grid must hold finite positive values'),
        ([4500.0, 4500.0], [33500.0], 'speed grid must be strictly increasing'),
        ([4500.0], [34000.0, 33500.0], 'altitude grid must be strictly increasing'),
        ([500.0, 4500.0], [33500.0], r'speed: the grid 500..4500 must lie within \[1000, 8000\]'),
        ([4500.0], [33500.0, 90000.0], r'must lie within \[5000, 80000\] m'),
    ],
)
def test_check_grid_says_what_is_wrong(speeds, altitudes, fragment):
    with pytest.raises(ValueError, match=fragment):
        check_grid(speeds, altitudes)


def test_classify_keeps_a_trim_inside_the_elevator_limits_only():
    point = trim(4500.0, 33500.0)
    kept, status = classify(4500.0, 33500.0, ELEVATOR)
    assert status == TRIMMED and kept.delta_e == point.delta_e and kept.alpha == point.alpha
    # The limits are inclusive: a trim on them is inside.
    assert classify(4500, 33500, (point.delta_e, point.delta_e + 0.1))[1] == TRIMMED
    assert classify(4500, 33500, (point.delta_e - 0.1, point.delta_e))[1] == TRIMMED
    assert classify(4500, 33500, (point.delta_e - 0.1, point.delta_e - 1e-6)) == (None, 'elevator')


@pytest.mark.parametrize('limits', [(0.1, -0.1), (0.0, 0.0), (-math.inf, 0.1), (-0.1, math.nan)])
def test_trim_map_refuses_elevator_limits_that_are_no_range(limits):
    with pytest.raises(ValueError, match='elevator limits must be finite with low < high'):
        trim_map([4500.0], [33500.0], limits)


def test_the_maps_bookkeeping_counts_and_summarizes_by_hand():
    status = np.array([['trim', 'lift', 'lift'], ['throttle', 'trim', 'elevator']])
    poles = np.full((2, 3, 7), np.nan, dtype=complex)
    poles[0, 0] = [-1.0, -2.0, 0.5, -3.0, -4.0, -5.0, -6.0]  # one right-half-plane pole
    poles[1, 1] = [-1.0] * 7
    nan = np.full((2, 3), np.nan)
    grid = TrimMap(
        np.array([4000.0, 5000.0]), np.array([30000.0, 31000.0, 32000.0]), status,
        nan, nan, nan, poles, ELEVATOR,
    )  # fmt: skip
    assert grid.trimmed.tolist() == [[True, False, False], [False, True, False]]
    assert grid.counts() == {'trim': 2, 'lift': 2, 'throttle': 1, 'elevator': 1}
    assert grid.unstable().tolist() == [[True, False, False], [False, False, False]]
    summary = grid.no_trim_summary()
    assert summary['lift'] == {
        'points': 2,
        'speed_range': [4000.0, 4000.0],
        'altitude_range': [31000.0, 32000.0],
    }
    assert summary['throttle']['altitude_range'] == [30000.0, 30000.0]
    assert summary['elevator']['speed_range'] == [5000.0, 5000.0]
    assert summary['elevator']['altitude_range'] == [32000.0, 32000.0]
    assert summary['throttle']['points'] == summary['elevator']['points'] == 1
    points = grid.as_dict()['points']
    assert [(p['V'], p['h'], p['status']) for p in points][:4] == [
        (4000.0, 30000.0, 'trim'),
        (4000.0, 31000.0, 'lift'),
        (4000.0, 32000.0, 'lift'),
        (5000.0, 30000.0, 'throttle'),
    ]
    assert points[0]['poles'][2] == [0.5, 0.0] and 'poles' not in points[1]


def test_progress_is_said_once_per_speed_row_with_its_trimmed_count():
    lines = []
    grid = trim_map([2500.0, 4500.0], [33500.0, 47500.0], ELEVATOR, progress=lines.append)
    assert lines == ['V = 2500 m/s: 1 trimmed', 'V = 4500 m/s: 1 trimmed']
    assert grid.counts()['trim'] == 2
