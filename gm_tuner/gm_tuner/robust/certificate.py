"""Guarded intervals of one uncertainty multiplier for fixed gains (issue 13, item 1).

The largest interval (k-, k+) around the nominal k = 1 on which every closed-loop pole lies
strictly inside a region (:class:`gm_tuner.region.Region`), and at each finite end the pole
that reaches the boundary first. Two methods, after the two linearizations of
:mod:`.multipliers`:

- ``exact`` (nominal-trim): A(t) = A0 + t A1 with t = k or 1 / k, so each guardian-map
  factor is a polynomial in t and its zeros are the real eigenvalues of a pencil
  (:func:`gm_tuner.intervals.guarded_interval_with_limits`, the same code as for gains);
- ``chebyshev`` (retrimmed): each factor, det M(A(k)) computed as the product of its
  spectral values, is smooth in k; its first zero on each side of 1 is found by
  :func:`.chebyshev.first_zero`, which checks its interpolation error and refines a sign
  change by Brent's method. Beyond the last k at which the perturbed vehicle has a level
  trim the family is undefined: that end is reported with reason 'trim'.

Both are checked by eigenvalues: just inside each end all poles are in the region, just
outside they are not (:attr:`End.checked`), and by :func:`scan`, a dense grid of
eigenvalue computations over the search range.
"""

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
from hsv_controller.gains import Gains
from hsv_sim.dynamics import Model
from hsv_sim.trim import TrimError

from ..defaults import DEFAULT_RANGE
from ..guardian import guardian_factors
from ..intervals import guarded_interval_with_limits, map_zeros
from ..region import Region
from .chebyshev import first_zero
from .multipliers import (
    RECIPROCAL,
    ClosedLoopFamily,
    MultiplierError,
    check_range,
    to_multiplier,
    to_variable,
)

# Relative offset of the eigenvalue checks just inside / outside an end.
END_CHECK = 1e-6
TRIM_BOUNDARY_TOL = 1e-9  # relative, bisection for the last k with a level trim


@dataclasses.dataclass(frozen=True)
class End:
    """One end of a guarded interval.

    value: the multiplier at the end (+-inf, or the range end, if no crossing);
    reason: 'crossing' (a pole reaches the region boundary), 'range' (none within the
        search range), 'trim' (no level trim beyond; retrimmed only), 'unbounded' (exact
        method: no crossing for any k > 0);
    part: the region part the pole crosses ('alpha', 'xi', 'omega');
    pole: the crossing pole (rad/s, upper half plane of a pair), its natural frequency
        (rad/s) and damping ratio (-);
    checked: eigenvalues just inside the end are all inside the region and just outside
        not (None where there is no crossing).
    """

    value: float
    reason: str
    part: str | None = None
    pole: complex | None = None
    frequency: float | None = None
    damping: float | None = None
    checked: bool | None = None

    def as_dict(self) -> dict[str, Any]:
        pole = None if self.pole is None else [self.pole.real, self.pole.imag]
        return {**dataclasses.asdict(self), 'pole': pole}


@dataclasses.dataclass(frozen=True)
class Certificate:
    """The guarded interval of one multiplier (see the module doc)."""

    multiplier: str
    method: str
    linearization: str
    region: Region
    lower: End
    upper: End
    search_range: tuple
    model: str
    evaluations: int = 0

    @property
    def interval(self) -> tuple[float, float]:
        return (self.lower.value, self.upper.value)

    def contains(self, k: float) -> bool:
        return self.lower.value < k < self.upper.value

    def as_dict(self) -> dict[str, Any]:
        return {
            'multiplier': self.multiplier,
            'method': self.method,
            'linearization': self.linearization,
            'region': self.region.as_dict(),
            'region_text': self.region.describe(),
            'interval': list(self.interval),
            'lower': self.lower.as_dict(),
            'upper': self.upper.as_dict(),
            'search_range': list(self.search_range),
            'model': self.model,
            'evaluations': self.evaluations,
        }


def boundary_pole(eigenvalues: npt.NDArray[np.complex128], region: Region, part: Any) -> complex:
    """The eigenvalue nearest to the boundary of ``part`` (upper half plane of a pair)."""
    eigenvalues = np.asarray(eigenvalues, dtype=complex)
    # ``part`` is one the region has (the one whose boundary a factor of its map crossed).
    if part == 'alpha':
        assert region.alpha is not None
        distance = np.abs(eigenvalues.real - region.alpha)
    elif part == 'xi':
        assert region.xi is not None
        distance = np.abs(-eigenvalues.real - region.xi * np.abs(eigenvalues))
    else:
        assert region.omega is not None
        distance = np.abs(np.abs(eigenvalues) - region.omega)
    pole = complex(eigenvalues[np.argmin(distance + 1e-12 * (eigenvalues.imag < 0))])
    return complex(pole.real, abs(pole.imag))


