"""Certificates of a gain schedule between its nodes: guardian maps over every cell.

Within one cell [V_i, V_i+1] x [h_j, h_j+1] of the table (docs/scheduling.md) the gains are
bilinear in (V, h) and the regions the gains are held to are fixed (the loosest of the corners'
regions, :func:`gm_tuner.scheduling.cell_regions`), so every determinant factor f of every
stage's guardian map is a smooth function of (V, h) wherever the vehicle trims. A piece of a
cell is *certified* when no factor vanishes on it and the poles at one of its points lie inside
their regions: the poles move continuously with (V, h), and a pole leaving its region makes a
factor vanish on the way, so they then lie inside at every point of the piece.

Zero exclusion, the 2-D counterpart of :func:`gm_tuner.robust.chebyshev.first_zero`:

1. on a piece every factor is interpolated by its tensor Chebyshev interpolant p of degree
   DEGREE in V and in h, and f is also evaluated at the DEGREE x DEGREE points between the nodes
   (second-kind points, where the interpolant of a function errs most): e = max |p - f| there;
2. |p| is bounded from below on the whole piece: its smallest value on a GRID x GRID grid less
   the largest change between neighbouring grid points, from Markov's inequality
   |T_n'| <= n^2 on p's coefficients;
3. the piece is certified for f when that bound exceeds E = SAFETY e + FLOOR max |f| (with
   |f - p| <= E, f cannot vanish: **no crossing can be skipped**). A factor whose samples change
   sign vanishes on the piece (a pole crosses its region's boundary there). A piece that is not
   certified is quartered, down to MAX_DEPTH quarterings of the cell; what is left is reported
   with the reason (``crossing``: a factor changes sign on it; ``unresolved``: no sign change
   seen, but the bound does not exclude a zero; ``outside``: no zero, and the poles are outside
   at its points).

As in 1-D, the claim is conditional on the checked error bounding the true one, which holds
for functions whose Chebyshev coefficients decay (determinants of matrices analytic in V and h).

A piece where some sample does not trim is quartered as well; at MAX_DEPTH it is ``boundary``
(counted as trimmed and not certified), and a piece none of whose samples trims is left out
(``untrimmed``). The certified fraction of the trimmed area is therefore a lower bound.
"""

import dataclasses
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from hsv_sim.dynamics import Model
from numpy.polynomial import chebyshev

from .guarded_domain import condition_loops
from .robust.chebyshev import FLOOR, SAFETY
from .robust.engine import map_ordered
from .scheduling import cell_regions, with_stage_regions

if TYPE_CHECKING:
    from hsv_controller.schedule import Schedule

    from .presets import Preset

DEGREE = 4  # per variable: (DEGREE + 1)^2 nodes and DEGREE^2 check points per piece
MAX_DEPTH = 1  # quarterings of a cell
GRID = 257  # points per axis on which |p| is bounded from below
NODES = np.cos(np.pi * np.arange(DEGREE + 1) / DEGREE)
CHECKS = np.cos(np.pi * (np.arange(DEGREE) + 0.5) / DEGREE)
_NODE_BASIS = chebyshev.chebvander(NODES, DEGREE)
_CHECK_BASIS = chebyshev.chebvander(CHECKS, DEGREE)
_GRID_BASIS = chebyshev.chebvander(np.linspace(-1.0, 1.0, GRID), DEGREE)
_MARKOV = np.arange(DEGREE + 1, dtype=float) ** 2  # sup |T_n'| on [-1, 1]

STATUSES = ('certified', 'outside', 'crossing', 'unresolved', 'boundary', 'untrimmed')


@dataclasses.dataclass(frozen=True)
class Piece:
    """A rectangle of a cell: speeds (V_low, V_high) m/s, altitudes (h_low, h_high) m, its
    status (one of STATUSES) and the largest checked relative interpolation error on it."""

    speeds: tuple
    altitudes: tuple
    status: str
    error: float = 0.0

    @property
    def area(self) -> float:
        """m/s x m."""
        return (self.speeds[1] - self.speeds[0]) * (self.altitudes[1] - self.altitudes[0])

    def as_dict(self) -> dict[str, Any]:
        return {
            'V': list(self.speeds),
            'h': list(self.altitudes),
            'status': self.status,
            'error': self.error,
        }


@dataclasses.dataclass(frozen=True)
class CellCertificate:
    """The pieces of cell (i, j) of a schedule (:class:`Piece`), and what they cost."""

    index: tuple
    pieces: tuple
    evaluations: int
    seconds: float

    @property
    def trimmed_area(self) -> float:
        return sum(p.area for p in self.pieces if p.status != 'untrimmed')

    @property
    def certified_area(self) -> float:
        return sum(p.area for p in self.pieces if p.status == 'certified')

    @property
    def status(self) -> str:
        """'certified' (every trimmed piece), 'untrimmed' (no piece trims), else 'partial'."""
        trimmed = [p for p in self.pieces if p.status != 'untrimmed']
        if not trimmed:
            return 'untrimmed'
        return 'certified' if all(p.status == 'certified' for p in trimmed) else 'partial'

    def as_dict(self) -> dict[str, Any]:
        trimmed = self.trimmed_area
        return {
            'cell': list(self.index),
            'status': self.status,
            'certified_fraction': self.certified_area / trimmed if trimmed else None,
            'evaluations': self.evaluations,
            'seconds': self.seconds,
            'pieces': [piece.as_dict() for piece in self.pieces],
        }


