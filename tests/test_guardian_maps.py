"""Guardian maps and regions (docs/tuning.md): values, zeros on the boundary, validation."""

import itertools
import math

import numpy as np
import pytest
from gm_tuner.deflation import common_null_vector
from gm_tuner.guardian import disk_factors, factor_coefficients, guardian_factors, guardian_map
from gm_tuner.pencil import polynomial_roots
from gm_tuner.region import Region, parse_region


def with_eigenvalues(eigenvalues, seed=0):
    """A real matrix with the given spectrum (conjugate pairs listed as one +imag entry)."""
    rng = np.random.default_rng(seed)
    blocks = []
    for value in eigenvalues:
        value = complex(value)
        if value.imag == 0:
            blocks.append(np.array([[value.real]]))
        else:
            blocks.append(np.array([[value.real, value.imag], [-value.imag, value.real]]))
    n = sum(len(b) for b in blocks)
    D = np.zeros((n, n))
    k = 0
    for block in blocks:
        D[k : k + len(block), k : k + len(block)] = block
        k += len(block)
    S = rng.standard_normal((n, n)) + 3.0 * np.eye(n)
    return S @ D @ np.linalg.inv(S)


def map_from_eigenvalues(eigenvalues, region):
    """The map as the product of its spectral factors, written from docs/tuning.md."""
    pairs = list(itertools.combinations(eigenvalues, 2))
    value = 1.0 + 0j
    if region.alpha is not None:
        a = region.alpha
        value *= np.prod([(x + y) / 2 - a for x, y in pairs]) * np.prod(
            [x - a for x in eigenvalues]
        )
    if region.xi is not None:
        c = 1 - 2 * region.xi**2
        value *= np.prod([(x * x + y * y) / 2 + c * x * y for x, y in pairs])
        value *= np.prod(eigenvalues)
    if region.omega is not None:
        w2 = region.omega**2
        value *= np.prod([x * y - w2 for x, y in pairs])
        value *= np.prod([(x - region.omega) * (x + region.omega) for x in eigenvalues])
    return value.real


REGIONS = [
    Region(alpha=-0.5),
    Region(xi=0.4),
    Region(omega=3.0),
    Region(alpha=-1.0, xi=0.35, omega=10.0),
    Region(alpha=0.01, omega=5.0),
]


@pytest.mark.parametrize('region', REGIONS, ids=lambda r: r.describe())
def test_map_equals_product_over_eigenvalues(region):
    rng = np.random.default_rng(1)
    for _ in range(40):
        A = rng.standard_normal((5, 5))
        expected = map_from_eigenvalues(np.linalg.eigvals(A), region)
        assert guardian_map(A, region) == pytest.approx(expected, rel=1e-7, abs=1e-12)


def smallest_factor_singular_ratio(A, region, part):
    """min over the part's factors of sigma_min / sigma_max of the factor's matrix."""
    ratios = []
    for factor in guardian_factors(region):
        if factor.part != part:
            continue
        matrix = factor.coefficients(A, np.zeros_like(A))[0]
        singular = np.linalg.svd(matrix, compute_uv=False)
        ratios.append(singular[-1] / singular[0])
    return min(ratios)


# (part, region, spectrum with a pole on that part's boundary, a nearby spectrum inside)
ON_BOUNDARY = [
    ('alpha', Region(alpha=-0.5), [-0.5, -2.0, -1 + 1j], [-0.6, -2.0, -1 + 1j]),
    ('alpha', Region(alpha=-0.5), [-0.5 + 2j, -3.0], [-0.6 + 2j, -3.0]),
    ('xi', Region(xi=0.6), [-1.2 + 1.6j, -1.0], [-1.3 + 1.6j, -1.0]),  # damping 0.6 exactly
    ('xi', Region(xi=0.6), [0.0, -1.0, -2.0], [-0.1, -1.0, -2.0]),  # the cone's vertex
    ('omega', Region(omega=3.0), [-3.0, -1 + 1j], [-2.9, -1 + 1j]),
    ('omega', Region(omega=3.0), [3.0 * np.exp(2.5j), -1.0], [2.9 * np.exp(2.5j), -1.0]),
]


