"""Guardian maps of the half plane, damping cone, disk and their intersection (docs/tuning.md).

Each map is a product of determinant factors det(M(A)). Every factor is written once, as
the matrix polynomial it becomes along one gain, A(r) = A0 + r A1:

    M(A0 + r A1) = M0 + r M1 + r^2 M2

so that the map of a single matrix is the r = 0 value (A1 = 0), and the zeros along a gain
are the eigenvalues of the pencil (see :mod:`gm_tuner.pencil`). Each factor also states its
*spectral form*: the scalar quantities, built from the eigenvalues l of A, whose product is
det(M(A)). That form checks candidate zeros against eigenvalues computed by LAPACK.

Factors (l_i, l_j range over pairs i < j; c = 1 - 2 xi^2):

    half plane Re(s) < a   det((A - aI) (.) I)      (l_i + l_j) / 2 - a
                           det(A - aI)              l_i - a
    damping cone xi        det(A^2 (.) I + c A (.) A)  (l_i^2 + l_j^2) / 2 + c l_i l_j
                           det(A)                   l_i
    disk |s| < w           det(A (.) A - w^2 I)     l_i l_j - w^2
                           det(A - wI), det(A + wI) l_i - w, l_i + w

(docs/tuning.md; the paper's Eq. 3 is printed wrong, this is the correct half-plane map.)
"""

import dataclasses
from collections.abc import Callable

import numpy as np

from .bialternate import bialternate, bialternate_identity, index_pairs


@dataclasses.dataclass(frozen=True)
class MapFactor:
    """One determinant factor of a guardian map.

    Attributes
    ----------
    part : str
        Region part it guards: ``'alpha'``, ``'xi'`` or ``'omega'``.
    name : str
        The determinant, for reports.
    degree : int
        Degree of M in A (1 or 2): coefficient M_k is a sum of products of k factors A1
        and degree - k factors A0, which sets its round-off level.
    coefficients : callable (A0, A1) -> list of ndarray
        [M0, M1] or [M0, M1, M2] with M(A0 + r A1) = M0 + r M1 + r^2 M2.
    spectral : callable (l) -> ndarray
        The quantities (one per eigenvalue or per pair i < j) whose product is det(M(A)).
    spectral_scale : callable (l) -> float or ndarray
        Magnitude against which each spectral value counts as zero (same units): per pair
        for the pair factors (so that slow poles beside fast ones are not mistaken for
        zeros), the spectral radius for the shifted determinants.
    stacks : bool
        True when ``spectral`` and ``spectral_scale`` also take a stack (k, n) of eigenvalue
        sets and work row by row on the last axis (all the factors of this module), so that
        :meth:`smallest_spectral_rows` checks k candidates in one pass.
    """

    part: str
    name: str
    degree: int
    coefficients: Callable
    spectral: Callable
    spectral_scale: Callable
    stacks: bool = False

    def value(self, A):
        """det(M(A)) for one matrix A (the factor's value, real for real A)."""
        A = np.asarray(A, dtype=float)
        matrix = self.coefficients(A, np.zeros_like(A))[0]
        return float(np.real(np.linalg.det(matrix))) if matrix.size else 1.0

    def smallest_spectral(self, eigenvalues):
        """min |spectral value| / scale: ~0 when an eigenvalue sits on this factor's zero set."""
        values = self.spectral(np.asarray(eigenvalues, dtype=complex))
        if values.size == 0:
            return np.inf
        return float((np.abs(values) / self.spectral_scale(eigenvalues)).min())

    def smallest_spectral_rows(self, eigenvalues):
        """:meth:`smallest_spectral` of each row of a stack (k, n) of eigenvalue sets: (k,)."""
        eigenvalues = np.asarray(eigenvalues, dtype=complex)
        if not self.stacks:
            return np.array([self.smallest_spectral(row) for row in eigenvalues])
        values = self.spectral(eigenvalues)
        if values.shape[-1] == 0:
            return np.full(len(eigenvalues), np.inf)
        return (np.abs(values) / self.spectral_scale(eigenvalues)).min(axis=-1)


def _over_pairs(function):
    """Spectral form evaluated on every pair (l_i, l_j), i < j, of eigenvalues (last axis)."""

    def spectral(eigenvalues):
        # The cached pair indices of the bialternate product: np.triu_indices would cost
        # more than the rest of a candidate zero's verification (measured in the tuner).
        eigenvalues = np.asarray(eigenvalues)
        i, j = index_pairs(eigenvalues.shape[-1])
        return function(eigenvalues[..., i], eigenvalues[..., j])

    return spectral


_TINY = np.finfo(float).tiny


def _spectral_radius(eigenvalues):
    """max |l| over the last axis: a float for one set, a column (k, 1) for a stack."""
    radius = np.abs(eigenvalues).max(axis=-1, keepdims=True, initial=0.0)
    return float(radius[0]) if np.ndim(eigenvalues) == 1 else radius


