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
import functools
import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .bialternate import bialternate_stack, index_pairs

if TYPE_CHECKING:
    from .region import Region


@dataclasses.dataclass(frozen=True)
class ProductRecipe:
    """How a factor's coefficients are assembled from bialternate products.

    Attributes
    ----------
    operands : callable (A0, A1) -> (list of ndarray, list of ndarray or None)
        The left and right n x n operands of the products the factor needs; a right operand
        None stands for the identity.
    assemble : callable (A0, A1, products) -> list of ndarray
        The coefficients [M0, M1(, M2)] from the products, a stack (k, m, m) in the order
        of the operands.
    """

    operands: Callable
    assemble: Callable

    def coefficients(self, A0: np.ndarray, A1: np.ndarray) -> list[np.ndarray]:
        """The coefficients, with the products of this factor alone."""
        products, (slot,) = _bialternates([self.operands(A0, A1)], len(A0))
        return self.assemble(A0, A1, _rows(products, slot))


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
    recipe : ProductRecipe or None
        For a factor made of bialternate products, how (``coefficients`` is then
        ``recipe.coefficients``): :func:`factor_coefficients` computes the products of all
        such factors of a map in one stacked call.
    zero_point : float or None
        For a factor that vanishes only when an eigenvalue sits at one point of the plane
        (the shifted determinants), that point (rad/s).
    """

    part: str
    name: str
    degree: int
    coefficients: Callable
    spectral: Callable
    spectral_scale: Callable
    stacks: bool = False
    recipe: ProductRecipe | None = None
    zero_point: float | None = None

    def value(self, A: ArrayLike) -> float:
        """det(M(A)) for one matrix A (the factor's value, real for real A)."""
        a = np.asarray(A, dtype=float)
        matrix = self.coefficients(a, np.zeros_like(a))[0]
        return float(np.real(np.linalg.det(matrix))) if matrix.size else 1.0

    def smallest_spectral(self, eigenvalues: np.ndarray) -> float:
        """min |spectral value| / scale: ~0 when an eigenvalue sits on this factor's zero set."""
        values = self.spectral(np.asarray(eigenvalues, dtype=complex))
        if values.size == 0:
            return np.inf
        return float((np.abs(values) / self.spectral_scale(eigenvalues)).min())

    def smallest_spectral_rows(self, eigenvalues: np.ndarray) -> np.ndarray:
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


def shifted_determinant(part: str, shift: float) -> MapFactor:
    """det(A - shift I): vanishes when an eigenvalue equals the real number ``shift``."""

    def coefficients(A0, A1):
        return [A0 - _scaled_identity(shift, len(A0)), A1]

    label = 'det(A)' if shift == 0 else f'det(A - ({shift:g}) I)'
    return MapFactor(
        part=part,
        name=label,
        degree=1,
        coefficients=coefficients,
        spectral=lambda eig: eig - shift,
        spectral_scale=lambda eig: _spectral_radius(eig) + abs(shift) + _TINY,
        stacks=True,
        zero_point=shift,
    )


def _product_factor(part, name, degree, recipe, spectral, spectral_scale):
    """A factor over the pairs of eigenvalues, built from bialternate products (``recipe``)."""
    return MapFactor(
        part=part,
        name=name,
        degree=degree,
        coefficients=recipe.coefficients,
        spectral=_over_pairs(spectral),
        spectral_scale=_over_pairs(spectral_scale),
        stacks=True,
        recipe=recipe,
    )


def half_plane_factors(alpha: float) -> list[MapFactor]:
    """Factors of nu_alpha(A) = det((A - alpha I) (.) I) det(A - alpha I)."""
    recipe = ProductRecipe(
        operands=lambda A0, A1: ([A0 - _scaled_identity(alpha, len(A0)), A1], [None, None]),
        assemble=lambda A0, A1, products: list(products),
    )
    pair_factor = _product_factor(
        'alpha',
        f'det((A - ({alpha:g}) I) (.) I)',
        1,
        recipe,
        lambda li, lj: 0.5 * (li + lj) - alpha,
        lambda li, lj: abs(li) + abs(lj) + abs(alpha) + _TINY,
    )
    return [pair_factor, shifted_determinant('alpha', alpha)]


def _product_operands(A0, A1):
    """A0 (.) A0, A0 (.) A1 and A1 (.) A1: the operands (the cone and the disk need them)."""
    return [A0, A0, A1], [A0, A1, A1]


def damping_cone_factors(xi: float) -> list[MapFactor]:
    """Factors of nu_xi(A) = det(A^2 (.) I + (1 - 2 xi^2) A (.) A) det(A)."""
    c = 1.0 - 2.0 * xi * xi
    weights = np.array([c, 2.0 * c, c])[:, None, None]

    def operands(A0, A1):
        left, right = _product_operands(A0, A1)
        return [A0 @ A0, A0 @ A1 + A1 @ A0, A1 @ A1, *left], [None, None, None, *right]

    def assemble(A0, A1, products):
        # squares (.) I + c, 2c, c times the products: M0, M1, M2.
        coefficients = weights * products[3:]
        coefficients += products[:3]
        return list(coefficients)

    cone_factor = _product_factor(
        'xi',
        f'det(A^2 (.) I + ({c:g}) A (.) A)',
        2,
        ProductRecipe(operands, assemble),
        lambda li, lj: 0.5 * (li * li + lj * lj) + c * li * lj,
        lambda li, lj: abs(li) ** 2 + abs(lj) ** 2 + _TINY,
    )
    return [cone_factor, shifted_determinant('xi', 0.0)]


def disk_factors(omega: float) -> list[MapFactor]:
    """Factors of nu_omega(A) = det(A (.) A - omega^2 I (.) I) det(A - omega I) det(A + omega I)."""
    omega_squared = omega * omega

    def assemble(A0, A1, products):
        return [
            products[0] - _scaled_identity(omega_squared, len(products[0])),
            2.0 * products[1],
            products[2],
        ]

    product_factor = _product_factor(
        'omega',
        f'det(A (.) A - {omega_squared:g} I)',
        2,
        ProductRecipe(_product_operands, assemble),
        lambda li, lj: li * lj - omega_squared,
        lambda li, lj: abs(li) * abs(lj) + omega_squared,
    )
    return [
        product_factor,
        shifted_determinant('omega', omega),
        shifted_determinant('omega', -omega),
    ]


@functools.lru_cache(maxsize=64)
def _identity(n):
    """The n x n identity (read-only, shared)."""
    identity = np.eye(n)
    identity.setflags(write=False)
    return identity


def _scaled_identity(value, n):
    """value * I (n x n, read-only, shared): the same numbers as ``value * numpy.eye(n)``."""
    # The sign tells -0.0 from 0.0 (equal keys), whose products differ in their zeros' signs.
    return _signed_scaled_identity(value, math.copysign(1.0, value), n)


@functools.lru_cache(maxsize=256)
def _signed_scaled_identity(value, sign, n):
    scaled = value * _identity(n)
    scaled.setflags(write=False)
    return scaled


def _bialternates(requests, n):
    """The bialternate products of all ``(left, right)`` operand lists (a right operand None
    is the identity), from one gather of each side: ``(products, slots)``, the stack
    (k, m, m) of the distinct products and, per request, the rows of its own in order.

    A pair of operands met again (the same two arrays: the cone and the disk both ask for
    A0 (.) A0, A0 (.) A1 and A1 (.) A1) is computed once. The products with the identity
    come first (:func:`gm_tuner.bialternate.bialternate_stack`): each request's rows stay
    consecutive when its products with the identity precede its others, as in every
    recipe here.
    """
    keys: list = [[(id(a), id(b)) for a, b in zip(*request, strict=True)] for request in requests]
    # The operands stay alive (in ``requests``) meanwhile, so their ids name them.
    with_identity: dict = {}
    general: dict = {}
    for (lefts, rights), request_keys in zip(requests, keys, strict=True):
        for a, b, key in zip(lefts, rights, request_keys, strict=True):
            if b is None:
                with_identity.setdefault(key, a)
            else:
                general.setdefault(key, (a, b))
    rows = {key: k for k, key in enumerate([*with_identity, *general])}
    products = bialternate_stack(
        [*with_identity.values(), *(a for a, _ in general.values())],
        [b for _, b in general.values()],
    )
    return products, [[rows[key] for key in request_keys] for request_keys in keys]


def factor_coefficients(
    factors: Sequence[MapFactor], A0: np.ndarray, A1: np.ndarray
) -> list[list[np.ndarray]]:
    """``[factor.coefficients(A0, A1) for factor in factors]``, the same numbers, with the
    bialternate products of every factor that has a recipe computed in one stacked call."""
    requests = [factor.recipe.operands(A0, A1) if factor.recipe else None for factor in factors]
    made = [request for request in requests if request]
    products, slots = _bialternates(made, len(A0)) if made else (np.empty(0), [])
    own = iter(slots)
    coefficients = []
    for factor, request in zip(factors, requests, strict=True):
        recipe = factor.recipe
        if request is None or recipe is None:
            coefficients.append(factor.coefficients(A0, A1))
            continue
        coefficients.append(recipe.assemble(A0, A1, _rows(products, next(own))))
    return coefficients


def _rows(products, slot):
    """The rows ``slot`` of the products: a view when they are consecutive (the usual case)."""
    start = slot[0] if slot else 0
    if slot == list(range(start, start + len(slot))):
        return products[start : start + len(slot)]
    return products[slot]


def guardian_factors(region: 'Region') -> list[MapFactor]:
    """All determinant factors of the region's map (the intersection's map is their product)."""
    return region.factors()


def guardian_map(A: ArrayLike, region: 'Region') -> float:
    """nu_Omega(A): the product of the region's factors (docs/tuning.md).

    Nonzero for every A with all eigenvalues strictly inside the region, zero when an
    eigenvalue lies on its boundary. The value itself has no units worth reading (it can be
    very large or small); only its zeros and sign changes matter. The whole plane gives 1.
    """
    values = np.array([factor.value(A) for factor in guardian_factors(region)], dtype=float)
    return float(np.prod(values))
