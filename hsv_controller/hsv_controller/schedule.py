"""Gain schedules: gains tabulated over (V, h), bilinear on the grid's cells, linear on the
triangles of the cells refined.

A schedule holds the gains of a law (ten for the paper's; :class:`hsv_controller.gains.Gains`)
at every node of the tensor grid speeds x altitudes (m/s, m), and optionally at **mesh nodes**
added inside it. A cell of the grid is either plain, where each gain is interpolated
bilinearly in (V, h) between its four corners, or **triangulated**: covered exactly by
triangles whose vertices are grid and mesh nodes, each gain linear on each triangle
(barycentric weights). Gains are continuous across every cell edge: the triangulation is
conforming (no node lies on an edge of a triangle or of a plain cell without being one of its
vertices), so a designer can add nodes only where the designs change fast, instead of whole
rows and columns of the grid. Outside the grid the edge gains hold (V and h are clamped to the
grid), and the caller is told which coordinate was clamped so that it can warn.

Why (V, h) and not (Mach, dynamic pressure): the controller measures V and h directly, so it
needs no air-data model to schedule, and the grid is the envelope's own (docs/scheduling.md).

The schedule file is a ROS 2 parameter file of the controller node; ROS parameters are flat,
so every table is a list of n_V x n_h values in speed-major order (index i_V n_h + i_h)::

    hsv_controller:
      ros__parameters:
        schedule:
          speeds: [4000.0, 4500.0, 5000.0]
          altitudes: [30000.0, 33500.0]
          k_a_alpha: [...]    # 6 values
          ...                 # every gain of the law

A schedule with triangulated cells adds three lists: ``mesh_speeds`` and ``mesh_altitudes``
(the k mesh nodes), ``mesh_triangles`` (3 node indices per triangle; node i_V n_h + i_h is the
grid's, node n_V n_h + e the e-th mesh node); every gain's list then holds the n_V n_h grid
values followed by the k mesh values. Plain cells are those no triangle lies in.
"""

import dataclasses
import math
import pathlib
from collections.abc import Mapping
from typing import Any

import numpy as np
import yaml
from hsv_sim.contract.params_file import node_parameters

from hsv_controller import loops
from hsv_controller.gains import NODE_NAME, Gains, check_gain
from hsv_controller.loops import LawDefinition

AXES = ('speeds', 'altitudes')
MESH_KEYS = ('mesh_speeds', 'mesh_altitudes', 'mesh_triangles')
SCHEDULE_KEY = 'schedule'
_AREA_TOLERANCE = 1e-9  # relative: a triangulated cell's triangles add up to its area


def schedule_keys(law: LawDefinition = loops.LAW) -> tuple[str, ...]:
    """The keys of a schedule of ``law``: the axes, the mesh's (optional), one table per gain."""
    return (*AXES, *MESH_KEYS, *law.gain_names)


class ScheduleError(ValueError):
    """A schedule that cannot be used, with the reason."""


def _numbers(name: str, values: Any) -> np.ndarray:  # any parameter value, checked here
    """The finite numbers of the list ``values`` as a 1-D array; ScheduleError otherwise."""
    if isinstance(values, str | bytes) or not hasattr(values, '__len__'):
        raise ScheduleError(f'schedule {name} must be a list of numbers, not {values!r}')
    if any(isinstance(v, bool) or not isinstance(v, int | float) for v in values):
        raise ScheduleError(f'schedule {name} must hold numbers only: {list(values)}')
    array = np.asarray(values, dtype=float).ravel()
    if not np.all(np.isfinite(array)):
        raise ScheduleError(f'schedule {name} holds a non-finite value: {array.tolist()}')
    return array


def _breakpoints(name: str, values: Any) -> np.ndarray:
    array = _numbers(name, values)
    if array.size < 1:
        raise ScheduleError(f'schedule {name} is empty')
    steps = np.diff(array)
    if np.any(steps <= 0.0):
        k = int(np.argmax(steps <= 0.0))
        word = 'repeated' if steps[k] == 0.0 else 'unsorted'
        raise ScheduleError(
            f'schedule {name} must be strictly increasing: {word} breakpoint '
            f'{array[k + 1]:g} after {array[k]:g} (index {k + 1})'
        )
    return array


