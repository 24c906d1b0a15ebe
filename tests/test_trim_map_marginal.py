"""The trim map's open-loop instability mask at its edge: a pole in Re(s) > 0 is unstable, a
pole on the imaginary axis (Re(s) = 0 exactly: an integrator, an undamped pair) is not, and a
point without trim is neither, on a map of poles placed by hand."""

import math

import numpy as np
from hsv_sim.trim_map import TRIMMED, TrimMap


def test_only_a_pole_strictly_right_of_the_imaginary_axis_is_unstable():
    stable = [-1.0 + 2.0j, -1.0 - 2.0j, -0.5]
    poles = np.array(
        [
            [[*stable, 0.0, 0.0], [*stable, 3.0j, -3.0j]],  # on the axis: not unstable
            [[*stable, 1e-12, -2.0], [math.nan] * 5],  # just right of it; no trim
        ],
        dtype=complex,
    )
    status = np.array([[TRIMMED, TRIMMED], [TRIMMED, 'lift']])
    shape = status.shape
    grid = TrimMap(
        speeds=np.array([4000.0, 4500.0]),
        altitudes=np.array([30000.0, 33500.0]),
        status=status,
        alpha=np.zeros(shape),
        delta_e=np.zeros(shape),
        beta=np.zeros(shape),
        poles=poles,
        elevator_limits=(-math.inf, math.inf),
    )
    expected = [[bool(np.any(p.real > 0.0)) for p in row] for row in poles]
    assert expected == [[False, False], [True, False]]
    assert grid.unstable().tolist() == expected
