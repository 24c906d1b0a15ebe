"""hsv_sim.roots.brentq returns the same double as scipy.optimize.brentq (its reference)."""

import math

import numpy as np
import pytest
from hsv_sim.dynamics import Model
from hsv_sim.roots import RTOL, brentq
from hsv_sim.trim import ALPHA_TRIM_RANGE
from scipy import optimize

FUNCTIONS = [
    ('cubic', lambda x: x**3 - 2.0, 0.0, 2.0),
    ('cubic-reversed', lambda x: x**3 - 2.0, 2.0, 0.0),
    ('steep', lambda x: math.exp(20.0 * x) - 3.0, -1.0, 1.0),
    ('flat', lambda x: (x - 0.3) ** 5, -1.0, 2.0),
    ('cosine', lambda x: math.cos(x) - x, 0.0, 1.0),
    ('sine', lambda x: math.sin(3.0 * x) - 0.2 * x, 0.5, 2.0),
    ('kink', lambda x: abs(x - 0.1) ** 0.5 * (1.0 if x > 0.1 else -1.0), -3.0, 7.0),
    ('step-like', lambda x: math.atan(1e6 * (x - 1e-3)), -1.0, 1.0),
    ('root-at-end', lambda x: x - 1.0, 0.0, 1.0),
    ('root-at-start', lambda x: x - 1.0, 1.0, 4.0),
]
TOLERANCES = [(2e-12, RTOL), (1e-15, RTOL), (1e-3, 1e-3), (1e-8, 1e-6)]


def outcome(solver, f, a, b, **options):
    """The root (or the exception class) and every point ``solver`` evaluated, in order."""
    points = []
    try:
        root = solver(lambda x: points.append(x) or f(x), a, b, **options)
    except (ValueError, RuntimeError) as exc:
        return type(exc), points
    return (root, math.copysign(1.0, root)), points


@pytest.mark.parametrize('tolerances', TOLERANCES, ids=str)
@pytest.mark.parametrize(('name', 'f', 'a', 'b'), FUNCTIONS, ids=[f[0] for f in FUNCTIONS])
def test_same_double_as_scipy(name, f, a, b, tolerances):
    """The same root, bit for bit, after the same points evaluated in the same order (or
    the same failure: (x - 0.3)^5 at xtol 1e-15 does not converge in 100 iterations)."""
    xtol, rtol = tolerances
    ours = outcome(brentq, f, a, b, xtol=xtol, rtol=rtol)
    theirs = outcome(optimize.brentq, f, a, b, xtol=xtol, rtol=rtol)
    assert ours == theirs
    assert len(ours[1]) >= 2


def test_trim_roots_as_scipy_over_the_envelope():
    """The trim's own equation (lift deficit in alpha) over a grid of flight conditions."""
    model = Model()
    data = model.data
    low, high = ALPHA_TRIM_RANGE
    compared = 0
    for speed in np.linspace(2000.0, 4500.0, 6):
        for altitude in np.linspace(20000.0, 40000.0, 5):
            pressure = 0.5 * model.density(altitude) * speed**2
            weight = data.mass * model.gravity(altitude)

            def deficit(alpha, pressure=pressure, weight=weight):
                cl, cd, _ = model.coefficients(alpha, 0.0, 0.0)
                return pressure * data.reference_area * (cl + cd * math.tan(alpha)) - weight

            if deficit(low) * deficit(high) > 0.0:
                continue
            ours = brentq(deficit, low, high, xtol=1e-15, rtol=RTOL)
            assert ours == optimize.brentq(deficit, low, high, xtol=1e-15, rtol=RTOL)
            compared += 1
    assert compared >= 20


def test_errors_as_scipy():
    with pytest.raises(ValueError, match='different signs'):
        brentq(lambda x: x * x + 1.0, -1.0, 1.0)
    with pytest.raises(ValueError, match='xtol'):
        brentq(lambda x: x, -1.0, 1.0, xtol=0.0)
    with pytest.raises(ValueError, match='rtol'):
        brentq(lambda x: x, -1.0, 1.0, rtol=1e-17)
    with pytest.raises(ValueError, match='NaN'):
        brentq(lambda x: math.nan if x > 0.2 else x - 0.5, -1.0, 1.0)
    with pytest.raises(RuntimeError, match='converge'):
        brentq(lambda x: x**3 - 2.0, 0.0, 2.0, maxiter=2)
    with pytest.raises(RuntimeError):
        optimize.brentq(lambda x: x**3 - 2.0, 0.0, 2.0, maxiter=2)