@pytest.mark.parametrize(('part', 'region', 'on_boundary', 'inside'), ON_BOUNDARY)
def test_a_factor_is_singular_exactly_on_the_boundary(part, region, on_boundary, inside):
    on = with_eigenvalues(on_boundary)
    assert smallest_factor_singular_ratio(on, region, part) < 1e-12
    near = with_eigenvalues(inside)
    assert region.contains(np.linalg.eigvals(near))
    assert smallest_factor_singular_ratio(near, region, part) > 1e-6
    assert guardian_map(near, region) != 0.0


def test_map_keeps_its_sign_inside_a_connected_region():
    # Along a path that stays inside, the map cannot change sign (it has no zero there).
    region = Region(alpha=-0.2, xi=0.3, omega=4.0)
    start = with_eigenvalues([-1 + 1j, -2.0, -0.5])
    end = with_eigenvalues([-1.5 + 0.5j, -3.0, -0.8])
    values = []
    for t in np.linspace(0, 1, 50):
        A = (1 - t) * start + t * end
        assert region.contains(np.linalg.eigvals(A))
        values.append(guardian_map(A, region))
    assert len({np.sign(v) for v in values}) == 1


def test_region_margins_and_membership():
    region = Region(alpha=-1.0, xi=0.5, omega=10.0)
    poles = np.array([-3 + 1j, -3 - 1j, -2.0])
    margins = region.part_margins(poles)
    assert margins['alpha'] == pytest.approx(1.0)
    assert margins['omega'] == pytest.approx(10.0 - math.hypot(3, 1))
    assert margins['xi'] == pytest.approx(min(3 - 0.5 * math.hypot(3, 1), 2 - 0.5 * 2))
    assert region.contains(poles)
    membership = region.part_membership(np.append(poles, [-0.5, -1.5 + 5j, -11.0]))
    assert membership['alpha'].tolist() == [True, True, True, False, True, True]
    assert membership['xi'].tolist() == [True, True, True, True, False, True]
    assert membership['omega'].tolist() == [True, True, True, True, True, False]
    assert not region.contains(np.append(poles, -0.5))
    assert not region.contains(np.append(poles, -1.5 + 5j))  # damping 0.29
    assert Region().contains([1e9 + 0j]) and Region().describe() == 'whole plane'


