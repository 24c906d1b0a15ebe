"""Guarded intervals of the uncertainty multipliers (issue 13, item 1) against eigenvalues."""

import math

import numpy as np
import pytest
from gm_tuner.presets import OUTER_REGION
from gm_tuner.region import Region
from gm_tuner.robust import certificate as cert
from gm_tuner.robust.chebyshev import first_zero
from gm_tuner.robust.multipliers import (
    MULTIPLIER_NAMES,
    ClosedLoopFamily,
    MultiplierError,
    check_range,
)
from hsv_bringup.gain_presets import integral_gains
from hsv_controller.gains import PAPER_GAINS
from scipy import optimize

STABILITY = Region(alpha=0.0)
RANGE = (0.05, 4.0)


@pytest.fixture(scope='module')
def families():
    return {
        'paper': ClosedLoopFamily(PAPER_GAINS),
        'tuned-integral': ClosedLoopFamily(integral_gains()),
    }


def spectral_abscissa(family, name, k):
    """max Re of the poles, from the closed loop rebuilt at k (not from the affine form)."""
    return float(np.max(family.eigenvalues({name: k}).real))


def test_exact_end_matches_a_root_of_the_spectral_abscissa(families):
    family = families['paper']
    c = cert.exact_interval(family, 'cm_delta_e_scale', STABILITY, RANGE)
    root = optimize.brentq(
        lambda k: spectral_abscissa(family, 'cm_delta_e_scale', k), 0.3, 0.6, xtol=1e-13
    )
    assert c.lower.value == pytest.approx(root, rel=1e-8)
    # The pole that leaves is the short-period pair, on the imaginary axis at the end.
    assert c.lower.part == 'alpha' and c.lower.checked
    assert abs(c.lower.pole.real) < 1e-8 and c.lower.pole.imag > 1.0
    assert c.lower.damping == pytest.approx(0.0, abs=1e-8)
    assert c.upper.reason == 'unbounded' and math.isinf(c.upper.value)


@pytest.mark.parametrize('gains', ['paper', 'tuned-integral'])
@pytest.mark.parametrize('region', [STABILITY, OUTER_REGION], ids=['stability', 'performance'])
def test_every_exact_interval_agrees_with_a_10000_point_scan(families, gains, region):
    family = families[gains]
    for name in MULTIPLIER_NAMES:
        c = cert.exact_interval(family, name, region, RANGE)
        grid = cert.scan(family, name, region, RANGE, 10_000)
        zeros = cert.zeros_in_range(family, name, region, RANGE)
        assert cert.agrees_with_scan(c, grid, zeros), (name, c.interval, grid.changes)
        assert grid.inside[np.argmin(np.abs(grid.grid - 1.0))]
        for end in (c.lower, c.upper):
            assert end.reason in ('crossing', 'unbounded')
            if end.reason == 'crossing':
                assert end.checked, (name, end)


def test_retrimmed_interval_agrees_with_an_eigenvalue_scan(families):
    family = ClosedLoopFamily(PAPER_GAINS, 'retrimmed')
    for name in ('cm_delta_e_scale', 'pitch_inertia_scale'):
        c = cert.chebyshev_interval(family, name, OUTER_REGION, (0.3, 3.0))
        grid = cert.scan(family, name, OUTER_REGION, (0.3, 3.0), 300)
        assert cert.agrees_with_scan(c, grid), (name, c.interval, grid.changes)
        assert c.lower.reason == c.upper.reason == 'crossing'
        assert c.lower.checked and c.upper.checked


def test_retrimmed_end_where_the_vehicle_has_no_trim(families):
    family = ClosedLoopFamily(PAPER_GAINS, 'retrimmed')
    c = cert.chebyshev_interval(family, 'cl_scale', STABILITY, (0.05, 2.0))
    # Below about CL x0.108 lift cannot carry the weight at alpha <= 20 deg.
    assert c.lower.reason == 'trim'
    assert 0.1 < c.lower.value < 0.12
    family.linear_plant({'cl_scale': c.lower.value})  # still trims


