"""Exact zeros along one gain vs. eigenvalues computed by numpy (docs/tuning.md).

Independent truth here is LAPACK's eigenvalues of A0 + r A1 on a dense grid of r, and the
region's own geometry (Re(s) = alpha, damping = xi, |s| = omega), never the pencils.
"""

import itertools
import math
import time

import numpy as np
import pytest
import scipy.linalg
from gm_tuner.intervals import (
    _guarding_factors,
    _spectra,
    closed_loop_eigenvalues,
    feasible_intervals,
    guarded_interval,
    guarded_interval_with_limits,
    map_zeros,
)
from gm_tuner.pencil import polynomial_roots, polynomial_roots_many
from gm_tuner.region import Region

CASES = 200
SCAN_POINTS = 1201
SCAN_HALF_WIDTH = 3.0


def random_family(rng):
    """(A0, A1): A1 full, rank one, or rank one and nilpotent (as a gain on a derivative)."""
    n = int(rng.integers(2, 7))
    A0 = rng.standard_normal((n, n))
    kind = rng.integers(3)
    if kind == 0:
        A1 = rng.standard_normal((n, n))
    else:
        u, v = rng.standard_normal((2, n))
        if kind == 2:
            v -= (v @ u) / (u @ u) * u  # v . u = 0: A1^2 = 0
        A1 = np.outer(u, v)
    return A0, A1


def stiff_family(rng):
    """Poles spread over five decades (as in the plant: 0.03 to 5 rad/s, and beyond), a
    rank-one A1 of random size (the outer gains are ~1e-3): the case where a slow pole
    beside fast ones must not be mistaken for a zero of the map."""
    n = int(rng.integers(3, 8))
    poles = []
    while len(poles) < n:
        size = 10.0 ** rng.uniform(-3, 2)
        if len(poles) < n - 1 and rng.random() < 0.5:
            angle = rng.uniform(0.55 * np.pi, 0.95 * np.pi)
            poles += [size * np.exp(1j * angle), size * np.exp(-1j * angle)]
        else:
            poles.append(-size + 0j)
    blocks = np.zeros((n, n))
    k = 0
    for pole in poles:
        if pole.imag < 0:
            continue
        if pole.imag == 0:
            blocks[k, k] = pole.real
            k += 1
        else:
            blocks[k : k + 2, k : k + 2] = [[pole.real, pole.imag], [-pole.imag, pole.real]]
            k += 2
    similarity = rng.standard_normal((n, n)) + 3.0 * np.eye(n)
    A0 = similarity @ blocks @ np.linalg.inv(similarity)
    gain_size = 10.0 ** rng.uniform(-4, 1)
    A1 = np.outer(rng.standard_normal(n), rng.standard_normal(n)) * gain_size
    return A0, A1 / np.linalg.norm(A1) * np.linalg.norm(A0) * gain_size


FAMILIES = {'generic': random_family, 'stiff': stiff_family}


def random_region(rng):
    while True:
        parts = {}
        if rng.random() < 0.7:
            parts['alpha'] = rng.uniform(-1.0, 1.0)
        if rng.random() < 0.6:
            parts['xi'] = rng.uniform(0.05, 0.95)
        if rng.random() < 0.6:
            parts['omega'] = rng.uniform(0.5, 4.0)
        if parts:
            return Region(**parts)


def scan_eigenvalues(A0, A1, gains):
    return np.linalg.eigvals(A0[None] + gains[:, None, None] * A1[None])


def inside_count(eigenvalues, region, part):
    """Number of eigenvalues inside one part of the region, per grid point (geometry only)."""
    if part == 'alpha':
        inside = eigenvalues.real < region.alpha
    elif part == 'xi':
        inside = -eigenvalues.real > region.xi * np.abs(eigenvalues)
    else:
        inside = np.abs(eigenvalues) < region.omega
    return inside.sum(axis=-1)