@dataclasses.dataclass(frozen=True)
class ScheduleCertificate:
    """Certificates of every cell of a schedule's table."""

    cells: tuple  # CellCertificate, speed-major

    @property
    def trimmed_area(self) -> float:
        return sum(cell.trimmed_area for cell in self.cells)

    @property
    def certified_area(self) -> float:
        return sum(cell.certified_area for cell in self.cells)

    @property
    def certified_fraction(self) -> float:
        """Certified share of the trimmed area (a lower bound: see the module docstring)."""
        trimmed = self.trimmed_area
        return self.certified_area / trimmed if trimmed else 0.0

    def pieces(self) -> list[Piece]:
        return [piece for cell in self.cells for piece in cell.pieces]

    def area_by_status(self) -> dict[str, float]:
        """Fraction of the trimmed area per piece status (the untrimmed left out)."""
        trimmed = self.trimmed_area or 1.0
        return {
            status: sum(p.area for p in self.pieces() if p.status == status) / trimmed
            for status in STATUSES[:-1]
        }

    def as_dict(self) -> dict[str, Any]:
        return {
            'certified_fraction_of_trimmed_area': self.certified_fraction,
            'area_by_status': self.area_by_status(),
            'cells_certified': sum(1 for c in self.cells if c.status == 'certified'),
            'cells_trimmed': sum(1 for c in self.cells if c.status != 'untrimmed'),
            'evaluations': sum(c.evaluations for c in self.cells),
            'degree': DEGREE,
            'max_depth': MAX_DEPTH,
            'cells': [cell.as_dict() for cell in self.cells],
        }


def _points(speeds, altitudes, unit):
    """Physical points of the tensor grid unit x unit on the piece (V-major)."""
    v_mid, v_half = 0.5 * (speeds[0] + speeds[1]), 0.5 * (speeds[1] - speeds[0])
    h_mid, h_half = 0.5 * (altitudes[0] + altitudes[1]), 0.5 * (altitudes[1] - altitudes[0])
    return [(v_mid + v_half * x, h_mid + h_half * y) for x in unit for y in unit]


def polynomial_lower_bound(coefficients: np.ndarray) -> np.ndarray:
    """Lower bound of |p| on [-1, 1]^2 for each component of the tensor Chebyshev series
    ``coefficients`` [i_V, i_h, component]: min over the GRID x GRID grid less the Markov bound
    of the change between grid points, (sum |c_ij| i^2 + sum |c_ij| j^2) / (GRID - 1)."""
    values = np.einsum('ai,ijk,bj->abk', _GRID_BASIS, coefficients, _GRID_BASIS, optimize=True)
    smallest = np.abs(values).min(axis=(0, 1))
    magnitude = np.abs(coefficients)
    slope = np.einsum('i,ijk->k', _MARKOV, magnitude) + np.einsum('j,ijk->k', _MARKOV, magnitude)
    return smallest - slope / (GRID - 1)


def tensor_coefficients(values: np.ndarray) -> np.ndarray:
    """Chebyshev coefficients [i, j, k] of the interpolant through ``values`` [a, b, k] at the
    tensor nodes (NODES x NODES)."""
    inverse = np.linalg.inv(_NODE_BASIS)
    return np.einsum('ia,abk,jb->ijk', inverse, values, inverse)


def piece_status(node_values: np.ndarray, check_values: np.ndarray) -> tuple[str, float]:
    """(status, relative error) of a piece from its factors at the nodes [a, b, k] and at the
    check points [a, b, k]: 'certified' (no zero, given the checked error), 'crossing' (a factor
    changes sign among the samples) or 'unresolved'; inside/outside is decided by the caller."""
    coefficients = tensor_coefficients(node_values)
    interpolated = np.einsum('ai,ijk,bj->abk', _CHECK_BASIS, coefficients, _CHECK_BASIS)
    error = np.abs(interpolated - check_values).max(axis=(0, 1))
    scale = np.abs(node_values).max(axis=(0, 1)) + np.finfo(float).tiny
    relative = float(np.max(error / scale))
    bound = SAFETY * error + FLOOR * scale
    if np.all(polynomial_lower_bound(coefficients) > bound):
        return 'certified', relative
    samples = np.concatenate(
        [
            node_values.reshape(-1, node_values.shape[-1]),
            check_values.reshape(-1, check_values.shape[-1]),
        ]
    )
    if np.any((samples.min(axis=0) < 0.0) & (samples.max(axis=0) > 0.0)):
        return 'crossing', relative
    return 'unresolved', relative


