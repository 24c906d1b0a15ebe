"""Guarded domains of fixed gains over the flight envelope (docs/scheduling.md).

For a set of gains and the tuner's regions (the stages of a preset with a region, each
with its own closed-loop model), the *guarded domain* is the part of the (V, h) envelope
where every stage keeps all its closed-loop poles strictly inside its region. At a flight
condition s the closed loop of stage k is A_k(s) (trim, linearization, control law), and its
guardian map nu_k(s) = prod_f det(M_f(A_k(s))) (:mod:`gm_tuner.guardian`) vanishes exactly
where a pole crosses the region's boundary. Along a line of constant h (parameter V) or
constant V (parameter h) the factors det(M_f(A_k(s))) are smooth but not polynomial in s, so
the first zero met going either way from a point whose poles are inside is located with
:func:`gm_tuner.robust.chebyshev.first_zero` (the robustness analysis's zero search: piecewise
Chebyshev interpolants with a checked error, no sign change skipped, refined by Brent's
method). Inside the region no factor vanishes, so that first zero is where the guarded
segment through the point ends; the eigenvalues just inside and just outside it are checked
(inside, then outside; a touch without a crossing continues the search past it). Along a
line every grid point whose poles are inside seeds its segment (points already inside one
are skipped), so the segments are those of the whole line at the grid's points.

A line is cut into its trimmed runs (the grid points that trim, extended to the trim boundary
by bisection), since the map has no meaning where the vehicle has no trim.
"""

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
from hsv_controller.closed_loop import acting_integrators, closed_loop
from hsv_controller.gains import Gains
from hsv_sim.dynamics import Model
from hsv_sim.linearize import linearize
from hsv_sim.trim_map import TRIMMED, TrimMap, classify, serial_map

from .guardian import MapFactor, factor_coefficients, guardian_factors
from .presets import Preset, stage_label
from .region import Region
from .robust.chebyshev import first_zero
from .stages import SharedPlants, stage_for

BOUNDARY_RTOL = 1e-6  # relative width to which a trim boundary is bisected
# Relative interpolation error required along a line: the factors carry the round-off of the
# trim's Newton polish and of the closed loop, ~1e-9 relative, so 1e-9 is not reachable.
LINE_TOLERANCE = 1e-7
MAX_TOUCHES = 8  # zeros without a crossing passed on one side before giving up
SIDE_STEP = 1e-6  # relative step to each side of a zero where the eigenvalues are checked


@dataclasses.dataclass(frozen=True)
class ConditionLoops:
    """The tuner's closed loops at one flight condition: (name, Stage, Region) per stage."""

    speed: float
    altitude: float
    loops: tuple
    # The plants the stages were built on (None: not known), for more closed loops there.
    plants: SharedPlants | None = dataclasses.field(default=None, compare=False, repr=False)

    def margin(self, gains: Gains) -> float:
        """Smallest margin of any stage's poles to its region (rad/s, > 0: all inside)."""
        return min(region.margin(stage.poles(gains)) for _, stage, region in self.loops)

    def failing(self, gains: Gains) -> list[str]:
        """Names of the stages with a pole outside its region."""
        return [
            name for name, stage, region in self.loops if not region.contains(stage.poles(gains))
        ]

    def inside(self, gains: Gains) -> bool:
        return self.margin(gains) > 0.0

    def map_factors(self, gains: Gains) -> npt.NDArray[np.float64]:
        """Every determinant factor of every stage's guardian map at ``gains`` (array)."""
        return np.concatenate(
            [
                factor_values(_factors_of(region), stage.matrix(gains))
                for _, stage, region in self.loops
            ]
        )


_FACTORS: dict = {}  # region key -> its guardian-map factors (a region is immutable)


def _factors_of(region: Region) -> list[MapFactor]:
    """``guardian_factors(region)``, made once per region."""
    # The signs of the values in the key: -0.0 equals 0.0, but their factors' zeros differ.
    key = (region, tuple(math.copysign(1.0, part.value) for part in region.components))
    if key not in _FACTORS:
        if len(_FACTORS) >= 256:
            _FACTORS.clear()
        _FACTORS[key] = guardian_factors(region)
    return _FACTORS[key]