def is_boundary_event(eigenvalues, region, part, tol):
    """At a zero of part's map: a pole on that part's boundary curve, or one of the
    configurations where the map's factors also vanish outside the region's closure (two
    real poles with mean alpha or product omega^2; a pole on the cone mirrored into Re > 0)."""
    poles = eigenvalues
    scale = 1.0 + np.abs(poles).max()
    real = poles[np.abs(poles.imag) <= tol * scale].real
    real_pairs = list(itertools.combinations(real, 2))
    if part == 'alpha':
        on = np.abs(poles.real - region.alpha).min() <= tol * scale
        return on or any(abs(x + y - 2 * region.alpha) <= tol * scale for x, y in real_pairs)
    if part == 'xi':
        return np.abs(np.abs(poles.real) - region.xi * np.abs(poles)).min() <= tol * scale
    on = np.abs(np.abs(poles) - region.omega).min() <= tol * scale
    w2 = region.omega**2
    return on or any(abs(x * y - w2) <= tol * scale**2 for x, y in real_pairs)


@pytest.mark.parametrize('family', ['generic', 'stiff'])
def test_every_boundary_crossing_seen_by_a_scan_is_a_computed_zero(family):
    rng = np.random.default_rng(2024)
    unit_gains = np.linspace(-SCAN_HALF_WIDTH, SCAN_HALF_WIDTH, SCAN_POINTS)
    crossings_seen, missed = 0, []
    for case in range(CASES):
        A0, A1 = FAMILIES[family](rng)
        region = random_region(rng)
        gains = unit_gains * np.linalg.norm(A0) / np.linalg.norm(A1)
        eigenvalues = scan_eigenvalues(A0, A1, gains)
        zeros = map_zeros(A0, A1, region)
        for part in region.parts:
            counts = inside_count(eigenvalues, region, part)
            cells = np.nonzero(np.diff(counts))[0]
            exact = np.array([c.gain for c in zeros.crossings if c.part == part])
            for cell in cells:
                crossings_seen += 1
                lo, hi = gains[cell] - 1e-9, gains[cell + 1] + 1e-9
                if not np.any((exact >= lo) & (exact <= hi)):
                    missed.append((case, part, gains[cell]))
    assert crossings_seen > 200  # the cases do exercise crossings
    assert not missed, f'{len(missed)} of {crossings_seen} scan crossings missed: {missed[:5]}'


@pytest.mark.parametrize('family', ['generic', 'stiff'])
def test_every_computed_zero_is_a_boundary_event(family):
    rng = np.random.default_rng(7)
    zeros_checked, wrong = 0, []
    for case in range(CASES):
        A0, A1 = FAMILIES[family](rng)
        region = random_region(rng)
        for crossing in map_zeros(A0, A1, region).crossings:
            if abs(crossing.gain) > 1e6:
                continue
            zeros_checked += 1
            eigenvalues = np.linalg.eigvals(A0 + crossing.gain * A1)
            if not is_boundary_event(eigenvalues, region, crossing.part, 1e-6):
                wrong.append((case, crossing))
    assert zeros_checked > 300
    assert not wrong, wrong[:5]


def region_around(eigenvalues, rng):
    """A random region that strictly contains the given poles."""
    parts = {}
    if rng.random() < 0.8:
        parts['alpha'] = eigenvalues.real.max() + rng.uniform(0.05, 1.0)
    if rng.random() < 0.6 and eigenvalues.real.max() < 0:
        damping = (-eigenvalues.real / np.abs(eigenvalues)).min()
        parts['xi'] = damping * rng.uniform(0.5, 0.95)
    if rng.random() < 0.7 or not parts:
        parts['omega'] = np.abs(eigenvalues).max() + rng.uniform(0.05, 1.0)
    return Region(**parts)


