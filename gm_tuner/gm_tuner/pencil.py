"""Real zeros of det(M0 + r M1 + r^2 M2) as generalized eigenvalues (docs/tuning.md).

A linear factor det(M0 + r M1) vanishes at the eigenvalues of the pencil M0 z = r (-M1) z.
A quadratic factor is linearized by its companion pencil

    [  0    I  ] [  z  ]       [ I   0  ] [  z  ]
    [ -M0  -M1 ] [ r z ]  = r  [ 0   M2 ] [ r z ]

whose eigenvalues are exactly the roots of det(M0 + r M1 + r^2 M2). Both are solved by QZ
(LAPACK's DGGEV, homogeneous form), so a singular M1 or M2 - the usual
case, since one gain enters through a rank-one A1 - shows up as infinite eigenvalues
(beta ~ 0) instead of overflow. The variable is first scaled, r = gamma mu, so that the
coefficients have comparable norms (Fan, Lin and Van Dooren 2004); this keeps the roots
accurate when the gain and the matrix entries have very different magnitudes.
"""

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
import scipy.linalg

from .norms import frobenius_norm

# |beta| below this (on the unit-normalized homogeneous pair of the scaled pencil) is an
# infinite eigenvalue: it corresponds to |mu| > 1e11, far beyond any meaningful gain.
INFINITE_TOL = 1e-11
# |alpha| and |beta| both below this: an indeterminate 0/0 eigenvalue of a singular pencil.
INDETERMINATE_TOL = 1e-9
# A root with |Im mu| <= IMAG_TOL (1 + |mu|) counts as real: a double real root (a pole that
# touches a boundary) comes out of QZ as a complex pair split by ~sqrt(eps).
IMAG_TOL = 1e-6
_TINY = np.finfo(float).tiny
_DGGEV = scipy.linalg.lapack.dggev


@dataclasses.dataclass(frozen=True)
class PencilRoots:
    """Finite eigenvalues of a matrix polynomial, split by kind.

    Attributes
    ----------
    real : ndarray
        Real finite roots, sorted (the candidate zeros along the gain).
    complex : ndarray
        Finite roots with a significant imaginary part (discarded as zeros).
    infinite : int
        Number of infinite eigenvalues (degree drop of the determinant).
    indeterminate : int
        Number of 0/0 eigenvalues: nonzero means the polynomial matrix may be singular
        (its determinant identically zero).
    """

    real: np.ndarray
    complex: np.ndarray
    infinite: int
    indeterminate: int


def _norms(stack):
    """Frobenius norm of each C-ordered matrix of a stack (k, ...), in one call.

    The arithmetic of numpy.linalg.norm (the square root of a dot of the flat entries):
    numpy.vecdot runs the same dot on each flattened matrix.
    """
    flat = stack.reshape(len(stack), -1)
    return np.sqrt(np.vecdot(flat, flat))


def _trimmed(polynomials):
    """Each polynomial without the trailing coefficients at or below their round-off level.

    A top coefficient that is zero in exact arithmetic (e.g. A1 (.) A1 for a rank-one A1)
    comes out of floating point as noise; kept, it would set the scaling and create roots
    at absurd gains while spoiling the accuracy of the real ones. Returns per polynomial the
    coefficients kept (float arrays) and their norms (floats).
    """
    kept, norms = [], []
    for coefficients, negligible in polynomials:
        coefficients = [np.asarray(c, dtype=float) for c in coefficients]
        sizes = [frobenius_norm(c) for c in coefficients]
        levels = [0.0] * len(coefficients) if negligible is None else negligible
        while len(coefficients) > 1 and sizes[-1] <= levels[len(coefficients) - 1]:
            coefficients.pop()
            sizes.pop()
        kept.append(coefficients)
        norms.append(sizes)
    return kept, norms


def _scaling(norms):
    """gamma with r = gamma mu balancing the norms of the coefficients (> 0)."""
    degree = len(norms) - 1
    if norms[0] == 0.0:
        return 1.0
    gamma = (norms[0] / norms[degree]) ** (1.0 / degree)
    return gamma if math.isfinite(gamma) and gamma > 0.0 else 1.0


def _companion(coefficients):
    """The companion pencils (A, B) of a stack of quadratics, each (g, m, m):
    det(A - mu B) ~ det(C0 + mu C1 + mu^2 C2) for every one of the g."""
    M0, M1, M2 = coefficients
    g, m = M0.shape[:2]
    A = np.zeros((g, 2 * m, 2 * m))
    B = np.zeros((g, 2 * m, 2 * m))
    diagonal = np.arange(m)
    A[:, diagonal, m + diagonal] = 1.0
    A[:, m:, :m] = -M0
    A[:, m:, m:] = -M1
    B[:, diagonal, diagonal] = 1.0
    B[:, m:, m:] = M2
    return A, B