def _crossing_end(family, name, region, k, part, inward):
    """End at multiplier k where ``part`` is crossed; inward = +1 if the interval is above k."""
    pole = boundary_pole(family.eigenvalues({name: k}), region, part)
    step = END_CHECK * max(1.0, abs(k))
    inside = region.contains(family.eigenvalues({name: k + inward * step}))
    try:
        outside = not region.contains(family.eigenvalues({name: k - inward * step}))
    except TrimError:
        outside = True  # the vehicle has no trim there: not in the region either
    frequency = abs(pole)
    damping = -pole.real / frequency if frequency > 0.0 else 1.0
    return End(k, 'crossing', part, pole, frequency, damping, bool(inside and outside))


def _check_nominal(family, region):
    eigenvalues = family.eigenvalues({})
    if not region.contains(eigenvalues):
        raise MultiplierError(
            f'the nominal closed loop has poles outside the region ({region.describe()}): '
            f'{np.round(np.sort_complex(eigenvalues), 4).tolist()}; no interval around 1'
        )


def exact_interval(
    family: ClosedLoopFamily,
    name: str,
    region: Region,
    search_range: tuple[float, float] = DEFAULT_RANGE,
) -> 'Certificate':
    """Guarded interval of ``name`` on the nominal-trim family, from pencil eigenvalues.

    The interval itself is exact over all k (> 0 for the reciprocal multipliers), not
    clipped to ``search_range`` (used only to say whether an end lies beyond it).
    """
    search_range = check_range(name, *search_range)
    _check_nominal(family, region)
    A0, A1 = family.affine(name)
    (t_minus, t_plus), (part_minus, part_plus) = guarded_interval_with_limits(A0, A1, 1.0, region)
    # Each end of the t interval as (t, part); an end at k <= 0 (or k = inf) is no end.
    if name in RECIPROCAL:
        lower = (t_plus, part_plus) if math.isfinite(t_plus) else (math.inf, None)
        upper = (t_minus, part_minus) if t_minus > 0.0 else (0.0, None)
    else:
        lower = (t_minus, part_minus) if t_minus > 0.0 else (0.0, None)
        upper = (t_plus, part_plus)
    ends = []
    for (t, part), inward, unbounded in ((lower, 1.0, 0.0), (upper, -1.0, math.inf)):
        if part is None:
            ends.append(End(unbounded, 'unbounded'))
        else:
            k = to_multiplier(name, t)
            ends.append(_crossing_end(family, name, region, k, part, inward))
    return Certificate(
        name, 'exact', 'nominal-trim', region, ends[0], ends[1], search_range, family.describe()
    )


def factor_values(
    eigenvalues: npt.NDArray[np.complex128], factors: Sequence[Any], scale: float
) -> npt.NDArray[np.float64]:
    """Each guardian-map factor as the product of its spectral values, scaled by ``scale``
    (rad/s) per eigenvalue power so that the products stay within floating-point range."""
    values = []
    for factor in factors:
        spectral = factor.spectral(eigenvalues) / scale**factor.degree
        values.append(float(np.prod(spectral).real))
    return np.array(values)


def _last_trim(family, name, low_ok, high_bad):
    """Bisect for the boundary of level-trim existence between k = low_ok and high_bad."""
    while abs(high_bad - low_ok) > TRIM_BOUNDARY_TOL * max(1.0, abs(low_ok)):
        middle = 0.5 * (low_ok + high_bad)
        try:
            family.linear_plant({name: middle})
            low_ok = middle
        except TrimError:
            high_bad = middle
    return low_ok


def chebyshev_interval(
    family: ClosedLoopFamily,
    name: str,
    region: Region,
    search_range: tuple[float, float] = DEFAULT_RANGE,
) -> 'Certificate':
    """Guarded interval of ``name`` on ``family`` (any linearization) within search_range."""
    search_range = check_range(name, *search_range)
    _check_nominal(family, region)
    factors = guardian_factors(region)
    scale = float(np.max(np.abs(family.eigenvalues({}))))
    evaluations, failed = 0, []

    def values(k: float) -> npt.NDArray[np.float64]:
        nonlocal evaluations
        evaluations += 1
        try:
            return factor_values(family.eigenvalues({name: k}), factors, scale)
        except TrimError:
            failed.append(k)
            raise

    ends = []
    for limit, inward in ((search_range[0], 1.0), (search_range[1], -1.0)):
        reason, search = 'range', None
        while search is None:
            try:
                values(limit)
                search = first_zero(values, 1.0, limit)
            except TrimError:
                # No level trim at the limit (or at a point the search reached): the
                # family ends at the trim boundary between 1 and there.
                limit, reason = _last_trim(family, name, 1.0, failed[-1]), 'trim'
        if search.zero is None:
            ends.append(End(limit, reason))
        else:
            assert search.component is not None  # set with the zero
            part = factors[search.component].part
            ends.append(_crossing_end(family, name, region, search.zero, part, inward))
    return Certificate(
        name,
        'chebyshev',
        family.linearization,
        region,
        ends[0],
        ends[1],
        search_range,
        family.describe(),
        evaluations,
    )