def cell(axis: np.ndarray, value: float) -> tuple[int, int, float]:
    """(k0, k1, fraction): ``value`` clamped to the breakpoints ``axis`` lies ``fraction`` of
    the way from axis[k0] to axis[k1] (k1 = k0 + 1; k0 = k1 = 0 on a single breakpoint).

    Plain code that numba compiles unchanged: the batch simulator looks its samples' gains up
    with this very function (:mod:`hsv_controller.batch`).
    """
    value = min(max(value, axis[0]), axis[-1])
    if axis.size == 1:
        return 0, 0, 0.0
    k = min(np.searchsorted(axis, value, side='right') - 1, axis.size - 2)
    k = max(k, 0)
    return k, k + 1, (value - axis[k]) / (axis[k + 1] - axis[k])  # type: ignore[return-value, operator, index]


def barycentric(
    node_speeds: np.ndarray,
    node_altitudes: np.ndarray,
    a: int,
    b: int,
    c: int,
    speed: float,
    altitude: float,
) -> tuple[float, float, float]:
    """The barycentric coordinates (l_a, l_b, l_c) of (V, h) in the triangle of nodes a, b, c:
    (V, h) = l_a P_a + l_b P_b + l_c P_c with l_a + l_b + l_c = 1 (all >= 0 inside).

    Plain code that numba compiles unchanged (:func:`locate`).
    """
    xa, ya = node_speeds[a], node_altitudes[a]
    db_x, db_y = node_speeds[b] - xa, node_altitudes[b] - ya
    dc_x, dc_y = node_speeds[c] - xa, node_altitudes[c] - ya
    dx, dy = speed - xa, altitude - ya
    det = db_x * dc_y - dc_x * db_y
    l_b = (dx * dc_y - dc_x * dy) / det
    l_c = (db_x * dy - dx * db_y) / det
    return 1.0 - l_b - l_c, l_b, l_c


def triangle_weights(
    node_speeds: np.ndarray,
    node_altitudes: np.ndarray,
    triangles: np.ndarray,
    candidates: np.ndarray,
    speed: float,
    altitude: float,
) -> tuple[int, int, int, int, float, float, float, float]:
    """(n0, n1, n2, n0, l0, l1, l2, 0.0): the vertices of the triangle of ``candidates``
    (rows of ``triangles``) that holds (V, h), and its barycentric coordinates: the one whose
    smallest coordinate is largest, so that a point on a shared edge takes either neighbour's
    equal value (:func:`locate`'s layout).

    Plain code that numba compiles unchanged (:func:`locate`).
    """
    best, best_t = -np.inf, candidates[0]
    l0, l1, l2 = 1.0, 0.0, 0.0
    for t in candidates:
        m0, m1, m2 = barycentric(
            node_speeds, node_altitudes, triangles[t, 0], triangles[t, 1], triangles[t, 2],
            speed, altitude,
        )  # fmt: skip
        smallest = min(m0, m1, m2)
        if smallest > best:
            best, best_t, l0, l1, l2 = smallest, t, m0, m1, m2
    t0, t1, t2 = triangles[best_t, 0], triangles[best_t, 1], triangles[best_t, 2]
    return t0, t1, t2, t0, l0, l1, l2, 0.0