def factor_values(factors: Sequence[MapFactor], matrix: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """``[factor.value(matrix) for factor in factors]`` (det(M(A)) of each factor at A), the
    same numbers: every M(A) from one :func:`gm_tuner.guardian.factor_coefficients` call
    (the bialternate products of all the factors in one stack, those they share once), the
    determinants of the matrices of one size in one stacked call (LAPACK factors each
    matrix of a stack as it factors one alone)."""
    a = np.asarray(matrix, dtype=float)
    values = np.ones(len(factors))  # an empty M (a pair factor of one pole) has det 1
    by_shape: dict[tuple[int, ...], list[int]] = {}
    coefficients = [c[0] for c in factor_coefficients(factors, a, np.zeros_like(a))]
    for k, m in enumerate(coefficients):
        if m.size:
            by_shape.setdefault(m.shape, []).append(k)
    for indices in by_shape.values():
        stack = np.array([coefficients[k] for k in indices])
        values[indices] = np.real(np.linalg.det(stack))
    return values


def condition_loops(
    speed: float,
    altitude: float,
    preset: Preset,
    model: Model | None = None,
    elevator_limits: tuple[float, float] | None = None,
) -> ConditionLoops | None:
    """:class:`ConditionLoops` at (V, h), or None where the vehicle has no trim.

    ``elevator_limits`` (rad) defaults to no elevator limit (the trim alone decides).
    """
    linear_model = linear_model_at(speed, altitude, model, elevator_limits)
    return None if linear_model is None else loops_of(linear_model, speed, altitude, preset)


def linear_model_at(
    speed: float,
    altitude: float,
    model: Model | None = None,
    elevator_limits: tuple[float, float] | None = None,
) -> Any:
    """The linear model at the trim of (V, h), or None without trim (the elevator within
    ``elevator_limits``, default no limit)."""
    limits = elevator_limits or (-math.inf, math.inf)
    point, _ = classify(speed, altitude, limits, model or Model())
    return None if point is None else linearize(point)


def loops_of(linear_model: Any, speed: float, altitude: float, preset: Preset) -> ConditionLoops:
    """:class:`ConditionLoops` of ``preset``'s stages on ``linear_model`` (the trim of V, h)."""
    # The stages share the model's plants and the closed loops they read alike.
    plants = SharedPlants(linear_model)
    loops = tuple(
        (
            stage_label(spec, preset.stages),
            stage_for(linear_model, spec.stage, spec.gain_names, plants=plants),
            spec.region,
        )
        for spec in preset.stages
        if spec.region is not None
    )
    return ConditionLoops(float(speed), float(altitude), loops, plants)


@dataclasses.dataclass(frozen=True)
class LineDomain:
    """The guarded part of one line of the envelope.

    axis: 'V' (the line of constant h, parameter V, m/s) or 'h' (constant V, parameter h, m);
    fixed: the other coordinate; runs: trimmed intervals of the parameter; zeros: the
    guardian-map zeros that end guarded segments; segments: (low, high, True) guarded
    segments (an end without a zero is a run end); error: largest relative checked
    interpolation error; samples: closed-loop evaluations.
    """

    axis: str
    fixed: float
    runs: tuple
    zeros: tuple
    segments: tuple
    error: float
    samples: int

    def inside(self, value: float) -> bool:
        """True if ``value`` of the parameter lies in a guarded segment and is not a zero."""
        if value in self.zeros:
            return False
        return any(low <= value <= high and ok for low, high, ok in self.segments)

    def as_dict(self) -> dict[str, Any]:
        return {
            'axis': self.axis,
            'fixed': self.fixed,
            'runs': [list(run) for run in self.runs],
            'zeros': list(self.zeros),
            'segments': [{'low': lo, 'high': hi, 'inside': ok} for lo, hi, ok in self.segments],
            'interpolation_error': self.error,
            'samples': self.samples,
        }


def _point(axis: str, fixed: float, value: float) -> tuple[float, float]:
    return (value, fixed) if axis == 'V' else (fixed, value)


def _trim_boundary(axis, fixed, inside, outside, model, limits):
    """Bisect between a trimmed and an untrimmed parameter value; returns the trimmed end."""
    tolerance = BOUNDARY_RTOL * abs(outside - inside)
    while abs(outside - inside) > tolerance:
        middle = 0.5 * (inside + outside)
        point, _ = classify(*_point(axis, fixed, middle), limits, model)
        if point is None:
            outside = middle
        else:
            inside = middle
    return inside


def trimmed_runs(
    axis: str,
    fixed: float,
    values: npt.NDArray[np.float64],
    trimmed: Sequence[bool] | npt.NDArray[np.bool_],
    model: Model | None = None,
    elevator_limits: tuple[float, float] | None = None,
) -> list[tuple[float, float]]:
    """Intervals of the parameter where the line trims: grid runs extended to the boundary."""
    model = model or Model()
    limits = elevator_limits or (-math.inf, math.inf)
    runs = []
    index = 0
    count = len(values)
    while index < count:
        if not trimmed[index]:
            index += 1
            continue
        start = index
        while index + 1 < count and trimmed[index + 1]:
            index += 1
        low, high = float(values[start]), float(values[index])
        if start > 0:
            low = _trim_boundary(axis, fixed, low, float(values[start - 1]), model, limits)
        if index + 1 < count:
            high = _trim_boundary(axis, fixed, high, float(values[index + 1]), model, limits)
        runs.append((low, high))
        index += 1
    return runs


@dataclasses.dataclass(frozen=True)
class Segment:
    """The guarded segment through a point: ends, the zeros that end it (None: run end).

    An end that was not searched (:func:`guarded_segment`'s ``direction``) is None, as is
    its zero."""

    low: float | None
    high: float | None
    low_zero: float | None
    high_zero: float | None
    error: float
    samples: int


def guarded_segment(
    axis: str,
    fixed: float,
    value: float,
    run: tuple[float, float],
    gains: Gains,
    preset: Preset,
    model: Model | None = None,
    elevator_limits: tuple[float, float] | None = None,
    direction: int = 0,
) -> Segment | None:
    """:class:`Segment` of ``gains`` through ``value`` on the line, or None if ``value``'s
    poles are not all inside their regions. ``run`` is the trimmed run holding ``value``.
    ``direction``: 0 searches both ends; +1 only the high one, -1 only the low one (the
    other end of the Segment is then None): a walk needs only the end it walks towards,
    and each search costs a Chebyshev zero search of the whole rest of the line."""
    if direction not in (-1, 0, 1):
        raise ValueError(f'direction must be -1, 0 or +1, not {direction!r}')
    model = model or Model()

    def made_at(s: float) -> ConditionLoops:
        loops = condition_loops(*_point(axis, fixed, s), preset, model, elevator_limits)
        if loops is None:
            raise ValueError(f'no trim at {axis} = {s:g} inside a trimmed run')
        return loops

    at_value = made_at(value)  # asked for again by the search of each side

    def loops_at(s: float) -> ConditionLoops:
        return at_value if s == value else made_at(s)

    if not at_value.inside(gains):
        return None
    ends: list[float | None] = []
    zeros: list[float | None] = []
    error, samples = 0.0, 1
    for side, end in ((-1, run[0]), (+1, run[1])):
        if direction and side != direction:
            ends.append(None)
            zeros.append(None)
            continue
        start, zero = value, None
        for _ in range(MAX_TOUCHES):
            if start == end:
                break
            search = first_zero(
                lambda s: loops_at(s).map_factors(gains), start, end, rel_tol=LINE_TOLERANCE
            )
            error, samples = max(error, search.worst_error), samples + search.evaluations
            if search.zero is None:
                break
            step = SIDE_STEP * max(1.0, abs(search.zero)) * (1.0 if end > start else -1.0)
            before, beyond = loops_at(search.zero - step), loops_at(search.zero + step)
            samples += 2
            if not before.inside(gains):
                raise RuntimeError(
                    f'the poles are outside just before the guardian-map zero {search.zero:g} '
                    f'({axis} line at {fixed:g}): a crossing was mislocated'
                )
            if not beyond.inside(gains):
                zero = search.zero
                break
            start = search.zero + step  # a touch: no pole leaves; search on
        ends.append(end if zero is None else zero)
        zeros.append(zero)
    return Segment(ends[0], ends[1], zeros[0], zeros[1], error, samples)


def line_domain(
    axis: str,
    fixed: float,
    runs: Sequence[tuple[float, float]],
    points: npt.NDArray[np.float64],
    gains: Gains,
    preset: Preset,
    model: Model | None = None,
    elevator_limits: tuple[float, float] | None = None,
) -> LineDomain:
    """:class:`LineDomain` of ``gains`` on the line ``axis`` at ``fixed``, from the segments
    through the ``points`` (parameter values, e.g. the grid's) of each trimmed run."""
    segments: list[tuple[float, float, bool]] = []
    zeros: list[float] = []
    error, samples = 0.0, 0
    for run in runs:
        for value in sorted(p for p in points if run[0] <= p <= run[1]):
            if any(lo <= value <= hi for lo, hi, _ in segments):
                continue
            segment = guarded_segment(
                axis, fixed, value, run, gains, preset, model, elevator_limits
            )
            samples += 1
            if segment is None:
                continue
            assert segment.low is not None and segment.high is not None  # both ends searched
            segments.append((segment.low, segment.high, True))
            zeros += [z for z in (segment.low_zero, segment.high_zero) if z is not None]
            error, samples = max(error, segment.error), samples + segment.samples
    return LineDomain(
        axis=axis,
        fixed=float(fixed),
        runs=tuple((float(a), float(b)) for a, b in runs),
        zeros=tuple(float(z) for z in sorted(set(zeros))),
        segments=tuple((float(a), float(b), ok) for a, b, ok in segments),
        error=error,
        samples=samples,
    )


@dataclasses.dataclass(frozen=True)
class GuardedDomain:
    """The guarded domain of ``gains`` over a trim map's grid, from lines in both directions.

    inside: boolean [i_V, i_h], True where both lines through the point say the poles are
    inside (they must agree: ``disagreements`` counts the points where they do not).
    """

    gains: Gains
    speeds: np.ndarray
    altitudes: np.ndarray
    trimmed: np.ndarray
    inside: np.ndarray
    speed_lines: tuple  # LineDomain with axis 'V', one per altitude of the grid
    altitude_lines: tuple  # LineDomain with axis 'h', one per speed of the grid
    disagreements: int

    @property
    def fraction(self) -> float:
        """Guarded grid points over trimmed grid points."""
        return float(self.inside.sum() / max(1, self.trimmed.sum()))

    def as_dict(self) -> dict[str, Any]:
        return {
            'gains': self.gains.as_dict(),
            'fraction_of_envelope': self.fraction,
            'guarded_points': int(self.inside.sum()),
            'trimmed_points': int(self.trimmed.sum()),
            'disagreements': self.disagreements,
            'inside': self.inside.tolist(),
            'lines_constant_h': [line.as_dict() for line in self.speed_lines],
            'lines_constant_V': [line.as_dict() for line in self.altitude_lines],
            'max_interpolation_error': max(
                [line.error for line in self.speed_lines + self.altitude_lines], default=0.0
            ),
            'samples': sum(line.samples for line in self.speed_lines + self.altitude_lines),
        }


def line_runs(
    trim_map: TrimMap, axis: str, index: int, model: Model | None = None
) -> tuple[float, npt.NDArray[np.float64], list[tuple[float, float]]]:
    """(fixed, grid values, trimmed runs) of the grid line ``axis`` ('V': altitude index,
    'h': speed index)."""
    if axis == 'V':
        fixed, values, trimmed = (
            trim_map.altitudes[index],
            trim_map.speeds,
            trim_map.trimmed[:, index],
        )
    else:
        fixed, values, trimmed = trim_map.speeds[index], trim_map.altitudes, trim_map.trimmed[index]
    runs = trimmed_runs(axis, fixed, values, trimmed, model, trim_map.elevator_limits)
    return float(fixed), values, runs


def grid_line(task: tuple[Any, ...]) -> LineDomain:
    """:class:`LineDomain` of one grid line: task (trim_map, axis, index, gains, preset,
    model), as :func:`line_runs` names the line (a worker runs this)."""
    trim_map, axis, index, gains, preset, model = task
    fixed, values, runs = line_runs(trim_map, axis, index, model)
    return line_domain(axis, fixed, runs, values, gains, preset, model, trim_map.elevator_limits)


def grid_lines(trim_map: TrimMap) -> list[tuple[str, int]]:
    """(axis, index) of every grid line, in :func:`guarded_domain`'s order: the lines of
    constant h ('V', altitude index), then those of constant V ('h', speed index)."""
    return [('V', j) for j in range(trim_map.altitudes.size)] + [
        ('h', i) for i in range(trim_map.speeds.size)
    ]


def guarded_domain(
    trim_map: TrimMap,
    gains: Gains,
    preset: Preset,
    model: Model | None = None,
    progress: Callable[[str], object] | None = None,
    mapper: Callable[..., list[Any]] = serial_map,
) -> GuardedDomain:
    """:class:`GuardedDomain` of ``gains`` (regions of ``preset``) over ``trim_map``'s grid.

    ``mapper(function, items, on_result=None)`` runs the lines (default in this process;
    ``gm_tuner.robust.engine.map_ordered`` on a cluster): the lines are independent, so any
    mapper gives the same domain. ``progress(str)`` is called as each line finishes.
    """
    model = model or Model()
    lines = grid_lines(trim_map)

    def report(index: int, line: LineDomain) -> None:
        if progress:
            share = sum(1 for *_, ok in line.segments if ok)
            progress(
                f'line {"h" if line.axis == "V" else "V"} = {line.fixed:g}: '
                f'{len(line.zeros)} zeros, {share} guarded segment(s), {line.samples} evaluations'
            )

    tasks = [(trim_map, axis, index, gains, preset, model) for axis, index in lines]
    domains = mapper(grid_line, tasks, on_result=report)
    speed_lines = [line for line in domains if line.axis == 'V']
    altitude_lines = [line for line in domains if line.axis == 'h']
    by_h = np.array(
        [[line.inside(v) for line in speed_lines] for v in trim_map.speeds], dtype=np.bool_
    )
    by_v = np.array(
        [[line.inside(h) for h in trim_map.altitudes] for line in altitude_lines], dtype=np.bool_
    )
    by_h &= trim_map.trimmed
    by_v &= trim_map.trimmed
    return GuardedDomain(
        gains=gains,
        speeds=trim_map.speeds,
        altitudes=trim_map.altitudes,
        trimmed=trim_map.trimmed,
        inside=by_h & by_v,
        speed_lines=tuple(speed_lines),
        altitude_lines=tuple(altitude_lines),
        disagreements=int(np.sum(by_h != by_v)),
    )


def closed_loop_abscissa(
    speed: float,
    altitude: float,
    gains: Gains,
    model: Model | None = None,
    elevator_limits: tuple[float, float] | None = None,
) -> float:
    """Largest real part (rad/s) of the poles of the whole closed loop of fixed ``gains`` at
    (V, h): the 7-state model with the engine in altitude mode, every loop closed with the
    integrators that act (hsv_controller.closed_loop.acting_integrators); NaN without trim."""
    linear_model = linear_model_at(speed, altitude, model, elevator_limits)
    return math.nan if linear_model is None else linear_abscissa(linear_model, gains)


def linear_abscissa(linear_model: Any, gains: Gains, plants: SharedPlants | None = None) -> float:
    """Largest real part (rad/s) of the whole closed loop of ``gains`` on ``linear_model``
    (:func:`closed_loop_abscissa`); ``plants``: those of ``linear_model`` (the closed loop
    made there already is not made again: a stage with the same integrators reads it)."""
    integrators = acting_integrators(gains, 'altitude')
    if plants is None:
        loop = closed_loop(linear_model.A7, linear_model.B7, gains, 'altitude', integrators)
        return float(np.linalg.eigvals(loop.A).real.max())
    matrix = plants.state_matrix(7, gains, 'altitude', integrators)
    return float(np.linalg.eigvals(matrix).real.max())


def abscissa_map(
    trim_map: TrimMap, gains: Gains, model: Model | None = None
) -> npt.NDArray[np.float64]:
    """:func:`closed_loop_abscissa` at every point of ``trim_map``'s grid ([i_V, i_h])."""
    return np.array(
        [
            [
                closed_loop_abscissa(v, h, gains, model, trim_map.elevator_limits)
                if trimmed
                else math.nan
                for h, trimmed in zip(trim_map.altitudes, row, strict=True)
            ]
            for v, row in zip(trim_map.speeds, trim_map.trimmed, strict=True)
        ]
    )


__all__ = [
    'TRIMMED',
    'abscissa_map',
    'closed_loop_abscissa',
    'ConditionLoops',
    'GuardedDomain',
    'LineDomain',
    'condition_loops',
    'grid_line',
    'grid_lines',
    'guarded_domain',
    'guarded_segment',
    'line_domain',
    'trimmed_runs',
]
