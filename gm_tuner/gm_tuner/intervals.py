"""Exact zero sets of a guardian map along one gain, and the gain intervals they bound.

Along one gain r the closed-loop matrix is affine, A(r) = A0 + r A1 (docs/tuning.md),
so every factor of the region's guardian map is a polynomial in r whose real zeros are the
real generalized eigenvalues of a matrix pencil (:mod:`gm_tuner.pencil`). Nothing here
grids r: a grid can miss two crossings in one cell.

Pipeline: balance A0, A1 by one diagonal similarity (eigenvalues unchanged, r unchanged);
for each factor take the real roots of its pencil; keep a candidate only if an eigenvalue
of A(r) computed by LAPACK sits on that factor's zero set (the *verification*, which removes
spurious roots of ill-conditioned or singular pencils); detect factors that vanish for every
r (a gain-independent eigenvalue on the boundary, e.g. an undeflated structural zero root
against a damping cone).

Units: r is in the gain's own units (whatever A1 was built for); eigenvalues in rad/s.
"""

import dataclasses
import math

import numpy as np
import numpy.typing as npt
import scipy.linalg
from numpy.typing import ArrayLike

from .guardian import factor_coefficients, guardian_factors
from .pencil import frobenius_norm, polynomial_root_table
from .region import Region

# A candidate root is kept when some spectral value of A(r) is within this fraction of its
# scale of zero. Eigenvalues of A(r) carry errors ~eps * condition, double ones ~sqrt(eps),
# and a genuine pencil root passes with many orders of magnitude to spare.
VERIFY_TOL = 1e-6
# Half width, relative to |r| + the gain scale, of the sign test that backs it up.
SIGN_STEP = 1e-7
# Coefficient M_k of a factor counts as zero when its norm is below this multiple of
# |A0|^(d-k) |A1|^k, the size of the products it is made of (about 500 eps).
ROUND_OFF = 1e-13
# Zeros closer than this (relative) are the same crossing reported by two factors.
MERGE_RTOL = 1e-10
# Gains (in units of the natural gain scale |A0| / |A1|) at which a factor is probed to see
# whether it vanishes identically; irrational multiples so that no probe hits a real zero.
_PROBES = (0.7548776662466927, -1.3247179572447460, 2.2055694304005903)
_DGEBAL = scipy.linalg.lapack.dgebal
_DGEEV = scipy.linalg.lapack.dgeev
# Factors per region (a tuner run uses a handful of regions; sweeps reuse them).
_FACTORS: dict = {}
_GUARDING: dict = {}
_FACTOR_CACHE_SIZE = 256


@dataclasses.dataclass(frozen=True)
class Crossing:
    """A verified zero of one map factor along the gain.

    Attributes
    ----------
    gain : float
        The value of r.
    part : str
        Region part whose boundary an eigenvalue reaches there: 'alpha', 'xi' or 'omega'.
    factor : str
        The determinant that vanishes (for reports).
    """

    gain: float
    part: str
    factor: str


@dataclasses.dataclass(frozen=True)
class ZeroSet:
    """All verified zeros of a region's map along A0 + r A1.

    Attributes
    ----------
    crossings : tuple of Crossing
        Sorted by gain.
    vanishing : tuple of str
        Factors that are zero for every r. Then no r places all eigenvalues inside.
    gain_scale : float
        |A0| / |A1| after balancing: the natural size of r for this gain.
    """

    crossings: tuple
    vanishing: tuple
    gain_scale: float

    @property
    def gains(self) -> npt.NDArray[np.float64]:
        """Distinct zero locations, sorted (near-duplicates from two factors merged)."""
        merged: list[float] = []
        for crossing in self.crossings:
            r = crossing.gain
            if merged and abs(r - merged[-1]) <= MERGE_RTOL * max(1.0, abs(r), self.gain_scale):
                continue
            merged.append(r)
        return np.array(merged)