@pytest.mark.parametrize(
    ('kwargs', 'message'),
    [
        ({'xi': 0.0}, 'xi'),
        ({'xi': -0.2}, 'xi'),
        ({'xi': 1.5}, 'xi'),
        ({'omega': 0.0}, 'omega'),
        ({'omega': -1.0}, 'omega'),
        ({'alpha': math.nan}, 'alpha'),
        ({'alpha': math.inf}, 'alpha'),
        ({'omega': math.inf}, 'omega'),
        ({'xi': math.nan}, 'xi'),
        ({'alpha': 'fast'}, 'alpha'),
        ({'omega': True}, 'omega'),
    ],
)
def test_invalid_regions_are_rejected(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Region(**kwargs)


def test_valid_edge_values_are_accepted():
    assert Region(xi=1.0).xi == 1.0
    assert Region(alpha=0, omega=1e-3).as_dict() == {'alpha': 0.0, 'omega': 1e-3}


def test_parse_region_text_and_mappings():
    assert parse_region('alpha=-0.02, xi=0.1, omega=5') == Region(alpha=-0.02, xi=0.1, omega=5)
    assert parse_region('omega = 6; xi = 0.4') == Region(xi=0.4, omega=6)
    for bad in ('', 'alpha', 'beta=1', 'alpha=1, alpha=2', 'xi=2', 'omega=abc'):
        with pytest.raises(ValueError, match='stage x'):
            parse_region(bad, where='stage x')
    with pytest.raises(ValueError, match='unknown key'):
        Region.from_mapping({'alpah': 1.0})
    with pytest.raises(ValueError, match='mapping'):
        Region.from_mapping([1, 2])


def test_common_null_vector_is_judged_relative_to_the_scale_of_the_matrices():
    rng = np.random.default_rng(3)
    null = np.array([1.0, -2.0, 0.5, 3.0]) / np.linalg.norm([1.0, -2.0, 0.5, 3.0])
    projector = np.eye(4) - np.outer(null, null)
    for scale in (1e-6, 1.0, 1e6):
        with_null = [scale * rng.standard_normal((4, 4)) @ projector for _ in range(2)]
        found, _ = common_null_vector(with_null)
        assert abs(abs(found @ null) - 1.0) < 1e-9, scale
        without = [scale * rng.standard_normal((4, 4)) for _ in range(2)]
        with pytest.raises(ValueError, match='no gain-independent zero eigenvalue'):
            common_null_vector(without)


def test_complex_pencil_roots_come_back_at_their_scale():
    # det(M0 + r M1) = r^2 + c^2 with M0 = [[0, c], [-c, 0]], M1 = I: roots +-ic, c = 1000
    # (far from 1, so that the pencil's balancing scale differs from 1).
    c = 1000.0
    roots = polynomial_roots([np.array([[0.0, c], [-c, 0.0]]), np.eye(2)])
    assert roots.real.size == 0
    assert sorted(roots.complex, key=lambda r: r.imag) == pytest.approx([-1j * c, 1j * c])
    # Degree 2, 1 x 1: det(M0 + r M1 + r^2 M2) = r^2 + 4e6, roots +-2000i.
    quadratic = polynomial_roots([np.array([[4e6]]), np.zeros((1, 1)), np.eye(1)])
    assert sorted(quadratic.complex, key=lambda r: r.imag) == pytest.approx([-2e3j, 2e3j])


def test_disk_factor_counts_a_pair_near_zero_against_its_own_magnitude():
    product = disk_factors(3.0)[0]  # det(A (.) A - 9 I): zero when l_i l_j = 9
    # The pair (-2, -4): |8 - 9| / (2 * 4 + 9) by hand; three poles: the nearest pair wins.
    assert product.smallest_spectral(np.array([-2.0, -4.0])) == pytest.approx(1 / 17)
    assert product.smallest_spectral(np.array([-2.0, -4.0, -20.0])) == pytest.approx(1 / 17)
    assert product.smallest_spectral(np.array([-1.0, -9.0])) == pytest.approx(0.0, abs=1e-15)


def test_batched_factor_coefficients_are_each_factors_own_and_the_map_along_the_gain():
    # factor_coefficients computes the bialternate products of all factors in one stacked
    # call: each factor must get exactly the numbers it computes alone, and along the gain
    # det(M0 + r M1 + r^2 M2) must be the product of its spectral values over the
    # eigenvalues of A0 + r A1 (LAPACK), written from docs/tuning.md.
    rng = np.random.default_rng(31)
    region = Region(alpha=-0.3, xi=0.4, omega=2.0)
    factors = guardian_factors(region)
    assert any(f.recipe for f in factors) and not all(f.recipe for f in factors)
    for n in range(1, 7):
        A0, A1 = rng.standard_normal((2, n, n))
        batched = factor_coefficients(factors, A0, A1)
        for factor, coefficients in zip(factors, batched, strict=True):
            alone = factor.coefficients(A0, A1)
            assert len(coefficients) == len(alone)
            for mine, own in zip(coefficients, alone, strict=True):
                np.testing.assert_array_equal(mine, own)
            for r in rng.uniform(-2.0, 2.0, 3):
                matrix = sum(c * r**k for k, c in enumerate(coefficients))
                determinant = np.linalg.det(matrix) if matrix.size else 1.0
                spectral = factor.spectral(np.linalg.eigvals(A0 + r * A1).astype(complex))
                expected = np.prod(spectral).real
                scale = np.prod(
                    np.abs(spectral) + factor.spectral_scale(np.linalg.eigvals(A0 + r * A1))
                )
                assert abs(determinant - expected) <= 1e-9 * scale
