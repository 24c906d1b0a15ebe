"""The trim map of the flight envelope: level trim and open-loop poles over a (V, h) grid.

At every grid point (V_i, h_j) :func:`hsv_sim.trim.trim` solves the level trim; a point is
*trimmed* when the trim exists (alpha in ALPHA_TRIM_RANGE, fuel-air ratio beta in BETA_RANGE)
and its elevator deflection lies inside the elevator limits given. Otherwise the point records
why not, as one of :data:`NO_TRIM_REASONS`:

- ``'lift'``: lift cannot balance weight for any trusted alpha (too thin air or too slow);
- ``'throttle'``: the drag at the trim alpha needs beta outside the engine range;
- ``'elevator'``: the pitching moment needs an elevator deflection beyond its limits.

The open-loop poles of each trimmed point are those of the 7-state linear model (with the
engine, :mod:`hsv_sim.linearize`), rad/s.
"""

import dataclasses
import math
from collections.abc import Callable, Iterable, Sequence
from typing import Any, TypeVar

import numpy as np
import numpy.typing as npt
from numpy.typing import ArrayLike

from hsv_sim import ranges
from hsv_sim.dynamics import Model
from hsv_sim.linearize import linearize
from hsv_sim.trim import BETA_RANGE, TrimError, TrimPoint, trim

Task = TypeVar('Task')
Result = TypeVar('Result')

NO_TRIM_REASONS = ('lift', 'throttle', 'elevator')
TRIMMED = 'trim'


class NoTrimError(ValueError):
    """A trim map has no trimmed point at all."""


def _axis(
    name: str, values: ArrayLike, unit: str, quantity: str | None = None
) -> npt.NDArray[np.float64]:
    """``values`` as a checked grid axis; with ``quantity`` ('speed', 'altitude'), its ends
    within that range of hsv_sim.ranges (the trim is trusted only in the envelope)."""
    values = np.asarray(values, dtype=float)
    if values.ndim != 1 or values.size < 1:
        raise ValueError(f'{name} grid must be a non-empty list of numbers')
    if not np.all(np.isfinite(values)) or np.any(values <= 0.0):
        raise ValueError(f'{name} grid must hold finite positive values ({unit})')
    if np.any(np.diff(values) <= 0.0):
        raise ValueError(f'{name} grid must be strictly increasing')
    if quantity is not None:
        allowed = ranges.RANGES[quantity]
        if not (allowed.contains(values[0]) and allowed.contains(values[-1])):
            raise ValueError(
                f'{name}: the grid {values[0]:g}..{values[-1]:g} must lie within '
                f'{allowed.describe()} ({allowed.why})'
            )
    return values


def grid_axis(
    low: float,
    high: float,
    step: float,
    *,
    name: str = 'grid',
    unit: str = '',
    quantity: str | None = None,
) -> npt.NDArray[np.float64]:
    """low, low + step, ..., high (high included when on the step), checked; with
    ``quantity``, its ends within that range (hsv_sim.ranges), before any point is made."""
    values = (low, high, step)
    if not all(isinstance(v, int | float) and math.isfinite(v) for v in values):
        raise ValueError(f'{name}: low, high and step must be finite numbers, not {values}')
    if step <= 0.0 or high < low:
        raise ValueError(f'{name}: need step > 0 and high >= low, not {values}')
    if quantity is not None:
        _axis(name, [low] if low == high else [low, high], unit, quantity)
    spans = (high - low) / step + 1e-9
    if spans >= ranges.RANGES['grid_points'].high:
        points = f'{ranges.RANGES["grid_points"].high:g}'
        raise ValueError(f'{name}: {values} would make more than {points} grid points')
    count = int(math.floor(spans)) + 1
    return _axis(name, low + step * np.arange(count), unit, quantity)