def closed_loop_eigenvalues(
    A0: npt.NDArray[np.float64], A1: npt.NDArray[np.float64], r: ArrayLike
) -> np.ndarray:
    """Eigenvalues of A0 + r A1 (rad/s); for an array of gains, one row per gain."""
    A0 = np.asarray(A0, dtype=float)
    A1 = np.asarray(A1, dtype=float)
    r = np.asarray(r, dtype=float)
    return np.linalg.eigvals(A0 + r[..., None, None] * A1)


def _spectra(*families):
    """Eigenvalues of A0 + r A1 for a few gains of each ``(A0, A1, gains)``: rows (k, n) of
    complex, family after family.

    The numbers of :func:`closed_loop_eigenvalues`, from LAPACK's DGEEV called directly:
    numpy's wrapper costs twice the computation for the few small matrices of a
    verification.
    """
    parts = []
    for A0, A1, gains in families:
        for r in gains:
            real, imaginary, _, _, info = _DGEEV(
                A0 + r * A1, compute_vl=0, compute_vr=0, overwrite_a=1
            )
            if info != 0:
                raise np.linalg.LinAlgError(f'QR iteration failed (xGEEV info {info})')
            parts.append((real, imaginary))
    stacked = np.array(parts)
    return stacked[:, 0] + 1j * stacked[:, 1]


def _balanced(A0, A1):
    """A0, A1 under one diagonal similarity that balances the family A0 + r A1.

    Plant matrices mix m/s, m and rad (entries from 1e-5 to 1e3); balancing makes the
    bialternate products and the pencils far better conditioned. T = diag(powers of two),
    so the similarity T^-1 A T is exact.
    """
    norm_1 = frobenius_norm(A1)
    weight = frobenius_norm(A0) / norm_1 if norm_1 > 0 else 0.0
    # xGEBAL, scaling only: what scipy.linalg.matrix_balance(permute=False, separate=True)
    # calls and returns as the scaling, without its checks (they cost more than the call).
    _, _, _, scale, info = _DGEBAL(np.abs(A0) + weight * np.abs(A1), scale=1, permute=0)
    if info < 0:
        raise ValueError(f'xGEBAL: illegal value in argument {-info}')
    similarity = scale[None, :] / scale[:, None]
    return A0 * similarity, A1 * similarity


def _gain_scale(norm_0, norm_1):
    """|A0| / |A1| (Frobenius norms), 1 where either is zero."""
    if norm_1 == 0.0:
        return 1.0
    return norm_0 / norm_1 if norm_0 > 0.0 else 1.0


def _round_off_levels(degree, norm_0, norm_1):
    """Norm below which coefficient M_k of a degree-``degree`` factor is round-off."""
    return [ROUND_OFF * norm_0 ** (degree - k) * norm_1**k for k in range(degree + 1)]


def _region_key(region):
    """A cache key of the region that tells -0.0 from 0.0: they compare (and hash) equal but
    name their factors apart (and their shifted identities differ in the zeros' signs)."""
    if region.extra:
        return (region, repr(region))
    return (
        region,
        *(math.copysign(1.0, v) for v in (region.alpha, region.xi, region.omega) if v is not None),
    )


def _factors(region):
    """The region's map factors, built once per region (they are pure functions of it)."""
    key = _region_key(region)
    try:
        return _FACTORS[key]
    except KeyError:
        factors = _FACTORS[key] = tuple(guardian_factors(region))
        if len(_FACTORS) > _FACTOR_CACHE_SIZE:
            del _FACTORS[next(iter(_FACTORS))]
        return factors
    except TypeError:  # a region with an unhashable extra part
        return tuple(guardian_factors(region))