def _generalized_eigenvalues(A, B):
    """Homogeneous eigenvalues (alpha_re, alpha_im, beta) of the real pencil (A, B) by
    LAPACK's QZ (DGGEV).

    The routine scipy.linalg.eig(A, B) calls, without its argument checks and copies: they
    cost more than the QZ step itself on the tuner's 5- to 20-dimensional pencils. A and B
    are overwritten when they are Fortran-ordered (otherwise LAPACK works on copies).
    """
    alphar, alphai, beta, _, _, _, info = _DGGEV(
        A, B, compute_vl=0, compute_vr=0, overwrite_a=1, overwrite_b=1
    )
    if info != 0:
        raise np.linalg.LinAlgError(f'QZ iteration failed (xGGEV info {info})')
    return alphar, alphai, beta


def _normalized_pencils(coefficients, norms):
    """The scaled, unit-norm pencils of g polynomials of one size and degree (>= 1).

    ``coefficients`` is the stack (degree + 1, g, m, m) of their M0, M1 [, M2] (a copy this
    function may overwrite), ``norms`` their norms per polynomial. Returns the stacks A, B
    (each matrix Fortran-ordered) and the lists, per polynomial, of gamma (r = gamma mu)
    and |A| / |B|.
    Every operation is elementwise or per matrix, so each pencil has the numbers it has
    alone.
    """
    degree, g = len(coefficients) - 1, len(norms)
    gamma = [_scaling(sizes) for sizes in norms]
    m = coefficients.shape[-1]
    # gamma**0 = 1: the constant coefficient and its norm stand as they are; Python's float
    # power, as for one polynomial (numpy would square by a product).
    if degree == 1:
        coefficients[1] *= np.array(gamma)[:, None, None]
        largest = np.maximum(np.array([sizes[0] for sizes in norms]), _norms(coefficients[1]))
    else:
        powers = np.array([[g**k for g in gamma] for k in range(1, degree + 1)])
        coefficients[1:] *= powers[:, :, None, None]
        largest = np.maximum.reduce(
            [
                np.array([sizes[0] for sizes in norms]),
                *_norms(coefficients[1:].reshape(-1, m, m)).reshape(degree, g),
            ]
        )
    coefficients /= largest[:, None, None]
    if degree == 1:
        pencils = coefficients
    else:
        pencils = np.array(_companion(coefficients))
        m = 2 * m
    sizes = np.maximum(_norms(pencils.reshape(2 * g, m, m)), _TINY)
    norm_ratio = (sizes[:g] / sizes[g:]).tolist()
    if degree == 1:
        # (M0, -M1), each scaled to unit norm: -M1 / |M1| written as M1 / -|M1| (the same
        # numbers), one array fewer.
        sizes[g:] *= -1.0
    # Written in Fortran order (each matrix a transposed view of C-ordered storage), so that
    # LAPACK works on them in place.
    unit = np.empty((2, g, m, m)).transpose(0, 1, 3, 2)
    np.divide(pencils, sizes.reshape(2, g, 1, 1), out=unit)
    return unit[0], unit[1], gamma, norm_ratio


# A matrix polynomial: its coefficients M0, M1[, M2] and the round-off level of each (or None).
Polynomial = tuple[Sequence[np.ndarray], Sequence[float] | None]


@dataclasses.dataclass(frozen=True)
class RootTable:
    """Finite eigenvalues of several matrix polynomials, in flat arrays by kind.

    Attributes
    ----------
    real, real_owner : ndarray
        Real finite roots, polynomial by polynomial in order, each polynomial's ascending,
        and the index of the polynomial each belongs to.
    indeterminate : ndarray of int
        Per polynomial, the number of 0/0 eigenvalues.
    complex, complex_owner : ndarray or None
        Finite roots with a significant imaginary part, and their polynomials (None when
        the table was made without them).
    infinite : ndarray of int or None
        Per polynomial, the number of infinite eigenvalues (None likewise).
    """

    real: np.ndarray
    real_owner: np.ndarray
    indeterminate: np.ndarray
    complex: np.ndarray | None = None
    complex_owner: np.ndarray | None = None
    infinite: np.ndarray | None = None


def polynomial_roots(
    coefficients: Sequence[np.ndarray], negligible: Sequence[float] | None = None
) -> PencilRoots:
    """Roots r of det(M0 + r M1 [+ r^2 M2]) = 0, classified (see :class:`PencilRoots`).

    Parameters
    ----------
    coefficients : sequence of 2 or 3 (m, m) arrays
        M0, M1 and optionally M2. Trailing coefficients whose Frobenius norm is at or below
        ``negligible[k]`` (default 0: only exact zeros) lower the degree; a constant
        polynomial (only M0 left) has no roots.
    negligible : sequence of float, optional
        Round-off level of each coefficient's norm.
    """
    return polynomial_roots_many([(coefficients, negligible)])[0]


