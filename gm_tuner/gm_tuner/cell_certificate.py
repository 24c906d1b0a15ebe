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

A **triangulated** cell (:meth:`hsv_controller.schedule.Schedule.cell_triangle_indices`) is
certified triangle by triangle, each held to the loosest regions of its three vertices (the
gains there are interpolated from those alone). The gains are linear on a triangle P0 P1 P2,
so every factor is smooth on it; the collapsed map (:func:`collapsed_map`)

    P(s, t) = P0 + s (P1 - P0) + s t (P2 - P1),    (s, t) in [0, 1]^2,

is polynomial and onto the triangle, so f(P(s, t)) is smooth on the unit square and the search
above runs there unchanged: the same tensor interpolation, lower bound and quartering, in
(s, t). A zero excluded on a rectangle of (s, t) is excluded on its image, a quadrilateral
with straight edges (the map is bilinear) whose area is exact: the Jacobian is 2 A s
(A the triangle's area), so [s0, s1] x [t0, t1] covers A (s1^2 - s0^2) (t1 - t0)
(:func:`collapsed_area`).
"""

import dataclasses
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from hsv_controller.gains import Gains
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

    @property
    def polygon(self) -> tuple[tuple[float, float], ...]:
        """Its corners (V m/s, h m), counter-clockwise."""
        (v0, v1), (h0, h1) = self.speeds, self.altitudes
        return ((v0, h0), (v1, h0), (v1, h1), (v0, h1))

    def as_dict(self) -> dict[str, Any]:
        return {
            'V': list(self.speeds),
            'h': list(self.altitudes),
            'status': self.status,
            'error': self.error,
        }


@dataclasses.dataclass(frozen=True)
class TrianglePiece:
    """The image of s in (s_low, s_high), t in (t_low, t_high) under the collapsed map of
    triangle ``triangle`` (a row of the schedule's mesh_triangles, its vertices ``nodes`` in
    the map's order P0, P1, P2; :func:`collapsed_map`): its corners ``polygon`` (V m/s, h m,
    counter-clockwise when the triangle is; three where s_low = 0), its exact area (m/s x m),
    status (one of STATUSES) and largest checked relative interpolation error."""

    triangle: int
    nodes: tuple
    s: tuple
    t: tuple
    polygon: tuple
    area: float
    status: str
    error: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        return {
            'triangle': self.triangle,
            'nodes': list(self.nodes),
            's': list(self.s),
            't': list(self.t),
            'polygon': [list(corner) for corner in self.polygon],
            'area': self.area,
            'status': self.status,
            'error': self.error,
        }


@dataclasses.dataclass(frozen=True)
class CellCertificate:
    """The pieces of cell (i, j) of a schedule (:class:`Piece`, or :class:`TrianglePiece` of
    its ``triangles``, rows of the schedule's mesh_triangles, when it is triangulated), and
    what they cost."""

    index: tuple
    pieces: tuple
    evaluations: int
    seconds: float
    triangles: tuple = ()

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
            'triangles': list(self.triangles),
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

    def pieces(self) -> list[Piece | TrianglePiece]:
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
            'cells_triangulated': sum(1 for c in self.cells if c.triangles),
            'triangles': sum(len(c.triangles) for c in self.cells),
            'evaluations': sum(c.evaluations for c in self.cells),
            'degree': DEGREE,
            'max_depth': MAX_DEPTH,
            'cells': [cell.as_dict() for cell in self.cells],
        }


def _points(first, second, unit):
    """The tensor grid unit x unit ([-1, 1] each) on the rectangle first x second of a piece's
    coordinates, (V, h) or (s, t) (first-major)."""
    a_mid, a_half = 0.5 * (first[0] + first[1]), 0.5 * (first[1] - first[0])
    b_mid, b_half = 0.5 * (second[0] + second[1]), 0.5 * (second[1] - second[0])
    return [(a_mid + a_half * x, b_mid + b_half * y) for x in unit for y in unit]


def collapsed_weights(s: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Barycentric weights [..., 3] of P0, P1, P2 at the collapsed map's (s, t):
    P(s, t) = (1 - s) P0 + s (1 - t) P1 + s t P2."""
    s, t = np.asarray(s, dtype=float), np.asarray(t, dtype=float)
    return np.stack([1.0 - s, s * (1.0 - t), s * t], axis=-1)


def collapsed_map(corners: np.ndarray, s: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Points [..., 2] of the triangle ``corners`` [3, 2] (rows P0, P1, P2) at (s, t) in
    [0, 1]^2: P(s, t) = P0 + s (P1 - P0) + s t (P2 - P1), onto the triangle, polynomial, with
    Jacobian determinant s det(P1 - P0, P2 - P1) (the edge s = 0 collapses to P0)."""
    return collapsed_weights(s, t) @ np.asarray(corners, dtype=float)


def collapsed_area(corners: np.ndarray, s: Sequence[float], t: Sequence[float]) -> float:
    """Exact area of the image of [s0, s1] x [t0, t1] under :func:`collapsed_map`: the integral
    of the Jacobian |det(P1 - P0, P2 - P1)| s, that is A (s1^2 - s0^2) (t1 - t0) with A the
    triangle's area (units of the corners squared)."""
    p0, p1, p2 = np.asarray(corners, dtype=float)
    (e_x, e_y), (f_x, f_y) = p1 - p0, p2 - p1
    triangle = 0.5 * abs(e_x * f_y - e_y * f_x)
    return float(triangle * (s[1] ** 2 - s[0] ** 2) * (t[1] - t[0]))


class _Rectangle:
    """A plain cell in its own coordinates (V, h) over ``ranges`` (speeds, altitudes): the
    gains are the schedule's (bilinear); the regions those at its ``centre``."""

    def __init__(self, schedule: 'Schedule', speeds: tuple, altitudes: tuple) -> None:
        self.schedule, self.ranges = schedule, (speeds, altitudes)
        self.centre = (0.5 * sum(speeds), 0.5 * sum(altitudes))

    def point(self, coordinates):
        return coordinates

    def gains(self, coordinates):
        return self.schedule.gains(*coordinates)[0]

    def piece(self, speeds, altitudes, status, error):
        return Piece(tuple(speeds), tuple(altitudes), status, error)


class _Triangle:
    """Triangle ``index`` of a schedule's mesh in the collapsed map's (s, t) over ``ranges``
    [0, 1]^2: its gains the barycentric blend of its vertices' (linear on the triangle, as the
    schedule flies it); the regions those at its centroid ``centre``."""

    def __init__(self, schedule: 'Schedule', index: int) -> None:
        self.schedule, self.index = schedule, int(index)
        self.nodes = tuple(int(n) for n in schedule.mesh_triangles[index])
        self.corners = np.column_stack(
            [schedule.node_speeds[list(self.nodes)], schedule.node_altitudes[list(self.nodes)]]
        )
        self.ranges = ((0.0, 1.0), (0.0, 1.0))
        self.centre = tuple(float(x) for x in self.corners.mean(axis=0))

    def point(self, coordinates):
        speed, altitude = collapsed_map(self.corners, *coordinates)
        return float(speed), float(altitude)

    def gains(self, coordinates):
        weights = collapsed_weights(*coordinates)
        tables = self.schedule.node_tables
        return Gains(
            self.schedule.law,
            **{
                name: float(
                    sum(w * tables[name][n] for w, n in zip(weights, self.nodes, strict=True))
                )
                for name in tables
            },
        )

    def piece(self, s, t, status, error):
        corners = [(s[0], t[0]), (s[1], t[0]), (s[1], t[1]), (s[0], t[1])]
        polygon = [self.point(corner) for corner in corners]
        if s[0] == 0.0:  # (0, t0) and (0, t1) are both P0
            polygon.pop()
        area = collapsed_area(self.corners, s, t)
        return TrianglePiece(
            self.index, self.nodes, tuple(s), tuple(t), tuple(polygon), area, status, error
        )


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
    """The closed loops and interpolated gains of one plain cell or one triangle (``domain``:
    a piece's coordinates to (V, h) and to the gains), each point once."""

    def __init__(
        self,
        domain: '_Rectangle | _Triangle',
        preset: 'Preset',
        model: Model | None,
        elevator_limits: tuple[float, float] | None,
    ) -> None:
        self.domain, self.preset = domain, preset
        self.model, self.limits = model or Model(), elevator_limits
        self.loops: dict[tuple[float, float], Any] = {}

    def loops_at(self, coordinates):
        point = self.domain.point(coordinates)
        if point not in self.loops:
            speed, altitude = point
            self.loops[point] = condition_loops(
                speed, altitude, self.preset, self.model, self.limits
            )
        return self.loops[point]

    def factors(self, coordinates):
        return self.loops_at(coordinates).map_factors(self.domain.gains(coordinates))

    def inside(self, coordinates):
        return self.loops_at(coordinates).inside(self.domain.gains(coordinates))


def _certify_piece(cell, first, second, depth):
    """The pieces of the rectangle first x second of ``cell``'s coordinates, quartered where
    not certified down to MAX_DEPTH."""
    nodes = _points(first, second, NODES)
    checks = _points(first, second, CHECKS)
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
        return [cell.domain.piece(first, second, status, error)]
    a_mid, b_mid = 0.5 * (first[0] + first[1]), 0.5 * (second[0] + second[1])
    pieces = []
    for a_range in ((first[0], a_mid), (a_mid, first[1])):
        for b_range in ((second[0], b_mid), (b_mid, second[1])):
            pieces += _certify_piece(cell, a_range, b_range, depth + 1)
    return pieces


def certify_cell(task: tuple[Any, ...]) -> CellCertificate:
    """:class:`CellCertificate` of one cell: task (schedule, node_regions, preset, model,
    elevator_limits, i, j), the cell [V_i, V_i+1] x [h_j, h_j+1] (a worker runs this).

    A plain cell is searched in (V, h), held to the loosest regions of its corners; a
    triangulated cell triangle by triangle in the collapsed map's (s, t), each triangle held to
    the loosest regions of its vertices (:func:`gm_tuner.scheduling.cell_regions` at its
    centroid).
    """
    schedule, node_regions, preset, model, limits, i, j = task
    started = time.perf_counter()
    speeds = (float(schedule.speeds[i]), float(schedule.speeds[i + 1]))
    altitudes = (float(schedule.altitudes[j]), float(schedule.altitudes[j + 1]))
    triangles = tuple(int(t) for t in schedule.cell_triangle_indices(i, j))
    domains: list[_Rectangle | _Triangle] = [_Triangle(schedule, t) for t in triangles] or [
        _Rectangle(schedule, speeds, altitudes)
    ]
    pieces, evaluations = [], 0
    for domain in domains:
        regions = cell_regions(schedule, node_regions, *domain.centre)
        cell = _CellFunction(domain, with_stage_regions(preset, regions), model, limits)
        pieces += _certify_piece(cell, *domain.ranges, 0)
        evaluations += len(cell.loops)
    return CellCertificate(
        (i, j), tuple(pieces), evaluations, time.perf_counter() - started, triangles
    )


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
    interpolated gains held to the loosest regions of each plain cell's corners and of each
    triangle's vertices (``node_regions`` [i][j]: the regions per stage of ``preset`` grid
    node (i, j) was designed in; a schedule with mesh nodes adds the row [n_V][e] for mesh
    node e, :func:`gm_tuner.scheduling.node_region`).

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
                f'{certificate.status} ({certificate.evaluations} evaluations'
                + (f', {len(certificate.triangles)} triangles)' if certificate.triangles else ')')
            )

    return ScheduleCertificate(tuple(mapper(certify_cell, tasks, on_result=report)))


__all__ = [
    'CellCertificate',
    'Piece',
    'ScheduleCertificate',
    'TrianglePiece',
    'certify_cell',
    'certify_schedule',
    'collapsed_area',
    'collapsed_map',
    'collapsed_weights',
    'piece_status',
    'polynomial_lower_bound',
    'tensor_coefficients',
]