def _guarding_factors(region):
    """The factors whose zeros can end a guarded interval: all but those that vanish only at
    a point outside the region's closure (e.g. det(A) when alpha < 0, det(A - omega I)
    beside a damping cone).

    From r0, where every pole is inside, a pole reaches such a point only after crossing the
    boundary, at a gain nearer to r0 where another factor vanishes (the map vanishes on the
    boundary, and there not at that point); the nearest zero is the same without them.
    """
    key: tuple | None = _region_key(region)
    try:
        return _GUARDING[key]
    except KeyError:
        pass
    except TypeError:  # a region with an unhashable extra part
        key = None
    guarding = tuple(
        factor
        for factor in _factors(region)
        if factor.zero_point is None or not region.margin(np.array([factor.zero_point])) < 0.0
    )
    if key is not None:
        _GUARDING[key] = guarding
        if len(_GUARDING) > _FACTOR_CACHE_SIZE:
            del _GUARDING[next(iter(_GUARDING))]
    return guarding


def _verified(candidates, A0, A1, gain_scale, eigenvalues=None):
    """Verification of candidate roots [(factor, r), ...]: one bool each.

    A candidate is a zero when an eigenvalue of A(r) sits on the factor's zero set: either a
    spectral value of A(r) is zero to VERIFY_TOL, or the factor (the product of its spectral
    values) changes sign across r +/- SIGN_STEP (|r| + gain scale): a simple crossing whose
    root came out of an ill-conditioned pencil less accurately. The eigenvalues of every
    A(r), and then of every A(r +/- step) still needed, come from one pass of LAPACK calls
    (``eigenvalues``: those of every A(r), when already computed).
    """
    if not candidates:
        return []
    gains = [r for _, r in candidates]
    if eigenvalues is None:
        eigenvalues = _spectra((A0, A1, gains))
    verified: list[bool] = []
    # The candidates come factor by factor: each factor checks its own run in one pass.
    start = 0
    while start < len(candidates):
        factor = candidates[start][0]
        end = start + 1
        while end < len(candidates) and candidates[end][0] is factor:
            end += 1
        smallest = factor.smallest_spectral_rows(eigenvalues[start:end])
        verified += (smallest <= VERIFY_TOL).tolist()
        start = end
    doubtful = [k for k, ok in enumerate(verified) if not ok]
    if doubtful:
        at = np.array(gains)[doubtful]
        steps = SIGN_STEP * (np.abs(at) + gain_scale)
        sides = np.stack([at - steps, at + steps], axis=-1)
        side_eigenvalues = _spectra((A0, A1, sides.ravel())).reshape(len(doubtful), 2, -1)
        for k, (below, above) in zip(doubtful, side_eigenvalues, strict=True):
            factor = candidates[k][0]
            signs = _sign_of_product(factor.spectral(below)) * _sign_of_product(
                factor.spectral(above)
            )
            verified[k] = bool(signs < 0)
    return verified


def _sign_of_product(values):
    """Sign of the (real) product of the values, without overflow: multiply unit phases."""
    magnitudes = np.abs(values)
    if np.any(magnitudes == 0.0):
        return 0.0
    return float(np.sign(np.prod(values / magnitudes).real))


def map_zeros(
    A0: npt.NDArray[np.float64], A1: npt.NDArray[np.float64], region: 'Region'
) -> ZeroSet:
    """Verified real zeros of the region's guardian map along A(r) = A0 + r A1.

    Parameters
    ----------
    A0, A1 : array_like, shape (n, n)
        Real matrices; A1 = dA/dr.
    region : Region

    Returns
    -------
    ZeroSet
        Every r at which an eigenvalue of A(r) lies on the zero set of a map factor (a
        region boundary, or for the cone and disk products possibly a point outside the
        region's closure, which the guardian property makes harmless), each labelled with
        the part of the region it belongs to.
    """
    A0, A1 = _checked_family(A0, A1)
    A0, A1, candidates, vanishing, gain_scale = _zero_candidates(A0, A1, _factors(region))
    crossings = [
        Crossing(gain=float(r), part=factor.part, factor=factor.name)
        for (factor, r), ok in zip(
            candidates, _verified(candidates, A0, A1, gain_scale), strict=True
        )
        if ok
    ]
    crossings.sort(key=lambda c: c.gain)
    return ZeroSet(crossings=tuple(crossings), vanishing=tuple(vanishing), gain_scale=gain_scale)