def locate(
    speeds: np.ndarray,
    altitudes: np.ndarray,
    node_speeds: np.ndarray,
    node_altitudes: np.ndarray,
    triangles: np.ndarray,
    cell_start: np.ndarray,
    cell_triangles: np.ndarray,
    speed: float,
    altitude: float,
) -> tuple[int, int, int, int, float, float, float, float]:
    """(n0, n1, n2, n3, c0, c1, c2, c3): the gain at (V, h), clamped to the grid, is
    sum_k c_k g[n_k] over the schedule's nodes (grid node (i, j) is i n_h + j, mesh nodes
    follow; :attr:`Schedule.node_speeds`).

    In a plain cell the four corners with the bilinear weights (1-u)(1-w), (1-u)w, u(1-w),
    uw; in a triangulated cell the three vertices of the triangle that holds (V, h) with its
    barycentric coordinates (c3 = 0): of the cell's triangles (``cell_triangles[cell_start[c]
    : cell_start[c + 1]]`` for cell c = i0 (n_h - 1) + j0), the one whose smallest coordinate
    is largest, so that a point on a shared edge takes either neighbour's equal value.

    Plain code that numba compiles unchanged: the batch simulator looks its samples' gains up
    with this very function (:mod:`hsv_controller.batch`).
    """
    i0, i1, u = cell(speeds, speed)
    j0, j1, w = cell(altitudes, altitude)
    n_h = altitudes.size
    if speeds.size > 1 and n_h > 1:
        c = i0 * (n_h - 1) + j0
        first, last = cell_start[c], cell_start[c + 1]
        if last > first:
            v = min(max(speed, speeds[0]), speeds[-1])
            a = min(max(altitude, altitudes[0]), altitudes[-1])
            return triangle_weights(
                node_speeds, node_altitudes, triangles, cell_triangles[first:last], v, a
            )
    return (
        i0 * n_h + j0,
        i0 * n_h + j1,
        i1 * n_h + j0,
        i1 * n_h + j1,
        (1 - u) * (1 - w),
        (1 - u) * w,
        u * (1 - w),
        u * w,
    )


def _gain_values(
    name: str, values: Any, count: int, shape: tuple[int, int], mesh: int
) -> np.ndarray:
    flat = list(np.ravel(values)) if isinstance(values, np.ndarray) else values
    if isinstance(flat, str | bytes) or not hasattr(flat, '__len__'):
        raise ScheduleError(f'schedule gain {name} must be a list of numbers')
    if len(flat) != count:
        grid = f'the grid of {shape[0]} speeds x {shape[1]} altitudes'
        needs = f'{grid} and {mesh} mesh nodes need {count}' if mesh else f'{grid} needs {count}'
        raise ScheduleError(f'schedule gain {name} has {len(flat)} values; {needs}')
    for k, value in enumerate(flat):
        try:
            check_gain(name, float(value) if isinstance(value, np.floating) else value)
        except ValueError as exc:
            raise ScheduleError(f'schedule {exc} (node {k})') from None
    return np.asarray(flat, dtype=float)


def _mesh_nodes(speeds: Any, altitudes: Any) -> tuple[np.ndarray, np.ndarray]:
    arrays = [_numbers('mesh_speeds', speeds), _numbers('mesh_altitudes', altitudes)]
    if arrays[0].size != arrays[1].size:
        raise ScheduleError(
            f'schedule mesh_speeds has {arrays[0].size} values and mesh_altitudes '
            f'{arrays[1].size}: one of each per mesh node'
        )
    return arrays[0], arrays[1]


def _mesh_triangles(values: Any, nodes: int) -> np.ndarray:
    if isinstance(values, str | bytes) or not hasattr(values, '__len__'):
        raise ScheduleError(
            f'schedule mesh_triangles must be a list of node indices, not {values!r}'
        )
    flat = list(np.ravel(values)) if isinstance(values, np.ndarray) else list(values)
    if any(isinstance(v, bool) or not isinstance(v, int | np.integer) for v in flat):
        raise ScheduleError('schedule mesh_triangles must hold node indices (integers) only')
    if len(flat) % 3:
        raise ScheduleError(f'schedule mesh_triangles has {len(flat)} indices: 3 per triangle')
    triangles = np.asarray(flat, dtype=np.int64).reshape(-1, 3)
    bad = (triangles < 0) | (triangles >= nodes)
    if bad.any():
        t = int(np.argmax(bad.any(axis=1)))
        raise ScheduleError(
            f'schedule triangle {t} has node index {triangles[t].tolist()} outside 0..{nodes - 1}'
        )
    return triangles