@pytest.mark.parametrize('family', ['generic', 'stiff'])
def test_guarded_interval_agrees_with_a_dense_scan_and_never_misses(family):
    rng = np.random.default_rng(99)
    agree = cases = 0
    for case in range(CASES):
        A0, A1 = FAMILIES[family](rng)
        r0 = rng.uniform(-1.0, 1.0) * np.linalg.norm(A0) / np.linalg.norm(A1)
        region = region_around(np.linalg.eigvals(A0 + r0 * A1), rng)
        (lo, hi), limits = guarded_interval_with_limits(A0, A1, r0, region)
        assert lo < r0 < hi
        # Each finite end is a gain where a pole reaches the region boundary.
        for end in (lo, hi):
            if math.isfinite(end):
                margin = region.margin(np.linalg.eigvals(A0 + end * A1))
                assert abs(margin) <= 1e-7 * (1 + np.abs(A0).max()), (case, end, margin)
        # Scan outward from r0 on a fine grid: the first pole outside the region must not lie
        # before the exact end (the exact interval never contains an outside point), and for
        # a transversal crossing it is the next grid point after the end.
        for direction, end in ((1.0, hi), (-1.0, lo)):
            gain_scale = np.linalg.norm(A0) / np.linalg.norm(A1)
            reach = abs(end - r0) * 1.5 if math.isfinite(end) else 5.0 * gain_scale
            steps = r0 + direction * np.linspace(0.0, reach, 601)[1:]
            margins = region.margin(scan_eigenvalues(A0, A1, steps))
            outside = np.nonzero(margins < 0)[0]
            step = reach / 600
            if math.isfinite(end):
                cases += 1
                assert outside.size, (case, 'scan never leaves but exact end is finite')
                first = steps[outside[0]]
                assert direction * (first - end) >= -1e-9, (case, first, end)
                agree += direction * (first - end) <= step + 1e-9
            else:
                assert not outside.size, (case, 'scan leaves but exact end is infinite')
    assert cases > 150
    assert agree >= 0.97 * cases, f'scan and exact end agree in {agree} of {cases}'


def test_guarded_interval_requires_a_start_inside():
    A0 = np.array([[0.5, 1.0], [0.0, -1.0]])
    A1 = np.array([[-1.0, 0.0], [0.0, 0.0]])
    with pytest.raises(ValueError, match='outside the region'):
        guarded_interval(A0, A1, 0.0, Region(alpha=0.0))
    assert guarded_interval(A0, A1, 1.0, Region(alpha=0.0)) == pytest.approx((0.5, math.inf))