def test_chebyshev_search_finds_close_and_touching_zeros():
    # Two zeros 2e-4 apart: a 100-point grid steps over both without a sign change.
    close = first_zero(lambda x: np.array([(x - 0.5) ** 2 - 1e-8]), 0.0, 1.0)
    assert close.zero == pytest.approx(0.5 - 1e-4, abs=1e-12)
    grid = np.linspace(0.0, 1.0, 100)
    assert np.all((grid - 0.5) ** 2 - 1e-8 > 0.0)
    # Searching downwards from 1 finds the upper one first.
    assert first_zero(lambda x: np.array([(x - 0.5) ** 2 - 1e-8]), 1.0, 0.0).zero == (
        pytest.approx(0.5 + 1e-4, abs=1e-12)
    )
    touch = first_zero(lambda x: np.array([1.0, (x - 0.3) ** 2]), 0.0, 1.0, verify=lambda *_: True)
    assert touch.zero == pytest.approx(0.3, abs=1e-6) and touch.component == 1
    assert first_zero(lambda x: np.array([1.0 + x * x]), -1.0, 1.0).zero is None


def test_nonlinear_runs_beside_a_stability_end_converge_inside_and_diverge_beyond(families):
    end = cert.exact_interval(families['paper'], 'cm_delta_e_scale', STABILITY, RANGE).lower
    # 10 % either side and the scenario's 100 s keep the test short (the report: 5 %, 200 s).
    outcomes = cert.nonlinear_check(
        PAPER_GAINS, 'cm_delta_e_scale', end.value, inward=1.0, offset=0.1, duration=100.0
    )
    assert outcomes['inside']['outcome'] == 'converged'
    assert outcomes['beyond']['outcome'] == 'left the envelope'


@pytest.mark.parametrize(
    ('low', 'high', 'message'),
    [
        (1.5, 0.5, 'empty or inverted'),
        (1.0, 1.0, 'empty or inverted'),
        (1.2, 3.0, 'contain the nominal'),
        (0.0, 2.0, '> 0'),
        (0.5, math.inf, 'finite'),
    ],
)
def test_bad_ranges_are_refused(low, high, message):
    with pytest.raises(MultiplierError, match=message):
        check_range('cl_scale', low, high)


def test_unknown_multiplier_is_refused(families):
    with pytest.raises(MultiplierError, match='unknown multiplier'):
        cert.exact_interval(families['paper'], 'cl', STABILITY, RANGE)


def test_agreement_with_a_scan_needs_both_ends_in_their_brackets():
    """Hand-made certificates against a hand-made scan: both ends must agree."""
    region = Region(alpha=0.0)

    def made(lower, upper):
        return cert.Certificate('cl_scale', 'exact', 'nominal-trim', region, lower, upper,
                                (0.1, 3.0), 'paper')  # fmt: skip

    grid = np.array([0.1, 0.5, 1.0, 2.0, 3.0])
    inside = np.array([False, True, True, True, False])
    grid_scan = cert.Scan(grid, inside, (0.1, 0.5), (2.0, 3.0), ((0.1, 0.5), (2.0, 3.0)))
    good_low, good_high = cert.End(0.3, 'crossing'), cert.End(2.5, 'crossing')
    assert cert.agrees_with_scan(made(good_low, good_high), grid_scan)
    assert cert.agrees_with_scan(made(good_low, good_high), grid_scan, exact_zeros=[0.3, 2.5])
    # An exact zero missing from a change cell is a disagreement.
    assert not cert.agrees_with_scan(made(good_low, good_high), grid_scan, exact_zeros=[0.3])
    # One end outside its bracket, or not a crossing, is a disagreement.
    assert not cert.agrees_with_scan(made(cert.End(0.7, 'crossing'), good_high), grid_scan)
    assert not cert.agrees_with_scan(made(good_low, cert.End(1.5, 'crossing')), grid_scan)
    assert not cert.agrees_with_scan(made(good_low, cert.End(3.0, 'range')), grid_scan)
    # No bracket: agreement means no crossing inside the range.
    open_scan = cert.Scan(grid, np.ones(5, dtype=bool), None, None, ())
    assert cert.agrees_with_scan(made(cert.End(0.1, 'range'), cert.End(3.0, 'range')), open_scan)
    assert cert.agrees_with_scan(
        made(cert.End(0.01, 'crossing'), cert.End(7.0, 'crossing')), open_scan
    )  # crossings beyond the range
    assert not cert.agrees_with_scan(made(good_low, cert.End(3.0, 'range')), open_scan)