def check_grid(
    speeds: ArrayLike, altitudes: ArrayLike, names: tuple[str, str] = ('speed', 'altitude')
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """(speeds, altitudes) checked as a trim map's grid: each axis within the envelope's
    speed and altitude ranges, and their product within ``grid_product`` (hsv_sim.ranges):
    refused before the first trim. ``names`` name the two axes in the messages."""
    speeds = _axis(names[0], speeds, 'm/s', 'speed')
    altitudes = _axis(names[1], altitudes, 'm', 'altitude')
    allowed = ranges.RANGES['grid_product']
    points = speeds.size * altitudes.size
    if not allowed.contains(points):
        raise ValueError(
            f'{names[0]} x {names[1]}: {speeds.size} x {altitudes.size} = {points} grid '
            f'points, more than {int(allowed.high)} ({allowed.why})'
        )
    return speeds, altitudes


def classify(
    speed: float, altitude: float, elevator_limits: tuple[float, float], model: Model | None = None
) -> tuple[TrimPoint | None, str]:
    """(TrimPoint or None, reason): ``reason`` is TRIMMED or one of NO_TRIM_REASONS.

    ``elevator_limits`` (low, high) is the elevator range, rad.
    """
    try:
        point = trim(float(speed), float(altitude), model)
    except TrimError as exc:
        return None, 'throttle' if 'fuel-air ratio' in str(exc) else 'lift'
    low, high = elevator_limits
    if not low <= point.delta_e <= high:
        return None, 'elevator'
    return point, TRIMMED


@dataclasses.dataclass(frozen=True)
class TrimMap:
    """Trim and open-loop poles on the grid speeds x altitudes (arrays indexed [i_V, i_h]).

    Attributes
    ----------
    speeds, altitudes : ndarray
        Grid axes, m/s and m.
    status : ndarray of str
        TRIMMED or the reason of NO_TRIM_REASONS.
    alpha, delta_e, beta : ndarray
        Trim angle of attack (rad), elevator (rad), fuel-air ratio (-); NaN without trim.
    poles : ndarray, complex, shape (n_V, n_h, 7)
        Open-loop poles of the 7-state model, rad/s; NaN without trim.
    elevator_limits : tuple
        The elevator range used, rad.
    """

    speeds: np.ndarray
    altitudes: np.ndarray
    status: np.ndarray
    alpha: np.ndarray
    delta_e: np.ndarray
    beta: np.ndarray
    poles: np.ndarray
    elevator_limits: tuple

    @property
    def trimmed(self) -> npt.NDArray[np.bool_]:
        """Boolean mask [i_V, i_h] of the trimmed points."""
        return self.status == TRIMMED

    def counts(self) -> dict[str, int]:
        """Number of points per status (TRIMMED and each reason)."""
        return {key: int(np.sum(self.status == key)) for key in (TRIMMED, *NO_TRIM_REASONS)}

    def unstable(self) -> npt.NDArray[np.bool_]:
        """Boolean mask of trimmed points with an open-loop pole in Re(s) > 0."""
        with np.errstate(invalid='ignore'):
            return self.trimmed & (np.nanmax(self.poles.real, axis=-1, initial=-np.inf) > 0.0)

    def no_trim_summary(self) -> dict[str, dict[str, Any]]:
        """Per reason, the speed and altitude ranges of the points without trim (for reports)."""
        summary: dict[str, dict[str, Any]] = {}
        for reason in NO_TRIM_REASONS:
            i, j = np.nonzero(self.status == reason)
            if i.size:
                summary[reason] = {
                    'points': int(i.size),
                    'speed_range': [float(self.speeds[i].min()), float(self.speeds[i].max())],
                    'altitude_range': [
                        float(self.altitudes[j].min()),
                        float(self.altitudes[j].max()),
                    ],
                }
        return summary

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready: axes, per-point status, trim and poles ([re, im] pairs), SI and rad."""
        points = []
        for i, speed in enumerate(self.speeds):
            for j, altitude in enumerate(self.altitudes):
                entry = {'V': float(speed), 'h': float(altitude), 'status': str(self.status[i, j])}
                if self.trimmed[i, j]:
                    entry.update(
                        alpha=float(self.alpha[i, j]),
                        delta_e=float(self.delta_e[i, j]),
                        beta=float(self.beta[i, j]),
                        poles=[[float(p.real), float(p.imag)] for p in self.poles[i, j]],
                    )
                points.append(entry)
        return {
            'speeds': self.speeds.tolist(),
            'altitudes': self.altitudes.tolist(),
            'elevator_limits': list(self.elevator_limits),
            'throttle_range': list(BETA_RANGE),
            'counts': self.counts(),
            'no_trim': self.no_trim_summary(),
            'points': points,
        }


def trim_row(
    task: tuple[float, Sequence[float], tuple[float, float], Model | None],
) -> tuple[
    npt.NDArray[np.str_],
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    npt.NDArray[np.float64],
    npt.NDArray[np.complex128],
]:
    """One speed row of a trim map: task (speed, altitudes, (low, high), model) ->
    (status, alpha, delta_e, beta, poles) arrays over the altitudes (a worker runs this)."""
    speed, altitudes, limits, model = task
    count = len(altitudes)
    status = np.full(count, TRIMMED, dtype=object)
    alpha, delta_e, beta = (np.full(count, np.nan) for _ in range(3))
    poles = np.full((count, 7), np.nan, dtype=complex)
    for j, altitude in enumerate(altitudes):
        point, reason = classify(speed, altitude, limits, model)
        status[j] = reason
        if point is not None:
            alpha[j], delta_e[j], beta[j] = point.alpha, point.delta_e, point.beta
            poles[j] = np.linalg.eigvals(linearize(point).A7)
    return status.astype(str), alpha, delta_e, beta, poles


def serial_map(
    function: Callable[[Task], Result],
    items: Iterable[Task],
    on_result: Callable[[int, Result], object] | None = None,
) -> list[Result]:
    """``[function(item) for item in items]``, calling ``on_result(index, result)`` as each
    ends: the default mapper (``gm_tuner.robust.engine.map_ordered`` is the parallel one)."""
    results = []
    for index, item in enumerate(items):
        results.append(function(item))
        if on_result is not None:
            on_result(index, results[-1])
    return results


def trim_map(
    speeds: ArrayLike,
    altitudes: ArrayLike,
    elevator_limits: tuple[float, float],
    model: Model | None = None,
    progress: Callable[[str], object] | None = None,
    mapper: Callable[..., list[Any]] = serial_map,
) -> TrimMap:
    """Trim and 7-state open-loop poles at every (V, h) of the grid (see :class:`TrimMap`).

    Parameters
    ----------
    speeds, altitudes : array_like
        Strictly increasing grid axes, m/s and m, within the envelope (:func:`check_grid`).
    elevator_limits : (float, float)
        Elevator range, rad (the controller's actuator limits).
    model : hsv_sim.dynamics.Model, optional
        Default: the paper's model.
    progress : callable(str), optional
        Called once per speed row, as it finishes.
    mapper : callable(function, items, on_result=None) -> list, optional
        How the rows run (default in this process, :func:`serial_map`); any mapper gives the
        same map, since a row depends only on its speed.

    Raises ValueError for a bad grid and :class:`NoTrimError` when no point trims.
    """
    speeds, altitudes = check_grid(speeds, altitudes)
    low, high = (float(v) for v in elevator_limits)
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise ValueError(f'elevator limits must be finite with low < high, not {elevator_limits}')
    model = model or Model()

    def report(index: int, row: tuple[npt.NDArray[Any], ...]) -> None:
        if progress:
            progress(f'V = {speeds[index]:g} m/s: {int(np.sum(row[0] == TRIMMED))} trimmed')

    tasks = [(float(speed), altitudes, (low, high), model) for speed in speeds]
    rows = mapper(trim_row, tasks, on_result=report)
    status, alpha, delta_e, beta, poles = (np.array(column) for column in zip(*rows, strict=True))
    result = TrimMap(speeds, altitudes, status, alpha, delta_e, beta, poles, (low, high))
    if not result.trimmed.any():
        raise NoTrimError(
            f'no grid point trims (V {speeds.min():g}..{speeds.max():g} m/s, '
            f'h {altitudes.min():g}..{altitudes.max():g} m): {result.counts()}'
        )
    return result


__all__ = [
    'NO_TRIM_REASONS',
    'TRIMMED',
    'NoTrimError',
    'TrimMap',
    'classify',
    'check_grid',
    'grid_axis',
    'serial_map',
    'trim_map',
    'trim_row',
]