def test_feasible_intervals_match_scan_membership():
    rng = np.random.default_rng(5)
    gains = np.linspace(-SCAN_HALF_WIDTH, SCAN_HALF_WIDTH, 801)
    disagreements = []
    nonempty = 0
    for case in range(CASES // 2):
        A0, A1 = random_family(rng)
        region = random_region(rng)
        intervals = feasible_intervals(A0, A1, region)
        nonempty += bool(intervals)
        margins = region.margin(scan_eigenvalues(A0, A1, gains))
        claimed = np.zeros(gains.shape, dtype=bool)
        near_end = np.abs(margins) < 1e-9
        for lo, hi in intervals:
            claimed |= (gains > lo) & (gains < hi)
            near_end |= (np.abs(gains - lo) < 1e-7) | (np.abs(gains - hi) < 1e-7)
        wrong = (claimed != (margins > 0)) & ~near_end
        if wrong.any():
            disagreements.append((case, gains[wrong][:3], intervals))
    assert nonempty > 10
    assert not disagreements, disagreements[:3]


def test_known_interval_of_a_scalar_family():
    # A(r) = [[-1 + r]]: inside Re(s) < -0.5 for r < 0.5, inside |s| < 2 for -1 < r < 3.
    A0, A1 = np.array([[-1.0]]), np.array([[1.0]])
    [(lo, hi)] = feasible_intervals(A0, A1, Region(alpha=-0.5, omega=2.0))
    assert (lo, hi) == pytest.approx((-1.0, 0.5))
    assert guarded_interval(A0, A1, 0.0, Region(alpha=-0.5)) == pytest.approx((-math.inf, 0.5))
    [(lo, hi)] = feasible_intervals(A0, A1, Region(alpha=-0.5))
    assert lo == -math.inf and hi == pytest.approx(0.5)


def test_gain_that_moves_nothing_gives_the_whole_line_or_nothing():
    A0 = np.diag([-1.0, -2.0])
    zero = np.zeros((2, 2))
    assert feasible_intervals(A0, zero, Region(alpha=0.0)) == [(-math.inf, math.inf)]
    assert feasible_intervals(A0, zero, Region(alpha=-1.5)) == []


def test_a_gain_independent_pole_on_the_boundary_makes_the_map_vanish():
    # The zero pole does not move with r: it sits on the cone's vertex for every gain.
    A0 = np.array([[0.0, 1.0, 0.0], [0.0, -1.0, 1.0], [0.0, -2.0, -1.0]])
    A1 = np.zeros((3, 3))
    A1[2, 1] = 1.0
    zeros = map_zeros(A0, A1, Region(xi=0.2))
    assert zeros.vanishing
    assert feasible_intervals(A0, A1, Region(xi=0.2)) == []
    with pytest.raises(ValueError):
        guarded_interval(A0, A1, 0.0, Region(xi=0.2))


def test_pencil_roots_of_scalar_polynomials():
    rng = np.random.default_rng(3)
    for _ in range(100):
        c0, c1, c2 = rng.standard_normal(3)
        roots = polynomial_roots([[[c0]], [[c1]], [[c2]]])
        expected = np.roots([c2, c1, c0])
        expected = np.sort(expected[np.abs(expected.imag) < 1e-9].real)
        np.testing.assert_allclose(roots.real, expected, rtol=1e-9)
        assert len(roots.real) + len(roots.complex) == 2


def test_pencil_counts_infinite_and_indeterminate_roots():
    # det(diag(1 + 2r, 3, 4 - r)): roots -0.5 and 4, one infinite eigenvalue.
    roots = polynomial_roots([np.diag([1.0, 3.0, 4.0]), np.diag([2.0, 0.0, -1.0])])
    np.testing.assert_allclose(roots.real, [-0.5, 4.0])
    assert roots.infinite == 1
    # A common null vector of M0 and M1: det(M0 + r M1) = 0 for every r.
    singular = polynomial_roots([np.diag([1.0, 0.0]), np.diag([1.0, 0.0])])
    assert singular.indeterminate >= 1
    # Round-off in the top coefficient is dropped when declared negligible.
    noisy = polynomial_roots(
        [np.diag([1.0, 2.0]), np.diag([1.0, 1.0]), np.full((2, 2), 1e-20)], [0.0, 0.0, 1e-15]
    )
    np.testing.assert_allclose(noisy.real, [-2.0, -1.0])


def test_size_twelve_zero_set_is_fast():
    rng = np.random.default_rng(12)
    A0 = rng.standard_normal((12, 12))
    A1 = np.outer(rng.standard_normal(12), rng.standard_normal(12))
    region = Region(alpha=-0.1, xi=0.3, omega=3.0)
    started = time.perf_counter()
    zeros = map_zeros(A0, A1, region)
    elapsed = time.perf_counter() - started
    assert zeros.crossings
    assert elapsed < 1.0, f'map zeros for n = 12 took {elapsed:.2f} s'


def test_sign_change_verification_alone_recovers_the_generic_zeros(monkeypatch):
    # With the eigenvalue test disabled every candidate must pass the sign test across the
    # root; generic crossings are simple zeros, so the zero sets must not change.
    rng = np.random.default_rng(31)
    cases = []
    for _ in range(40):
        A0, A1 = random_family(rng)
        region = random_region(rng)
        cases.append((A0, A1, region, [c.gain for c in map_zeros(A0, A1, region).crossings]))
    monkeypatch.setattr('gm_tuner.intervals.VERIFY_TOL', -1.0)
    compared = 0
    for A0, A1, region, expected in cases:
        found = [c.gain for c in map_zeros(A0, A1, region).crossings]
        assert found == pytest.approx(expected, rel=1e-9, abs=1e-12)
        compared += len(expected)
    assert compared > 100


def test_batched_pencil_roots_equal_each_polynomial_alone_and_scipy():
    # The classification of all factors' eigenvalues runs as one pass over their
    # concatenation: each polynomial must get exactly the roots it has alone, and those must
    # be the generalized eigenvalues scipy computes for its companion pencil.
    rng = np.random.default_rng(17)
    polynomials = []
    for _ in range(60):
        m = int(rng.integers(1, 6))
        degree = int(rng.integers(1, 3))
        coefficients = list(rng.standard_normal((degree + 1, m, m)))
        if rng.random() < 0.3:
            coefficients[-1] = np.outer(rng.standard_normal(m), rng.standard_normal(m))
        polynomials.append((coefficients, None))
    polynomials.append(([np.eye(3)], None))  # constant: no roots
    polynomials.append(([np.diag([1.0, 0.0]), np.diag([1.0, 0.0])], None))  # singular
    batched = polynomial_roots_many(polynomials)
    for (coefficients, negligible), roots in zip(polynomials, batched, strict=True):
        alone = polynomial_roots(coefficients, negligible)
        np.testing.assert_array_equal(roots.real, alone.real)
        np.testing.assert_array_equal(roots.complex, alone.complex)
        assert (roots.infinite, roots.indeterminate) == (alone.infinite, alone.indeterminate)
        if len(coefficients) == 1 or alone.indeterminate:
            continue
        m = len(coefficients[0])
        if len(coefficients) == 2:
            pencil = (coefficients[0], -coefficients[1])
        else:
            zero, one = np.zeros((m, m)), np.eye(m)
            pencil = (
                np.block([[zero, one], [-coefficients[0], -coefficients[1]]]),
                np.block([[one, zero], [zero, coefficients[2]]]),
            )
        expected = scipy.linalg.eigvals(*pencil)
        expected = expected[np.isfinite(expected) & (np.abs(expected) < 1e8)]
        found = np.concatenate([roots.real, roots.complex])
        assert len(found) == len(expected)
        for root in found:
            assert np.abs(expected - root).min() <= 1e-6 * (1.0 + abs(root))


def test_stacked_spectral_check_equals_the_check_of_each_eigenvalue_set():
    rng = np.random.default_rng(18)
    region = Region(alpha=-0.3, xi=0.4, omega=2.0)
    for n in range(1, 7):
        stack = rng.standard_normal((9, n)) + 1j * rng.standard_normal((9, n))
        stack[:3] = stack[:3].real  # real spectra as well
        for factor in region.factors():
            assert factor.stacks
            rows = factor.smallest_spectral_rows(stack)
            np.testing.assert_array_equal(rows, [factor.smallest_spectral(e) for e in stack])


@pytest.mark.parametrize('family', ['generic', 'stiff'])
def test_guarded_interval_is_the_nearest_zero_of_the_whole_zero_set(family):
    # The interval verifies only the candidate roots nearest r0; it must be exactly the
    # interval the whole verified zero set gives (the nearest crossing on each side, with
    # its part), in many random cases, including regions that end where the map has
    # spurious candidate roots between r0 and the true end.
    rng = np.random.default_rng(123)
    compared = 0
    for _ in range(CASES):
        A0, A1 = FAMILIES[family](rng)
        r0 = rng.uniform(-1.0, 1.0) * np.linalg.norm(A0) / np.linalg.norm(A1)
        region = region_around(np.linalg.eigvals(A0 + r0 * A1), rng)
        crossings = map_zeros(A0, A1, region).crossings
        below = [c for c in crossings if c.gain < r0]
        above = [c for c in crossings if c.gain > r0]
        expected = (
            (below[-1].gain if below else -math.inf, above[0].gain if above else math.inf),
            (below[-1].part if below else None, above[0].part if above else None),
        )
        assert guarded_interval_with_limits(A0, A1, r0, region) == expected
        compared += bool(below) + bool(above)
    assert compared > 250


def test_direct_lapack_spectra_are_the_closed_loop_eigenvalues():
    # The verification's eigenvalues come from DGEEV called directly on matrices built in
    # Fortran order, several families in one pass: numpy's eigenvalues of each A0 + r A1.
    rng = np.random.default_rng(19)
    for n in range(1, 8):
        families = [(*rng.standard_normal((2, n, n)), rng.uniform(-3, 3, k)) for k in (1, 3)]
        rows = _spectra(*families)
        expected = np.concatenate(
            [closed_loop_eigenvalues(A0, A1, gains).reshape(-1, n) for A0, A1, gains in families]
        )
        assert rows.shape == expected.shape
        for mine, theirs in zip(rows, expected, strict=True):
            np.testing.assert_allclose(
                np.sort_complex(mine), np.sort_complex(theirs), rtol=1e-12, atol=1e-13
            )


def test_a_guarded_interval_skips_only_factors_that_vanish_outside_the_region():
    # det(A) vanishes at s = 0, outside Re(s) < -0.02; det(A - 5 I) at s = 5, outside the
    # cone and the half plane: neither can end an interval that starts inside (the nearest-zero
    # test above compares the intervals with the whole zero set, all factors included).
    names = [f.name for f in _guarding_factors(Region(alpha=-0.02, xi=0.1, omega=5.0))]
    assert 'det(A)' not in names and 'det(A - (5) I)' not in names
    assert {'det(A - (-0.02) I)', 'det(A - (-5) I)'} <= set(names) and len(names) == 5
    # Without the half plane, s = 0 is the apex of the cone, on its boundary: kept.
    assert 'det(A)' in [f.name for f in _guarding_factors(Region(xi=0.1, omega=5.0))]
