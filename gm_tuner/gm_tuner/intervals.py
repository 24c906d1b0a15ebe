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
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
import scipy.linalg
from numpy.typing import ArrayLike

from .guardian import factor_coefficients
from .norms import frobenius_norm
from .pencil import polynomial_root_table
from .region import DampingCone, Disk, HalfPlane, Region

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
_PART_FACTORS: dict = {}
_GUARDING: dict = {}
_FACTOR_CACHE_SIZE = 256
# Lines remembered by gain_line (a stage's sweeps retraced in another region reuse them).
_LINES: dict = {}
_LINE_CACHE_SIZE = 512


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


def _part_key(part):
    """A cache key of one region part that tells -0.0 from 0.0 (see :func:`_region_key`)."""
    return (type(part), part.value, math.copysign(1.0, part.value))


def _part_factors(part):
    """The map factors of one region part, built once per part (pure functions of it): the
    regions that share a part (a target and the iterative region that relaxes only another
    of its parts) share its factor objects, and so what a :class:`GainLine` knows of them."""
    if not isinstance(part, HalfPlane | DampingCone | Disk):
        return tuple(part.factors())
    key = _part_key(part)
    try:
        return _PART_FACTORS[key]
    except KeyError:
        factors = _PART_FACTORS[key] = tuple(part.factors())
        if len(_PART_FACTORS) > _FACTOR_CACHE_SIZE:
            del _PART_FACTORS[next(iter(_PART_FACTORS))]
        return factors


def _factors(region):
    """The region's map factors (those of its parts in order: :meth:`Region.factors`)."""
    key = _region_key(region)
    try:
        return _FACTORS[key]
    except KeyError:
        factors = _FACTORS[key] = tuple(
            f for part in region.components for f in _part_factors(part)
        )
        if len(_FACTORS) > _FACTOR_CACHE_SIZE:
            del _FACTORS[next(iter(_FACTORS))]
        return factors
    except TypeError:  # a region with an unhashable extra part
        return tuple(f for part in region.components for f in _part_factors(part))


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


def _checked_family(A0, A1):
    """A0, A1 as float arrays; ValueError unless both are the same n x n and finite."""
    A0 = np.asarray(A0, dtype=float)
    A1 = np.asarray(A1, dtype=float)
    if A0.ndim != 2 or A0.shape[0] != A0.shape[1] or A0.shape != A1.shape:
        raise ValueError(f'A0 and A1 must be the same n x n, got {A0.shape} and {A1.shape}')
    if not (np.isfinite(A0).all() and np.isfinite(A1).all()):
        raise ValueError('A0 and A1 must be finite')
    return A0, A1