def shifted_determinant(part, shift):
    """det(A - shift I): vanishes when an eigenvalue equals the real number ``shift``."""

    def coefficients(A0, A1):
        return [A0 - shift * np.eye(len(A0)), A1]

    label = 'det(A)' if shift == 0 else f'det(A - ({shift:g}) I)'
    return MapFactor(
        part=part,
        name=label,
        degree=1,
        coefficients=coefficients,
        spectral=lambda eig: eig - shift,
        spectral_scale=lambda eig: _spectral_radius(eig) + abs(shift) + _TINY,
        stacks=True,
    )


def half_plane_factors(alpha):
    """Factors of nu_alpha(A) = det((A - alpha I) (.) I) det(A - alpha I)."""

    def coefficients(A0, A1):
        return list(bialternate_identity(np.stack([A0 - alpha * np.eye(len(A0)), A1])))

    pair_factor = MapFactor(
        part='alpha',
        name=f'det((A - ({alpha:g}) I) (.) I)',
        degree=1,
        coefficients=coefficients,
        spectral=_over_pairs(lambda li, lj: 0.5 * (li + lj) - alpha),
        spectral_scale=_over_pairs(lambda li, lj: abs(li) + abs(lj) + abs(alpha) + _TINY),
        stacks=True,
    )
    return [pair_factor, shifted_determinant('alpha', alpha)]


def _products(A0, A1):
    """A0 (.) A0, A0 (.) A1 and A1 (.) A1, shape (3, m, m), in one stacked product.

    The cone and the disk both need them: for a family that cannot change (read-only
    arrays that own their data, as :func:`gm_tuner.intervals.map_zeros` passes its
    balanced matrices) the last products are reused.
    """
    global _LAST_PRODUCTS
    last_0, last_1, products = _LAST_PRODUCTS
    if A0 is last_0 and A1 is last_1:
        return products
    products = bialternate(np.stack([A0, A0, A1]), np.stack([A0, A1, A1]))
    if _immutable(A0) and _immutable(A1):
        products.setflags(write=False)
        _LAST_PRODUCTS = (A0, A1, products)
    return products


def _immutable(matrix):
    return isinstance(matrix, np.ndarray) and matrix.base is None and not matrix.flags.writeable


_LAST_PRODUCTS: tuple = (None, None, None)


def damping_cone_factors(xi):
    """Factors of nu_xi(A) = det(A^2 (.) I + (1 - 2 xi^2) A (.) A) det(A)."""
    c = 1.0 - 2.0 * xi * xi

    def coefficients(A0, A1):
        squares = bialternate_identity(np.stack([A0 @ A0, A0 @ A1 + A1 @ A0, A1 @ A1]))
        products = _products(A0, A1)
        return [
            squares[0] + c * products[0],
            squares[1] + 2.0 * c * products[1],
            squares[2] + c * products[2],
        ]

    cone_factor = MapFactor(
        part='xi',
        name=f'det(A^2 (.) I + ({c:g}) A (.) A)',
        degree=2,
        coefficients=coefficients,
        spectral=_over_pairs(lambda li, lj: 0.5 * (li * li + lj * lj) + c * li * lj),
        spectral_scale=_over_pairs(lambda li, lj: abs(li) ** 2 + abs(lj) ** 2 + _TINY),
        stacks=True,
    )
    return [cone_factor, shifted_determinant('xi', 0.0)]


def disk_factors(omega):
    """Factors of nu_omega(A) = det(A (.) A - omega^2 I (.) I) det(A - omega I) det(A + omega I)."""
    omega_squared = omega * omega

    def coefficients(A0, A1):
        products = _products(A0, A1)
        return [
            products[0] - omega_squared * np.eye(len(products[0])),
            2.0 * products[1],
            products[2],
        ]

    product_factor = MapFactor(
        part='omega',
        name=f'det(A (.) A - {omega_squared:g} I)',
        degree=2,
        coefficients=coefficients,
        spectral=_over_pairs(lambda li, lj: li * lj - omega_squared),
        spectral_scale=_over_pairs(lambda li, lj: abs(li) * abs(lj) + omega_squared),
        stacks=True,
    )
    return [
        product_factor,
        shifted_determinant('omega', omega),
        shifted_determinant('omega', -omega),
    ]


def guardian_factors(region):
    """All determinant factors of the region's map (the intersection's map is their product)."""
    return region.factors()


def guardian_map(A, region):
    """nu_Omega(A): the product of the region's factors (docs/tuning.md).

    Nonzero for every A with all eigenvalues strictly inside the region, zero when an
    eigenvalue lies on its boundary. The value itself has no units worth reading (it can be
    very large or small); only its zeros and sign changes matter. The whole plane gives 1.
    """
    return float(np.prod([factor.value(A) for factor in guardian_factors(region)]))
