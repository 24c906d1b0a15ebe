"""Real zeros of det(M0 + r M1 + r^2 M2) as generalized eigenvalues (docs/tuning.md).

A linear factor det(M0 + r M1) vanishes at the eigenvalues of the pencil M0 z = r (-M1) z.
A quadratic factor is linearized by its companion pencil

    [  0    I  ] [  z  ]       [ I   0  ] [  z  ]
    [ -M0  -M1 ] [ r z ]  = r  [ 0   M2 ] [ r z ]

whose eigenvalues are exactly the roots of det(M0 + r M1 + r^2 M2). Both are solved by QZ
(scipy.linalg.eig with a B matrix, homogeneous form), so a singular M1 or M2 - the usual
case, since one gain enters through a rank-one A1 - shows up as infinite eigenvalues
(beta ~ 0) instead of overflow. The variable is first scaled, r = gamma mu, so that the
coefficients have comparable norms (Fan, Lin and Van Dooren 2004); this keeps the roots
accurate when the gain and the matrix entries have very different magnitudes.
"""

import dataclasses
import math

import numpy as np
import scipy.linalg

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


def _norm(matrix):
    """Frobenius norm, the same arithmetic as numpy.linalg.norm (a dot of the flat entries),
    without its argument handling: it is called a dozen times per pencil."""
    if matrix is None:
        return 0.0
    flat = matrix.ravel(order='K')
    return math.sqrt(flat.dot(flat))


def _trim(coefficients, negligible):
    """Drop trailing coefficients at or below their round-off level (the degree drops).

    A top coefficient that is zero in exact arithmetic (e.g. A1 (.) A1 for a rank-one A1)
    comes out of floating point as noise; kept, it would set the scaling and create roots
    at absurd gains while spoiling the accuracy of the real ones. Returns the coefficients
    kept and their norms.
    """
    coefficients = [np.asarray(c, dtype=float) for c in coefficients]
    norms = [_norm(c) for c in coefficients]
    negligible = [0.0] * len(coefficients) if negligible is None else list(negligible)
    while len(coefficients) > 1 and norms[-1] <= negligible[len(coefficients) - 1]:
        coefficients.pop()
        norms.pop()
    return coefficients, norms


def _scaling(norms):
    """gamma with r = gamma mu balancing the norms of the coefficients (> 0)."""
    degree = len(norms) - 1
    if norms[0] == 0.0:
        return 1.0
    gamma = (norms[0] / norms[degree]) ** (1.0 / degree)
    return gamma if np.isfinite(gamma) and gamma > 0.0 else 1.0


def _companion(coefficients):
    """The companion pencil (A, B) of a quadratic: det(A - mu B) ~ det(C0 + mu C1 + mu^2 C2)."""
    M0, M1, M2 = coefficients
    m = len(M0)
    A = np.zeros((2 * m, 2 * m))
    B = np.zeros((2 * m, 2 * m))
    diagonal = np.arange(m)
    A[diagonal, m + diagonal] = 1.0
    A[m:, :m] = -M0
    A[m:, m:] = -M1
    B[diagonal, diagonal] = 1.0
    B[m:, m:] = M2
    return A, B


def _generalized_eigenvalues(A, B):
    """Homogeneous eigenvalues (alpha, beta) of the real pencil (A, B) by LAPACK's QZ (DGGEV).

    The routine scipy.linalg.eig(A, B) calls, without its argument checks and copies: they
    cost more than the QZ step itself on the tuner's 5- to 20-dimensional pencils.
    """
    alphar, alphai, beta, _, _, _, info = _DGGEV(A, B, compute_vl=0, compute_vr=0)
    if info != 0:
        raise np.linalg.LinAlgError(f'QZ iteration failed (xGGEV info {info})')
    return alphar + 1j * alphai, beta