def certificate(
    family: ClosedLoopFamily,
    name: str,
    region: Region,
    search_range: tuple[float, float] = DEFAULT_RANGE,
) -> 'Certificate':
    """The interval of ``name`` within ``search_range``, one meaning for both linearizations:
    exact for the nominal-trim family, Chebyshev otherwise; an end beyond the range is the
    range's end, reason 'range' (the exact interval over all k is :func:`exact_interval`)."""
    if family.linearization == 'nominal-trim':
        return within_range(exact_interval(family, name, region, search_range))
    return chebyshev_interval(family, name, region, search_range)


def within_range(c: 'Certificate') -> 'Certificate':
    """Certificate ``c`` with each end beyond its search range replaced by that range's end,
    reason 'range' (no crossing inside the range), as the Chebyshev search reports it."""
    low, high = c.search_range
    lower = c.lower if c.lower.value >= low else End(low, 'range')
    upper = c.upper if c.upper.value <= high else End(high, 'range')
    return dataclasses.replace(c, lower=lower, upper=upper)


@dataclasses.dataclass(frozen=True)
class Scan:
    """A dense eigenvalue scan of the region membership over a grid of the multiplier.

    grid: the k values; inside: membership at each; interval: (last inside, first outside)
    grid points bracketing each end of the run of inside points that contains k nearest 1
    (None for an end at the grid's end); changes: grid cells [k_i, k_i+1] where membership
    changes.
    """

    grid: np.ndarray
    inside: np.ndarray
    lower_bracket: tuple | None
    upper_bracket: tuple | None
    changes: tuple


def scan(
    family: ClosedLoopFamily,
    name: str,
    region: Region,
    search_range: tuple[float, float] = DEFAULT_RANGE,
    points: int = 10_000,
) -> 'Scan':
    """Region membership of the poles at ``points`` multipliers spaced evenly in the range.

    For the nominal-trim family all matrices come from its affine form (one stacked
    eigenvalue call); for the retrimmed one each point is trimmed and linearized (a point
    without a level trim counts as outside).
    """
    low, high = check_range(name, *search_range)
    grid = np.linspace(low, high, int(points))
    if family.linearization == 'nominal-trim':
        A0, A1 = family.affine(name)
        t = np.array([to_variable(name, k) for k in grid])
        inside = region.contains(np.linalg.eigvals(A0 + t[:, None, None] * A1))
    else:
        inside = np.zeros(grid.size, dtype=bool)
        for i, k in enumerate(grid):
            try:
                inside[i] = region.contains(family.eigenvalues({name: k}))
            except TrimError:
                inside[i] = False
    inside = np.asarray(inside, dtype=bool)
    changes = tuple(
        (float(grid[i]), float(grid[i + 1])) for i in np.flatnonzero(inside[1:] != inside[:-1])
    )
    nominal = int(np.argmin(np.abs(grid - 1.0)))
    below = [c for c in changes if c[1] <= grid[nominal]]
    above = [c for c in changes if c[0] >= grid[nominal]]
    return Scan(
        grid=grid,
        inside=inside,
        lower_bracket=below[-1] if below else None,
        upper_bracket=above[0] if above else None,
        changes=changes,
    )


def zeros_in_range(
    family: ClosedLoopFamily, name: str, region: Region, search_range: tuple[float, float]
) -> list[float]:
    """Every multiplier in the range where a guardian-map factor vanishes (exact method)."""
    A0, A1 = family.affine(name)
    low, high = search_range
    ks = [to_multiplier(name, t) for t in map_zeros(A0, A1, region).gains if t != 0.0]
    return sorted(k for k in ks if low <= k <= high)


def agrees_with_scan(
    cert: 'Certificate', grid_scan: 'Scan', exact_zeros: Sequence[float] | None = None
) -> bool:
    """True if each end of ``cert`` lies in the scan's bracketing cell (or both find no end
    in the range) and, if given, every scan change cell holds one of ``exact_zeros``."""

    def end_agrees(end: End, bracket: tuple[float, float] | None) -> bool:
        low, high = cert.search_range
        if bracket is None:
            return end.reason != 'crossing' or not low <= end.value <= high
        return end.reason == 'crossing' and bracket[0] <= end.value <= bracket[1]

    ok = end_agrees(cert.lower, grid_scan.lower_bracket) and end_agrees(
        cert.upper, grid_scan.upper_bracket
    )
    if exact_zeros is not None:
        zeros = np.asarray(exact_zeros)
        ok = ok and all(np.any((zeros >= a) & (zeros <= b)) for a, b in grid_scan.changes)
    return ok