def _zero_candidates(A0, A1, factors):
    """The pencils' real roots of each of ``factors``, not yet verified, and the vanishing
    factors, for a family that passed :func:`_checked_family`.

    Returns ``(A0, A1, candidates, vanishing, gain_scale)``: the balanced family, the list
    of ``(factor, r)`` (factor by factor, each factor's roots ascending), the names of the
    factors that vanish for every r, and |A0| / |A1|.
    """
    A0, A1 = _balanced(A0, A1)
    norm_0, norm_1 = frobenius_norm(A0), frobenius_norm(A1)
    gain_scale = _gain_scale(norm_0, norm_1)
    levels: dict = {}  # round-off levels per degree, shared by the factors of that degree
    polynomials = []
    for factor, coefficients in zip(factors, factor_coefficients(factors, A0, A1), strict=True):
        if factor.degree not in levels:
            levels[factor.degree] = _round_off_levels(factor.degree, norm_0, norm_1)
        polynomials.append((coefficients, levels[factor.degree]))
    table = polynomial_root_table(polynomials)
    vanishing = []
    probes = None
    for k in np.flatnonzero(table.indeterminate).tolist():
        # A singular pencil (0/0 eigenvalues) whose factor is zero at every probe gain
        # vanishes identically: its "roots" are arbitrary and it admits no gain at all.
        if probes is None:
            probes = _spectra((A0, A1, np.array(_PROBES) * gain_scale))
        if all(factors[k].smallest_spectral(eig) <= VERIFY_TOL for eig in probes):
            vanishing.append(k)
    keep = ~np.isin(table.real_owner, vanishing) if vanishing else slice(None)
    candidates = list(
        zip(
            [factors[k] for k in table.real_owner[keep].tolist()],
            table.real[keep].tolist(),
            strict=True,
        )
    )
    return A0, A1, candidates, [factors[k].name for k in vanishing], gain_scale


def _checked_family(A0, A1):
    """A0, A1 as float arrays; ValueError unless both are the same n x n and finite."""
    A0 = np.asarray(A0, dtype=float)
    A1 = np.asarray(A1, dtype=float)
    if A0.ndim != 2 or A0.shape[0] != A0.shape[1] or A0.shape != A1.shape:
        raise ValueError(f'A0 and A1 must be the same n x n, got {A0.shape} and {A1.shape}')
    if not (np.isfinite(A0).all() and np.isfinite(A1).all()):
        raise ValueError('A0 and A1 must be finite')
    return A0, A1


def _nearest_verified(sides, candidates, A0, A1, gain_scale, first=None):
    """Per side (a list of candidate indices, nearest first), the first that verifies.

    The same answer as verifying every candidate and taking the nearest verified one (each
    candidate's verification is its own), checking 1, then 2, 4, ... more per side only
    while that side has none: usually the nearest root of some factor is the zero.
    ``first``: the eigenvalues at the first batch (the nearest candidate of each side that
    has one), when already computed.
    """
    found: list[int | None] = [None] * len(sides)
    queues = [list(side) for side in sides]
    batch = 1
    eigenvalues = first
    while any(found[s] is None and queues[s] for s in range(len(sides))):
        picks = []
        for s, queue in enumerate(queues):
            if found[s] is None:
                picks += [(s, k) for k in queue[:batch]]
                queues[s] = queue[batch:]
        checks = _verified(
            [candidates[k] for _, k in picks], A0, A1, gain_scale, eigenvalues=eigenvalues
        )
        eigenvalues = None
        for (s, k), ok in zip(picks, checks, strict=True):
            if ok and found[s] is None:
                found[s] = k
        batch *= 2
    return found