def _normalized_pencil(coefficients, negligible):
    """The scaled, unit-norm pencil of one polynomial: (A, B, gamma, |A| / |B|), or None
    when the polynomial is constant (no roots)."""
    coefficients, norms = _trim(coefficients, negligible)
    if len(coefficients) == 1 or coefficients[0].size == 0:
        return None
    gamma = _scaling(norms)
    # gamma**0 = 1: the constant coefficient and its norm stand as they are.
    scaled = [coefficients[0], *(c * gamma**k for k, c in enumerate(coefficients) if k)]
    largest = max(norms[0], *(_norm(c) for c in scaled[1:]))
    if len(scaled) == 2:
        # (M0, -M1), each scaled to unit norm: -M1 / |M1| written as M1 / -|M1| (the same
        # numbers), one array fewer.
        A, B = scaled[0] / largest, scaled[1] / largest
        norm_a, norm_b = max(_norm(A), _TINY), max(_norm(B), _TINY)
        return A / norm_a, B / -norm_b, gamma, norm_a / norm_b
    A, B = _companion([c / largest for c in scaled])
    norm_a, norm_b = max(_norm(A), _TINY), max(_norm(B), _TINY)
    return A / norm_a, B / norm_b, gamma, norm_a / norm_b


def polynomial_roots(coefficients, negligible=None):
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


def polynomial_roots_many(polynomials):
    """:func:`polynomial_roots` of each ``(coefficients, negligible)`` pair, in order.

    One QZ per polynomial; the classification of all their eigenvalues runs as one
    vectorized pass over the concatenated (alpha, beta) pairs. Every operation is elementwise,
    so each polynomial's roots are exactly those it has alone.
    """
    pencils = [
        _normalized_pencil(coefficients, negligible) for coefficients, negligible in polynomials
    ]
    solved = [
        (k, pencil, *_generalized_eigenvalues(*pencil[:2]))
        for k, pencil in enumerate(pencils)
        if pencil
    ]
    empty = np.empty(0)
    results = [
        PencilRoots(real=empty, complex=empty.astype(complex), infinite=0, indeterminate=0)
    ] * len(polynomials)
    if not solved:
        return results
    counts = [len(beta) for *_, beta in solved]
    alpha = np.concatenate([alpha for _, _, alpha, _ in solved])
    beta = np.concatenate([beta for *_, beta in solved])
    gamma = np.repeat([pencil[2] for _, pencil, _, _ in solved], counts)
    norm_ratio = np.repeat([pencil[3] for _, pencil, _, _ in solved], counts)
    owner = np.repeat(np.arange(len(solved)), counts)
    size = np.hypot(np.abs(alpha), np.abs(beta))
    indeterminate = size <= INDETERMINATE_TOL
    with np.errstate(divide='ignore', invalid='ignore'):
        alpha_unit, beta_unit = alpha / size, beta / size
    infinite = ~indeterminate & (np.abs(beta_unit) <= INFINITE_TOL)
    finite = ~indeterminate & ~infinite
    # A and B were normalized separately: mu = (alpha / beta) * |A| / |B|.
    mu = alpha_unit[finite] / beta_unit[finite] * norm_ratio[finite]
    is_real = np.abs(mu.imag) <= IMAG_TOL * (1.0 + np.abs(mu))
    gamma, owner = gamma[finite], owner[finite]
    real = mu[is_real].real * gamma[is_real]
    complex_roots = mu[~is_real] * gamma[~is_real]
    # The owners are in ascending order, so each polynomial's roots are one contiguous run.
    real_ends = np.cumsum(np.bincount(owner[is_real], minlength=len(solved)))
    complex_ends = np.cumsum(np.bincount(owner[~is_real], minlength=len(solved)))
    infinite_counts = np.add.reduceat(infinite.astype(int), np.cumsum([0, *counts[:-1]]))
    indeterminate_counts = np.add.reduceat(indeterminate.astype(int), np.cumsum([0, *counts[:-1]]))
    for j, (k, *_) in enumerate(solved):
        real_start = real_ends[j - 1] if j else 0
        complex_start = complex_ends[j - 1] if j else 0
        results[k] = PencilRoots(
            real=np.sort(real[real_start : real_ends[j]]),
            complex=complex_roots[complex_start : complex_ends[j]],
            infinite=int(infinite_counts[j]),
            indeterminate=int(indeterminate_counts[j]),
        )
    return results
