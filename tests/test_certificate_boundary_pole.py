"""The pole a certificate reports at an end: the eigenvalue on the boundary of the region's
part that was crossed, against poles placed by hand on and off each boundary."""

import numpy as np
import pytest
from gm_tuner.region import Region
from gm_tuner.robust.certificate import boundary_pole

XI, OMEGA, ALPHA = 0.1, 8.0, -0.5


def _pole(natural, damping):
    """The upper pole of natural frequency ``natural`` (rad/s) and damping ratio ``damping``."""
    return complex(-damping * natural, natural * np.sqrt(1.0 - damping**2))


def _with_conjugates(*poles):
    return np.array([p for pole in poles for p in (pole, pole.conjugate())])


@pytest.mark.parametrize(
    ('part', 'region', 'on_boundary', 'elsewhere'),
    [
        # A fast pole of damping exactly XI, beside a slow real one and a well damped pair
        # (small |s|: near the cone's vertex, but far from its edge).
        ('xi', Region(xi=XI), _pole(10.0, XI), (_pole(0.2, 1.0), _pole(1.0, 0.7))),
        # A pair on the circle |s| = OMEGA, beside slower and faster poles.
        ('omega', Region(omega=OMEGA), _pole(OMEGA, 0.3), (_pole(2.0, 0.5), _pole(30.0, 0.9))),
        # A pair on Re(s) = ALPHA, beside faster poles further left.
        ('alpha', Region(alpha=ALPHA), complex(ALPHA, 3.0), (_pole(5.0, 0.5), -4.0 + 0j)),
    ],
)
def test_the_reported_pole_is_the_one_on_the_crossed_boundary(part, region, on_boundary, elsewhere):
    eigenvalues = _with_conjugates(*elsewhere, on_boundary)
    pole = boundary_pole(eigenvalues, region, part)
    assert pole == pytest.approx(on_boundary, abs=1e-12)
    # Independently: that pole's damping, radius or real part is the boundary's value.
    value = {'xi': -pole.real / abs(pole), 'omega': abs(pole), 'alpha': pole.real}[part]
    assert value == pytest.approx({'xi': XI, 'omega': OMEGA, 'alpha': ALPHA}[part], abs=1e-12)


def test_the_reported_pole_is_in_the_upper_half_plane():
    lower = _pole(10.0, XI).conjugate()
    pole = boundary_pole(np.array([lower, -3.0 + 0j]), Region(xi=XI), 'xi')
    assert pole == pytest.approx(lower.conjugate(), abs=1e-12) and pole.imag > 0.0