class _CellFunction:
    """The closed loops and interpolated gains of one cell at any (V, h), each point once."""

    def __init__(
        self,
        schedule: 'Schedule',
        preset: 'Preset',
        model: Model | None,
        elevator_limits: tuple[float, float] | None,
    ) -> None:
        self.schedule, self.preset = schedule, preset
        self.model, self.limits = model or Model(), elevator_limits
        self.loops: dict[tuple[float, float], Any] = {}

    def loops_at(self, point):
        if point not in self.loops:
            speed, altitude = point
            self.loops[point] = condition_loops(
                speed, altitude, self.preset, self.model, self.limits
            )
        return self.loops[point]

    def factors(self, point):
        return self.loops_at(point).map_factors(self.schedule.gains(*point)[0])

    def inside(self, point):
        return self.loops_at(point).inside(self.schedule.gains(*point)[0])


def _certify_piece(cell, speeds, altitudes, depth):
    nodes = _points(speeds, altitudes, NODES)
    checks = _points(speeds, altitudes, CHECKS)
    trims = [cell.loops_at(p) is not None for p in nodes + checks]
    status, error = None, 0.0
    if not any(trims):
        status = 'untrimmed'
    elif not all(trims):
        status = 'boundary'
    else:
        shape = (DEGREE + 1, DEGREE + 1, -1)
        node_values = np.array([cell.factors(p) for p in nodes]).reshape(shape)
        check_values = np.array([cell.factors(p) for p in checks]).reshape((DEGREE, DEGREE, -1))
        status, error = piece_status(node_values, check_values)
        if status == 'certified' and not cell.inside(nodes[0]):
            status = 'outside'
    if status in ('certified', 'outside', 'untrimmed') or depth >= MAX_DEPTH:
        return [Piece(tuple(speeds), tuple(altitudes), status, error)]
    v_mid, h_mid = 0.5 * (speeds[0] + speeds[1]), 0.5 * (altitudes[0] + altitudes[1])
    pieces = []
    for v_range in ((speeds[0], v_mid), (v_mid, speeds[1])):
        for h_range in ((altitudes[0], h_mid), (h_mid, altitudes[1])):
            pieces += _certify_piece(cell, v_range, h_range, depth + 1)
    return pieces


def certify_cell(task: tuple[Any, ...]) -> CellCertificate:
    """:class:`CellCertificate` of one cell: task (schedule, node_regions, preset, model,
    elevator_limits, i, j), the cell [V_i, V_i+1] x [h_j, h_j+1] (a worker runs this)."""
    schedule, node_regions, preset, model, limits, i, j = task
    started = time.perf_counter()
    speeds = (float(schedule.speeds[i]), float(schedule.speeds[i + 1]))
    altitudes = (float(schedule.altitudes[j]), float(schedule.altitudes[j + 1]))
    centre = (0.5 * sum(speeds), 0.5 * sum(altitudes))
    regions = cell_regions(schedule, node_regions, *centre)
    cell = _CellFunction(schedule, with_stage_regions(preset, regions), model, limits)
    pieces = _certify_piece(cell, speeds, altitudes, 0)
    return CellCertificate((i, j), tuple(pieces), len(cell.loops), time.perf_counter() - started)


def certify_schedule(
    schedule: 'Schedule',
    node_regions: Sequence[Sequence[Any]],
    preset: 'Preset',
    model: Model | None = None,
    elevator_limits: tuple[float, float] | None = None,
    mapper: Callable[..., list[Any]] | None = None,
    progress: Callable[[str], None] | None = None,
) -> ScheduleCertificate:
    """:class:`ScheduleCertificate` of every cell of ``schedule`` (a
    :class:`hsv_controller.schedule.Schedule` with at least two nodes per axis), the
    interpolated gains held to the loosest regions of each cell's corners (``node_regions``
    [i][j]: the regions per stage of ``preset`` node (i, j) was designed in).

    ``mapper(function, items, on_result=callback)`` maps the independent cells (default
    :func:`gm_tuner.robust.engine.map_ordered` in this process); ``progress(str)`` is called as
    each cell finishes.
    """
    model = model or Model()
    mapper = mapper or map_ordered
    cells = [
        (i, j) for i in range(schedule.speeds.size - 1) for j in range(schedule.altitudes.size - 1)
    ]
    tasks = [(schedule, node_regions, preset, model, elevator_limits, i, j) for i, j in cells]

    def report(_, certificate):
        if progress:
            i, j = certificate.index
            progress(
                f'cell V {schedule.speeds[i]:g}..{schedule.speeds[i + 1]:g} m/s, '
                f'h {schedule.altitudes[j]:g}..{schedule.altitudes[j + 1]:g} m: '
                f'{certificate.status} ({certificate.evaluations} evaluations)'
            )

    return ScheduleCertificate(tuple(mapper(certify_cell, tasks, on_result=report)))


__all__ = [
    'CellCertificate',
    'Piece',
    'ScheduleCertificate',
    'certify_cell',
    'certify_schedule',
    'piece_status',
    'polynomial_lower_bound',
    'tensor_coefficients',
]
