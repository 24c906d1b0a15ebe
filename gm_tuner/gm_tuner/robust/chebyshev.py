"""The first zero of a smooth vector function along an interval, without stepping over one.

A grid can jump over two close crossings (or a touching one) silently. Here the function g
(each component a guardian-map factor along a multiplier) is replaced piece by piece by its
Chebyshev interpolant p of degree n, and the interpolation error is *checked*: g is also
evaluated between the nodes (at the n points of the second kind that interleave them) and
e = max |p - g| there. A piece is accepted only if e <= REL_TOL max |g|; otherwise it is
halved. On an accepted piece every zero of g lies where |p| <= E, E = SAFETY e + FLOOR max |g|,
a set found exactly from the real roots of p - E and p + E (colleague-matrix eigenvalues,
numpy.polynomial.chebyshev.chebroots). Where that set is empty there is no zero; where it
is not, the actual g is evaluated at its ends: a sign change is refined by Brent's method,
no sign change is resolved by halving the piece (down to MIN_WIDTH, where the caller's
``verify`` decides whether a touch is real).

The claim is therefore conditional on the checked error bounding the true one on the piece,
which holds for functions whose Chebyshev coefficients decay (analytic ones such as
determinants of smooth matrices): the check points are where the interpolant of a
non-converged function errs most.
"""

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt
from numpy.polynomial import chebyshev
from scipy import optimize

DEGREE = 16
REL_TOL = 1e-9
SAFETY = 10.0
FLOOR = 1e-12
MIN_WIDTH = 1e-9  # of the whole search interval
_NODES = np.cos(np.pi * np.arange(DEGREE + 1) / DEGREE)  # Chebyshev points, [-1, 1]
_CHECKS = np.cos(np.pi * (np.arange(DEGREE) + 0.5) / DEGREE)  # between consecutive nodes


@dataclasses.dataclass(frozen=True)
class ZeroSearch:
    """Outcome of :func:`first_zero`.

    zero: the first zero met going from ``start`` to ``end`` (None if there is none);
    component: the index of the component that vanishes there; evaluations: calls of g;
    pieces: accepted interpolation pieces; worst_error: the largest checked relative
    interpolation error over the accepted pieces.
    """

    zero: float | None
    component: int | None
    evaluations: int
    pieces: int
    worst_error: float


def _danger_intervals(coefficients, bound):
    """Sub-intervals of [-1, 1] where |p| <= bound, p given by its Chebyshev coefficients."""
    points = [-1.0, 1.0]
    for sign in (1.0, -1.0):
        shifted = coefficients.copy()
        shifted[0] -= sign * bound
        roots = chebyshev.chebroots(shifted)
        real = roots[np.abs(roots.imag) <= 1e-9].real
        points += real[(real > -1.0) & (real < 1.0)].tolist()
    ends = np.unique(points)
    intervals = []
    for lo, hi in zip(ends[:-1], ends[1:], strict=True):
        if abs(chebyshev.chebval(0.5 * (lo + hi), coefficients)) <= bound:
            intervals.append((lo, hi))
    for end in (-1.0, 1.0):  # an end point itself inside the band
        if abs(chebyshev.chebval(end, coefficients)) <= bound:
            intervals.append((end, end))
    return sorted(intervals)


def first_zero(
    function: Callable[[float], npt.NDArray[np.float64]],
    start: float,
    end: float,
    verify: Callable[[float, Any], bool] | None = None,
    rel_tol: float = REL_TOL,
) -> ZeroSearch:
    """First zero of any component of ``function`` met going from ``start`` to ``end``.

    Parameters
    ----------
    function : callable float -> ndarray (m,)
        Smooth real vector function; g(start) must have no zero component.
    start, end : float
        The search runs from start towards end (either order).
    verify : callable (k, component) -> bool, optional
        Decides, at a point where g touches zero without a sign change (resolved down to
        MIN_WIDTH), whether it is a genuine zero. Default: never (a touch is no crossing).
    rel_tol : float, optional
        Relative interpolation error a piece must meet (default REL_TOL); a function whose
        evaluation carries more round-off than that (a re-trimmed closed loop along a flight
        condition) needs a looser one, or the pieces are halved down to MIN_WIDTH.
    """
    cache = {}

    def g(s: float) -> npt.NDArray[np.float64]:
        if s not in cache:
            cache[s] = np.asarray(function(start + s * (end - start)), dtype=float)
        return cache[s]

    verify_s = None if verify is None else (lambda s, c: verify(start + s * (end - start), c))
    if np.any(g(0.0) == 0.0):
        raise ValueError(f'the function vanishes at the start point {start}')
    pieces, worst = 0, 0.0
    stack = [(0.0, 1.0)]
    while stack:
        lo, hi = stack.pop()
        half, mid = 0.5 * (hi - lo), 0.5 * (hi + lo)
        values = np.array([g(mid + half * x) for x in _NODES])
        checks = np.array([g(mid + half * x) for x in _CHECKS])
        coefficients = chebyshev.chebfit(_NODES, values, DEGREE)
        scale = np.max(np.abs(values), axis=0) + np.finfo(float).tiny
        error = np.max(np.abs(chebyshev.chebval(_CHECKS, coefficients).T - checks), axis=0)
        if np.any(error > rel_tol * scale) and hi - lo > MIN_WIDTH:
            stack += [(mid, hi), (lo, mid)]
            continue
        pieces += 1
        worst = max(worst, float(np.max(error / scale)))
        found = _first_in_piece(g, lo, hi, coefficients, SAFETY * error + FLOOR * scale, verify_s)
        if found == 'split':
            stack += [(mid, hi), (lo, mid)]
            continue
        if found is not None:
            s, component = found
            return ZeroSearch(start + s * (end - start), component, len(cache), pieces, worst)
    return ZeroSearch(None, None, len(cache), pieces, worst)


def _first_in_piece(g, lo, hi, coefficients, bounds, verify):
    """(s, component) of the first zero on the accepted piece [lo, hi], None, or 'split'."""
    half, mid = 0.5 * (hi - lo), 0.5 * (hi + lo)
    best = None
    for component, bound in enumerate(bounds):
        intervals = _danger_intervals(coefficients[:, component], bound)
        if not intervals:
            continue
        a, b = (mid + half * x for x in intervals[0])
        # mutants: equivalent GtE -> Gt (only an interval starting exactly at the zero found)
        if best is not None and a >= best[0]:
            continue
        ga, gb = g(a)[component], g(b)[component]
        if ga == 0.0:
            best = (a, component)
        elif ga * gb < 0.0:
            root = optimize.brentq(lambda s, c=component: g(s)[c], a, b, xtol=1e-15, rtol=1e-15)
            best = (root, component)
        elif hi - lo > MIN_WIDTH:
            return 'split'
        elif verify is not None and verify(a, component):
            best = (a, component)
    return best