@dataclasses.dataclass(frozen=True)
class Schedule:
    """Gains of ``law`` on the nodes of speeds x altitudes and on the mesh nodes.

    ``tables[name]`` has shape (n_V, n_h) (the grid's nodes) and ``node_tables[name]`` shape
    (n_V n_h + k,) (the grid's nodes, then the mesh nodes in the order of ``mesh_speeds`` and
    ``mesh_altitudes``, m/s and m);
    ``mesh_triangles`` (m, 3) holds the node indices of the triangles of the triangulated
    cells (the module's docstring). Given to the constructor, ``tables[name]`` is the grid's
    n_V x n_h values (an (n_V, n_h) array, or a flat list in speed-major order) followed, when
    there are mesh nodes, by their k values.
    """

    speeds: np.ndarray
    altitudes: np.ndarray
    tables: dict
    law: LawDefinition = dataclasses.field(default=loops.LAW, repr=False, compare=False)
    mesh_speeds: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    mesh_altitudes: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    mesh_triangles: np.ndarray = dataclasses.field(
        default_factory=lambda: np.zeros((0, 3), dtype=np.int64)
    )
    node_tables: dict = dataclasses.field(init=False, repr=False, compare=False)
    node_speeds: np.ndarray = dataclasses.field(init=False, repr=False, compare=False)
    node_altitudes: np.ndarray = dataclasses.field(init=False, repr=False, compare=False)
    cell_start: np.ndarray = dataclasses.field(init=False, repr=False, compare=False)
    cell_triangles: np.ndarray = dataclasses.field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        names = self.law.gain_names
        speeds = _breakpoints('speeds', self.speeds)
        altitudes = _breakpoints('altitudes', self.altitudes)
        mesh_speeds, mesh_altitudes = _mesh_nodes(self.mesh_speeds, self.mesh_altitudes)
        shape = (speeds.size, altitudes.size)
        grid_nodes = shape[0] * shape[1]
        triangles = _mesh_triangles(self.mesh_triangles, grid_nodes + mesh_speeds.size)
        object.__setattr__(self, 'speeds', speeds)
        object.__setattr__(self, 'altitudes', altitudes)
        object.__setattr__(self, 'mesh_speeds', mesh_speeds)
        object.__setattr__(self, 'mesh_altitudes', mesh_altitudes)
        object.__setattr__(self, 'mesh_triangles', triangles)
        missing = [name for name in names if name not in self.tables]
        unknown = sorted(set(self.tables) - set(names))
        if missing:
            raise ScheduleError(f'schedule lacks the gain(s) {missing}')
        if unknown:
            raise ScheduleError(f'schedule has unknown gain(s) {unknown}; known: {list(names)}')
        count = grid_nodes + mesh_speeds.size
        node_tables = {
            name: _gain_values(name, self.tables[name], count, shape, mesh_speeds.size)
            for name in names
        }
        object.__setattr__(self, 'node_tables', node_tables)
        object.__setattr__(
            self, 'tables', {name: v[:grid_nodes].reshape(shape) for name, v in node_tables.items()}
        )
        grid_v, grid_h = np.meshgrid(speeds, altitudes, indexing='ij')
        object.__setattr__(self, 'node_speeds', np.concatenate([grid_v.ravel(), mesh_speeds]))
        object.__setattr__(self, 'node_altitudes', np.concatenate([grid_h.ravel(), mesh_altitudes]))
        start, order = _triangulated_cells(self)
        object.__setattr__(self, 'cell_start', start)
        object.__setattr__(self, 'cell_triangles', order)

    @property
    def shape(self) -> tuple[int, int]:
        return (self.speeds.size, self.altitudes.size)

    @property
    def node_count(self) -> int:
        """Grid nodes and mesh nodes."""
        return self.node_speeds.size

    def node_gains(self, i: int, j: int | None = None) -> Gains:
        """The gains at grid node (speeds[i], altitudes[j]), or at node i of all nodes (grid
        nodes i_V n_h + i_h, then the mesh nodes) when j is None."""
        k = i if j is None else i * self.altitudes.size + j
        return Gains(self.law, **{name: float(self.node_tables[name][k]) for name in self.tables})

    def cell_triangle_indices(self, i: int, j: int) -> np.ndarray:
        """The triangles (rows of ``mesh_triangles``) of cell [V_i, V_i+1] x [h_j, h_j+1];
        empty for a plain (bilinear) cell."""
        c = i * (self.altitudes.size - 1) + j
        return self.cell_triangles[self.cell_start[c] : self.cell_start[c + 1]]

    def weights(self, speed: float, altitude: float) -> tuple[np.ndarray, np.ndarray]:
        """(nodes, weights): the gains at (V, h), clamped to the grid, are the weights' sums
        of the nodes' gains (:func:`locate`)."""
        located = locate(
            self.speeds,
            self.altitudes,
            self.node_speeds,
            self.node_altitudes,
            self.mesh_triangles,
            self.cell_start,
            self.cell_triangles,
            float(speed),
            float(altitude),
        )
        return np.array(located[:4]), np.array(located[4:])

    def gains(self, speed: float, altitude: float) -> tuple[Gains, tuple[str, ...]]:
        """(Gains, clamped): the interpolated gains at (V, h); ``clamped`` names the clamped
        axes.

        V (m/s) and h (m) outside the breakpoints are clamped to the edge (edge gains hold).
        """
        clamped = []
        for name, axis, value in (('V', self.speeds, speed), ('h', self.altitudes, altitude)):
            value = float(value)
            if not math.isfinite(value):
                raise ScheduleError(f'schedule lookup at non-finite {name} = {value}')
            if value < axis[0] or value > axis[-1]:
                clamped.append(name)
        nodes, weights = self.weights(speed, altitude)
        values = {
            name: float(
                sum(weights[k] * table[nodes[k]] for k in range(4))  # fixed order: reproducible
            )
            for name, table in self.node_tables.items()
        }
        return Gains(self.law, **values), tuple(clamped)

    def as_parameters(self) -> dict[str, list]:
        """{'speeds': [...], 'altitudes': [...], gain: [...]} (flat, speed-major), with the
        mesh's lists when there are mesh nodes."""
        parameters: dict[str, list] = {
            'speeds': self.speeds.tolist(),
            'altitudes': self.altitudes.tolist(),
        }
        if self.mesh_triangles.size:
            parameters['mesh_speeds'] = self.mesh_speeds.tolist()
            parameters['mesh_altitudes'] = self.mesh_altitudes.tolist()
            parameters['mesh_triangles'] = self.mesh_triangles.ravel().tolist()
        parameters.update({name: table.tolist() for name, table in self.node_tables.items()})
        return parameters

    @classmethod
    def from_parameters(
        cls, mapping: Mapping[str, Any], where: str = 'schedule', law: LawDefinition = loops.LAW
    ) -> 'Schedule':
        """From {'speeds', 'altitudes', gain...} of ``law``'s gains, and optionally the mesh's
        lists (all three, or all three empty); ScheduleError naming ``where`` and the reason."""
        keys = schedule_keys(law)
        if not isinstance(mapping, dict):
            raise ScheduleError(f'{where}: expected a mapping of {list(keys)}')
        required = [key for key in keys if key not in MESH_KEYS]
        missing = [key for key in required if key not in mapping]
        unknown = sorted(set(mapping) - set(keys))
        if missing:
            raise ScheduleError(f'{where}: missing key(s) {missing}')
        if unknown:
            raise ScheduleError(f'{where}: unknown key(s) {unknown}; use {list(keys)}')
        mesh = {key: mapping[key] for key in MESH_KEYS if key in mapping}
        given = [key for key, value in mesh.items() if not _empty(value)]
        if given and len(given) < len(MESH_KEYS):
            lacking = [key for key in MESH_KEYS if key not in given]
            raise ScheduleError(f'{where}: the mesh needs {lacking} as well as {given}')
        try:
            return cls(
                speeds=mapping['speeds'],
                altitudes=mapping['altitudes'],
                tables={name: mapping[name] for name in law.gain_names},
                law=law,
                **({key: mesh[key] for key in MESH_KEYS} if given else {}),
            )
        except ScheduleError as exc:
            raise ScheduleError(f'{where}: {exc}') from None