def guarded_interval(
    A0: npt.NDArray[np.float64], A1: npt.NDArray[np.float64], r0: float, region: 'Region'
) -> tuple[float, float]:
    """Guarded interval (r-, r+) of the gain around r0 (paper Eq. 12, corrected; docs/tuning.md).

    r+ is the smallest zero of the region's guardian map above r0 (+inf if none), r- the
    largest below (-inf if none). For every r in (r-, r+) all eigenvalues of A0 + r A1 lie
    inside the region, and at each finite end one reaches its boundary.

    Raises ValueError if A0 + r0 A1 does not have all its eigenvalues inside the region
    (the interval is then not defined).
    """
    return guarded_interval_with_limits(A0, A1, r0, region)[0]


def guarded_interval_with_limits(
    A0: npt.NDArray[np.float64], A1: npt.NDArray[np.float64], r0: float, region: 'Region'
) -> tuple[tuple[float, float], tuple[str | None, ...]]:
    """:func:`guarded_interval` plus the region part that limits each end.

    Returns ``((r_minus, r_plus), (part_minus, part_plus))``; a part is None for an
    infinite end.
    """
    r0 = float(r0)
    given = _checked_family(A0, A1)
    A0, A1, candidates, _, gain_scale = _zero_candidates(
        given[0], given[1], _guarding_factors(region)
    )
    # The zeros of map_zeros sorted by gain (a stable sort: ties keep the factor order), but
    # only those nearest r0 on each side verified: the interval needs no more.
    gains = [r for _, r in candidates]
    order = sorted(range(len(candidates)), key=gains.__getitem__)
    below = [k for k in reversed(order) if gains[k] < r0]
    above = [k for k in order if gains[k] > r0]
    # The poles at r0 (of the family as given) and at the nearest candidate of each side,
    # in one pass of LAPACK calls.
    nearest = [side[0] for side in (below, above) if side]
    eigenvalues = _spectra((*given, [r0]), (A0, A1, [gains[k] for k in nearest]))
    if not region.contains(eigenvalues[0]):
        raise ValueError(
            f'A0 + r0 A1 at r0 = {r0:g} has eigenvalues outside the region '
            f'({region.describe()}); the guarded interval is only defined from inside'
        )
    lower, upper = _nearest_verified(
        (below, above), candidates, A0, A1, gain_scale, first=eigenvalues[1:]
    )
    interval = (
        -math.inf if lower is None else gains[lower],
        math.inf if upper is None else gains[upper],
    )
    parts = tuple(None if k is None else candidates[k][0].part for k in (lower, upper))
    return interval, parts


def _probe_points(zeros, gain_scale):
    """One gain inside each open segment between consecutive zeros (and the two rays)."""
    if len(zeros) == 0:
        return [0.0]
    step_out = max(gain_scale, abs(zeros[0]), abs(zeros[-1]))
    points = [zeros[0] - step_out]
    points += [0.5 * (lo + hi) for lo, hi in zip(zeros[:-1], zeros[1:], strict=True)]
    points.append(zeros[-1] + step_out)
    return points


def feasible_intervals(
    A0: npt.NDArray[np.float64], A1: npt.NDArray[np.float64], region: 'Region'
) -> list[tuple[float, float]]:
    """All open gain intervals on which every eigenvalue of A0 + r A1 is inside the region.

    The map's zeros cut the real line into segments; on each one membership cannot change
    (guardian property), so one eigenvalue test per segment decides it. Adjacent feasible
    segments stay separate: the zero between them is a gain at which a pole touches the
    boundary. Ends may be -inf / +inf.

    Returns
    -------
    list of (lo, hi) float tuples, sorted; empty if no gain works.
    """
    zeros = map_zeros(A0, A1, region)
    if zeros.vanishing:
        return []
    gains = zeros.gains
    edges = [-math.inf, *gains.tolist(), math.inf]
    intervals = []
    for (lo, hi), probe in zip(
        zip(edges[:-1], edges[1:], strict=True), _probe_points(gains, zeros.gain_scale), strict=True
    ):
        if region.contains(closed_loop_eigenvalues(A0, A1, probe)):
            intervals.append((lo, hi))
    return intervals