class GainLine:
    """One family A(r) = A0 + r A1 and what the zero searches along it share.

    The balanced family, each map factor's real pencil roots (and whether it vanishes for
    every r) and each candidate root's verification are pure functions of the family and the
    factor: a line computes each once, for every region asked about it. One update of the
    tuner asks two regions about the same line (the target, for :meth:`feasible_intervals`,
    then the iterative region, whose parts are mostly the target's: :func:`_part_factors`),
    and a failing stage retried in a region that differs in one part retraces its lines.
    The answers are those of :func:`map_zeros`, :func:`guarded_interval_with_limits` and
    :func:`feasible_intervals` (which make a line for one question), number for number.
    """

    def __init__(self, A0: npt.NDArray[np.float64], A1: npt.NDArray[np.float64]) -> None:
        self.A0, self.A1 = _checked_family(A0, A1)
        self._family: tuple | None = None  # balanced A0, A1, gain scale, norms
        self._levels: dict = {}  # round-off levels per degree
        self._probe_spectra: np.ndarray | None = None  # at the vanishing test's probes
        self._roots: dict = {}  # id(factor) -> (factor, real roots ascending, vanishing)
        self._checks: dict = {}  # (id(factor), r) -> verified

    def _balanced_family(self):
        if self._family is None:
            A0, A1 = _balanced(self.A0, self.A1)
            norm_0, norm_1 = frobenius_norm(A0), frobenius_norm(A1)
            self._family = (A0, A1, _gain_scale(norm_0, norm_1), norm_0, norm_1)
        return self._family

    @property
    def gain_scale(self) -> float:
        """|A0| / |A1| after balancing: the natural size of r for this gain."""
        return self._balanced_family()[2]

    def _solve(self, factors):
        """Roots and vanishing flags of the factors not yet solved (one root table)."""
        missing = list({id(f): f for f in factors if id(f) not in self._roots}.values())
        if not missing:
            return
        A0, A1, gain_scale, norm_0, norm_1 = self._balanced_family()
        polynomials = []
        for factor, coefficients in zip(missing, factor_coefficients(missing, A0, A1), strict=True):
            if factor.degree not in self._levels:
                self._levels[factor.degree] = _round_off_levels(factor.degree, norm_0, norm_1)
            polynomials.append((coefficients, self._levels[factor.degree]))
        table = polynomial_root_table(polynomials)
        ends = np.searchsorted(table.real_owner, np.arange(len(missing) + 1), 'left').tolist()
        for k, factor in enumerate(missing):
            # A singular pencil (0/0 eigenvalues) whose factor is zero at every probe gain
            # vanishes identically: its "roots" are arbitrary and it admits no gain at all.
            vanishing = False
            if table.indeterminate[k]:
                if self._probe_spectra is None:
                    self._probe_spectra = _spectra((A0, A1, np.array(_PROBES) * gain_scale))
                probes = self._probe_spectra
                vanishing = all(factor.smallest_spectral(eig) <= VERIFY_TOL for eig in probes)
            roots = table.real[ends[k] : ends[k + 1]].tolist()
            self._roots[id(factor)] = (factor, roots, vanishing)

    def prepare(self, regions: Sequence[Region], guarded: Sequence[Region] = ()) -> None:
        """Solve at once the factors that :meth:`map_zeros` / :meth:`feasible_intervals` of
        ``regions`` and :meth:`guarded_interval_with_limits` in ``guarded`` will need: one
        root table for all (its pencils stacked by size), the roots those calls then find."""
        factors = [f for region in regions for f in _factors(region)]
        factors += [f for region in guarded for f in _guarding_factors(region)]
        self._solve(factors)

    def candidates(self, factors: Sequence) -> tuple[list, list[str]]:
        """The pencils' real roots of each of ``factors``, not yet verified: ``[(factor, r),
        ...]`` factor by factor, each factor's ascending, without those of the factors that
        vanish for every r, and the names of those."""
        self._solve(factors)
        candidates, vanishing = [], []
        for factor in factors:
            _, roots, vanishes = self._roots[id(factor)]
            if vanishes:
                vanishing.append(factor.name)
            else:
                candidates += [(factor, r) for r in roots]
        return candidates, vanishing

    def verified(self, candidates: Sequence) -> list[bool]:
        """:func:`_verified` of each candidate ``(factor, r)``, each checked once for the line."""
        checks = self._checks
        keys = [(id(factor), r) for factor, r in candidates]
        missing = [k for k, key in enumerate(keys) if key not in checks]
        if missing:
            A0, A1, gain_scale = self._balanced_family()[:3]
            results = _verified([candidates[k] for k in missing], A0, A1, gain_scale)
            for k, ok in zip(missing, results, strict=True):
                checks[keys[k]] = ok
        return [checks[key] for key in keys]

    def map_zeros(self, region: Region) -> 'ZeroSet':
        """:func:`map_zeros` along this line."""
        candidates, vanishing = self.candidates(_factors(region))
        crossings = [
            Crossing(gain=float(r), part=factor.part, factor=factor.name)
            for (factor, r), ok in zip(candidates, self.verified(candidates), strict=True)
            if ok
        ]
        crossings.sort(key=lambda c: c.gain)
        return ZeroSet(
            crossings=tuple(crossings), vanishing=tuple(vanishing), gain_scale=self.gain_scale
        )

    def _nearest_verified(self, sides, candidates):
        """Per side (a list of candidate indices, nearest first), the first that verifies.

        The same answer as verifying every candidate and taking the nearest verified one
        (each candidate's verification is its own), checking 1, then 2, 4, ... more per side
        only while that side has none: usually the nearest root of some factor is the zero.
        """
        found: list[int | None] = [None] * len(sides)
        queues = [list(side) for side in sides]
        batch = 1
        while any(found[s] is None and queues[s] for s in range(len(sides))):
            picks = []
            for s, queue in enumerate(queues):
                if found[s] is None:
                    picks += [(s, k) for k in queue[:batch]]
                    queues[s] = queue[batch:]
            checks = self.verified([candidates[k] for _, k in picks])
            for (s, k), ok in zip(picks, checks, strict=True):
                if ok and found[s] is None:
                    found[s] = k
            batch *= 2
        return found

    def guarded_interval_with_limits(
        self, r0: float, region: Region
    ) -> tuple[tuple[float, float], tuple[str | None, ...]]:
        """:func:`guarded_interval_with_limits` along this line."""
        r0 = float(r0)
        candidates, _ = self.candidates(_guarding_factors(region))
        # The zeros of map_zeros sorted by gain (a stable sort: ties keep the factor order),
        # but only those nearest r0 on each side verified: the interval needs no more.
        gains = [r for _, r in candidates]
        order = sorted(range(len(candidates)), key=gains.__getitem__)
        below = [k for k in reversed(order) if gains[k] < r0]
        above = [k for k in order if gains[k] > r0]
        if not region.contains(_spectra((self.A0, self.A1, [r0]))[0]):
            raise ValueError(
                f'A0 + r0 A1 at r0 = {r0:g} has eigenvalues outside the region '
                f'({region.describe()}); the guarded interval is only defined from inside'
            )
        lower, upper = self._nearest_verified((below, above), candidates)
        interval = (
            -math.inf if lower is None else gains[lower],
            math.inf if upper is None else gains[upper],
        )
        parts = tuple(None if k is None else candidates[k][0].part for k in (lower, upper))
        return interval, parts

    def feasible_intervals(self, region: Region) -> list[tuple[float, float]]:
        """:func:`feasible_intervals` along this line."""
        zeros = self.map_zeros(region)
        if zeros.vanishing:
            return []
        gains = zeros.gains
        edges = [-math.inf, *gains.tolist(), math.inf]
        # One eigenvalue test per segment, all segments' matrices in one call.
        probes = np.array(_probe_points(gains, zeros.gain_scale), dtype=float)
        inside = np.atleast_1d(
            region.contains(closed_loop_eigenvalues(self.A0, self.A1, probes))
        ).tolist()
        return [
            (lo, hi)
            for lo, hi, feasible in zip(edges[:-1], edges[1:], inside, strict=True)
            if feasible
        ]


def gain_line(A0: npt.NDArray[np.float64], A1: npt.NDArray[np.float64]) -> GainLine:
    """The :class:`GainLine` of A0 + r A1, the same object for the same numbers while it is
    among the last _LINE_CACHE_SIZE asked for: the tuner meets a line again when a stage is
    retried from the same start in a region that its early sweeps do not see (the iterative
    region does not depend on a target part the poles do not yet meet)."""
    A0, A1 = _checked_family(A0, A1)
    key = (A0.shape, A0.tobytes(), A1.tobytes())
    line = _LINES.pop(key, None)
    if line is None:
        line = GainLine(A0.copy(), A1.copy())  # its own numbers, whatever the caller does
        if len(_LINES) >= _LINE_CACHE_SIZE:
            del _LINES[next(iter(_LINES))]
    _LINES[key] = line  # most recently used last
    return line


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
    return GainLine(A0, A1).map_zeros(region)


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
    return GainLine(A0, A1).guarded_interval_with_limits(r0, region)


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
    return GainLine(A0, A1).feasible_intervals(region)