def _empty(value: Any) -> bool:
    return hasattr(value, '__len__') and not isinstance(value, str | bytes) and len(value) == 0


def _areas(v: np.ndarray, h: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """The areas (m/s m) of the triangles (rows of node indices) with vertices (v, h)."""
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    return 0.5 * np.abs((v[b] - v[a]) * (h[c] - h[a]) - (v[c] - v[a]) * (h[b] - h[a]))


def _triangulated_cells(schedule: Schedule) -> tuple[np.ndarray, np.ndarray]:
    """(cell_start, cell_triangles) of :func:`locate`, after checking that the triangles tile
    their cells conformingly; ScheduleError naming the triangle or node otherwise."""
    speeds, altitudes = schedule.speeds, schedule.altitudes
    triangles = schedule.mesh_triangles
    v, h = schedule.node_speeds, schedule.node_altitudes
    n_cells = max(speeds.size - 1, 0) * max(altitudes.size - 1, 0)
    if triangles.size and n_cells == 0:
        raise ScheduleError('schedule mesh_triangles need at least two speeds and two altitudes')
    cells = np.zeros(len(triangles), dtype=np.int64)
    areas = _areas(v, h, triangles)
    for t, (a, b, c) in enumerate(triangles):
        if len({int(a), int(b), int(c)}) < 3:
            raise ScheduleError(f'schedule triangle {t} repeats a node: {triangles[t].tolist()}')
        area = areas[t]
        i0, i1, _ = cell(speeds, (v[a] + v[b] + v[c]) / 3.0)
        j0, j1, _ = cell(altitudes, (h[a] + h[b] + h[c]) / 3.0)
        cell_area = (speeds[i1] - speeds[i0]) * (altitudes[j1] - altitudes[j0])
        if area <= _AREA_TOLERANCE * cell_area:
            raise ScheduleError(f'schedule triangle {t} has no area: nodes {triangles[t].tolist()}')
        corners = triangles[t]
        inside = (
            (v[corners] >= speeds[i0]) & (v[corners] <= speeds[i1])
            & (h[corners] >= altitudes[j0]) & (h[corners] <= altitudes[j1])
        )  # fmt: skip
        if not inside.all():
            raise ScheduleError(
                f'schedule triangle {t} (nodes {triangles[t].tolist()}) crosses the edge of '
                f'the cell [{speeds[i0]:g}, {speeds[i1]:g}] m/s x '
                f'[{altitudes[j0]:g}, {altitudes[j1]:g}] m'
            )
        cells[t] = i0 * (altitudes.size - 1) + j0
    order = np.argsort(cells, kind='stable')
    start = np.zeros(n_cells + 1, dtype=np.int64)
    np.add.at(start, cells + 1, 1)
    start = np.cumsum(start)
    for c in np.unique(cells):
        i, j = divmod(int(c), altitudes.size - 1)
        _check_cell_tiling(schedule, i, j, order[start[c] : start[c + 1]])
    used = np.zeros(schedule.node_speeds.size, dtype=bool)
    used[triangles.ravel()] = True
    grid_nodes = speeds.size * altitudes.size
    unused = np.flatnonzero(~used[grid_nodes:])
    if unused.size:
        e = int(unused[0])
        raise ScheduleError(
            f'schedule mesh node {grid_nodes + e} (V {schedule.mesh_speeds[e]:g} m/s, '
            f'h {schedule.mesh_altitudes[e]:g} m) is a vertex of no triangle'
        )
    for e in range(schedule.mesh_speeds.size):
        _check_node_conforms(schedule, grid_nodes + e, start)
    return start, order


def _check_cell_tiling(schedule: Schedule, i: int, j: int, members: np.ndarray) -> None:
    """The cell's triangles add up to its area, and no node of the cell lies on one of them
    without being its vertex (no overlap, no hanging node)."""
    v, h = schedule.node_speeds, schedule.node_altitudes
    v0, v1 = schedule.speeds[i], schedule.speeds[i + 1]
    h0, h1 = schedule.altitudes[j], schedule.altitudes[j + 1]
    cell_area = (v1 - v0) * (h1 - h0)
    corners = schedule.mesh_triangles[members]
    areas = _areas(v, h, corners)
    where = f'cell [{v0:g}, {v1:g}] m/s x [{h0:g}, {h1:g}] m'
    if abs(areas.sum() - cell_area) > _AREA_TOLERANCE * cell_area:
        raise ScheduleError(
            f'schedule triangles of the {where} cover {areas.sum() / cell_area:.6g} of it, not 1'
        )
    in_cell = np.flatnonzero((v >= v0) & (v <= v1) & (h >= h0) & (h <= h1))
    for t, row in zip(members, corners, strict=True):
        for node in in_cell:
            if node in row:
                continue
            weights = barycentric(v, h, row[0], row[1], row[2], v[node], h[node])
            if min(weights) >= -_AREA_TOLERANCE:
                raise ScheduleError(
                    f'schedule node {int(node)} (V {v[node]:g} m/s, h {h[node]:g} m) lies on '
                    f'triangle {int(t)} of the {where} without being its vertex'
                )


def _check_node_conforms(schedule: Schedule, node: int, start: np.ndarray) -> None:
    """Every cell whose closed rectangle holds the mesh node is triangulated (a plain cell's
    bilinear edge would not pass through the node's own gains)."""
    speeds, altitudes = schedule.speeds, schedule.altitudes
    v, h = schedule.node_speeds[node], schedule.node_altitudes[node]
    for i in range(speeds.size - 1):
        if not speeds[i] <= v <= speeds[i + 1]:
            continue
        for j in range(altitudes.size - 1):
            c = i * (altitudes.size - 1) + j
            if altitudes[j] <= h <= altitudes[j + 1] and start[c] == start[c + 1]:
                raise ScheduleError(
                    f'schedule mesh node {node} (V {v:g} m/s, h {h:g} m) lies on the plain '
                    f'cell [{speeds[i]:g}, {speeds[i + 1]:g}] m/s x '
                    f'[{altitudes[j]:g}, {altitudes[j + 1]:g}] m: triangulate that cell too'
                )


def schedule_document(schedule: Schedule) -> dict[str, Any]:
    """The parameter-file document of ``schedule`` for the controller node."""
    return {NODE_NAME: {'ros__parameters': {SCHEDULE_KEY: schedule.as_parameters()}}}


def save_schedule(path: str | pathlib.Path, schedule: Schedule) -> None:
    text = yaml.safe_dump(schedule_document(schedule), sort_keys=False, default_flow_style=None)
    pathlib.Path(path).write_text(text)


def load_schedule(
    path: str | pathlib.Path, namespace: str = '/', law: LawDefinition = loops.LAW
) -> Schedule:
    """The schedule of a parameter file (``hsv_controller: ros__parameters: schedule:``), read
    as the controller node in ``namespace`` reads it (hsv_sim.contract.params_file: ``/**``,
    ``/ns/hsv_controller``, ...; the node's parameters ``schedule.speeds`` and so on).

    Raises ScheduleError with the path and the reason (unreadable file, no schedule, bad keys,
    unsorted or repeated breakpoints, a missing or non-finite gain).
    """
    try:
        parameters = node_parameters(path, NODE_NAME, namespace, what='schedule file')
    except ValueError as exc:
        raise ScheduleError(str(exc)) from None
    prefix = f'{SCHEDULE_KEY}.'
    mapping = {k[len(prefix) :]: v for k, v in parameters.items() if k.startswith(prefix)}
    if not mapping:
        raise ScheduleError(f'schedule file {path} has no {SCHEDULE_KEY!r} map')
    return Schedule.from_parameters(mapping, where=f'schedule file {path}', law=law)