def interval_table(
    gains: Gains,
    region: Region,
    names: Sequence[str],
    linearizations: Sequence[str] = ('nominal-trim', 'retrimmed'),
    **kw: Any,
) -> dict[tuple[str, str], 'Certificate']:
    """Certificates of every multiplier in ``names`` for both linearizations."""
    families = {lin: ClosedLoopFamily(gains, lin) for lin in linearizations}
    return {
        (name, lin): certificate(families[lin], name, region, **kw)
        for name in names
        for lin in linearizations
    }


# Nonlinear check of a stability end: the outcome of the scenario just inside and beyond.
NONLINEAR_OFFSET = 0.05  # relative distance from the end
NONLINEAR_DURATION = 200.0  # s
SETTLED_PITCH_RATE = 1e-3  # rad/s: max |q| over the last 20 s of a converged run
_TAIL = 20.0  # s


def nonlinear_outcome(history_q: npt.NDArray[np.float64], completed: bool, period: float) -> str:
    """'left the envelope', 'converged' (|q| < SETTLED_PITCH_RATE over the last 20 s and
    decaying) or 'oscillating' (bounded, not decaying: a limit cycle of the limited loop)."""
    if not completed:
        return 'left the envelope'
    tail = int(round(_TAIL / period))
    last, before = np.max(np.abs(history_q[-tail:])), np.max(np.abs(history_q[-2 * tail : -tail]))
    return 'converged' if last < SETTLED_PITCH_RATE and last <= before else 'oscillating'


def nonlinear_check(
    gains: Gains,
    name: str,
    end: float,
    inward: float,
    offset: float = NONLINEAR_OFFSET,
    duration: float = NONLINEAR_DURATION,
) -> dict[str, dict[str, Any]]:
    """Run the altitude-velocity scenario at k = end (1 + inward offset) and end (1 - inward
    offset) (inward = +1 if the interval lies above ``end``); returns {label: outcome}."""
    from hsv_controller.batch import simulate_batch
    from hsv_controller.scenarios import scenario

    from .multipliers import uncertainty

    values = {'inside': end * (1.0 + inward * offset), 'beyond': end * (1.0 - inward * offset)}
    result = simulate_batch(
        scenario('altitude-velocity').with_duration(duration),
        [uncertainty({name: k}) for k in values.values()],
        gains=gains,
        record=True,
    )
    assert result.history is not None  # recorded (record=True)
    outcomes = {}
    for i, (label, k) in enumerate(values.items()):
        # mutants: equivalent Add -> Sub (one sample fewer: the verdict's 20 s windows shift)
        samples = int(round(result.end_time[i] / result.period)) + 1
        q = result.history['x'][i, :samples, 2]
        outcomes[label] = {
            'multiplier': k,
            'outcome': nonlinear_outcome(q, bool(result.completed[i]), result.period),
            'stop_time': None if result.completed[i] else float(result.stop_time[i]),
        }
    return outcomes


def json_safe(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None (strict JSON)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {key: json_safe(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(item) for item in value]
    return value


def gains_certificate(
    gains: Gains,
    regions: Mapping[str, Region] | None = None,
    condition: Any = None,
    model: Model | None = None,
    search_range: tuple[float, float] = DEFAULT_RANGE,
) -> dict[str, Any]:
    """The exact (nominal-trim) intervals of all nine multipliers for ``gains`` in each region.

    regions: {label: Region}, default stability (Re s < 0) and performance (the tuner's
    outer region). Returns a JSON-ready dict (non-finite ends as +-inf; see json_safe).
    """
    from ..presets import OUTER_REGION
    from ..region import Region
    from .multipliers import MULTIPLIER_NAMES

    regions = regions or {'stability': Region(alpha=0.0), 'performance': OUTER_REGION}
    family = ClosedLoopFamily(gains, 'nominal-trim', condition, model)
    report: dict[str, Any] = {
        'gains': gains.as_dict(),
        'linearization': 'nominal-trim',
        'model': family.describe(),
        'regions': {},
    }
    for label, region in regions.items():
        entry = {'region': region.as_dict(), 'region_text': region.describe()}
        try:
            entry['intervals'] = {
                name: exact_interval(family, name, region, search_range).as_dict()
                for name in MULTIPLIER_NAMES
            }
        except MultiplierError as exc:  # the nominal loop is outside this region
            entry['error'] = str(exc)
        report['regions'][label] = entry
    return report