def polynomial_roots_many(polynomials: Sequence[Polynomial]) -> list[PencilRoots]:
    """:func:`polynomial_roots` of each ``(coefficients, negligible)`` pair, in order."""
    table = polynomial_root_table(polynomials, complete=True)
    assert table.complex is not None and table.complex_owner is not None
    assert table.infinite is not None
    real_ends = np.searchsorted(table.real_owner, np.arange(len(polynomials)), 'right')
    complex_ends = np.searchsorted(table.complex_owner, np.arange(len(polynomials)), 'right')
    return [
        PencilRoots(
            real=table.real[real_ends[k - 1] if k else 0 : real_ends[k]],
            complex=table.complex[complex_ends[k - 1] if k else 0 : complex_ends[k]],
            infinite=int(table.infinite[k]),
            indeterminate=int(table.indeterminate[k]),
        )
        for k in range(len(polynomials))
    ]


def polynomial_root_table(polynomials: Sequence[Polynomial], complete: bool = False) -> RootTable:
    """The roots of each ``(coefficients, negligible)`` pair (see :func:`polynomial_roots`)
    as one :class:`RootTable`, with its complex roots and infinite counts if ``complete``.

    The pencils of one size and degree are normalized as one stack, one QZ solves each, and
    the classification of all their eigenvalues runs as one vectorized pass over the
    concatenated (alpha, beta) pairs. Every operation is elementwise or per matrix, so each
    polynomial's roots are exactly those it has alone.
    """
    kept, norms = _trimmed(polynomials)
    groups: dict = {}
    for k, coefficients in enumerate(kept):
        if len(coefficients) > 1 and coefficients[0].size:
            groups.setdefault((len(coefficients), coefficients[0].shape), []).append(k)
    solved: list = [None] * len(polynomials)
    for members in groups.values():
        stacks = np.array([list(c) for c in zip(*(kept[k] for k in members), strict=True)])
        A, B, gamma, norm_ratio = _normalized_pencils(stacks, [norms[k] for k in members])
        for j, (k, scale, ratio) in enumerate(zip(members, gamma, norm_ratio, strict=True)):
            solved[k] = (k, *_generalized_eigenvalues(A[j], B[j]), scale, ratio)
    return _classified([pencil for pencil in solved if pencil], len(kept), complete)


def _classified(solved, count, complete):
    """The :class:`RootTable` of ``count`` polynomials from the QZ output of those solved:
    ``(index, alpha_re, alpha_im, beta, gamma, |A| / |B|)`` each, ascending indices."""
    if not solved:
        empty, no_owner, zeros = np.empty(0), np.empty(0, dtype=int), np.zeros(count, dtype=int)
        if not complete:
            return RootTable(empty, no_owner, zeros)
        return RootTable(empty, no_owner, zeros, empty.astype(complex), no_owner, zeros)
    index, alphar, alphai, betas, gammas, ratios = zip(*solved, strict=True)
    alpha = np.concatenate(alphar) + 1j * np.concatenate(alphai)
    beta = np.concatenate(betas)
    # Per eigenvalue: its polynomial, the gamma and the |A| / |B| of its pencil.
    owner, gamma, norm_ratio = np.repeat(
        np.array([index, gammas, ratios]), [len(b) for b in betas], axis=1
    )
    owner = owner.astype(int)
    # An indeterminate pair is divided by the tiny number instead of its zero size (no
    # warning); every other pair's size is far above it, so its quotients are the same.
    size = np.maximum(np.hypot(np.abs(alpha), np.abs(beta)), _TINY)
    indeterminate = size <= INDETERMINATE_TOL
    alpha_unit, beta_unit = alpha / size, beta / size
    small_beta = np.abs(beta_unit) <= INFINITE_TOL
    finite = ~(indeterminate | small_beta)
    # A and B were normalized separately: mu = (alpha / beta) * |A| / |B|.
    mu = alpha_unit[finite] / beta_unit[finite] * norm_ratio[finite]
    is_real = np.abs(mu.imag) <= IMAG_TOL * (1.0 + np.abs(mu))
    gamma, owner_finite = gamma[finite], owner[finite]
    real, real_owner = mu[is_real].real * gamma[is_real], owner_finite[is_real]
    # The owners ascend, so sorting by (owner, root) sorts each polynomial's run.
    order = np.lexsort((real, real_owner))
    table = RootTable(
        real[order], real_owner[order], np.bincount(owner[indeterminate], minlength=count)
    )
    if not complete:
        return table
    is_complex = ~is_real
    return dataclasses.replace(
        table,
        complex=mu[is_complex] * gamma[is_complex],
        complex_owner=owner_finite[is_complex],
        infinite=np.bincount(owner[~indeterminate & small_beta], minlength=count),
    )
