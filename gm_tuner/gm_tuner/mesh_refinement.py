"""Local refinement of a schedule's cells into a conforming triangulation (docs/scheduling.md).

A schedule (:class:`hsv_controller.schedule.Schedule`) is a tensor grid of nodes whose cells
are plain (bilinear) or triangulated. :func:`refine_mesh` refines chosen plain cells and
triangles by **longest-edge bisection** (Rivara's LEPP algorithm, Rivara 1997): a triangle is
split through the midpoint of its longest edge; where that edge is shared with a neighbour
whose own longest edge it is not, the neighbour is refined first, along its longest-edge
propagation path, so that every edge bisected is bisected on both sides and no node hangs on
another triangle's edge (the mesh stays conforming). A plain cell that is refined, or that
lies across an edge to be bisected, is first split into two triangles along its diagonal from
(V_i, h_j) to (V_i+1, h_j+1). Every new node is the midpoint of an edge.

Edge lengths are measured in coordinates normalised by the grid's mean cell sizes (V / dV,
h / dh), so that "longest" compares a cell's width and height on the same footing; ties are
broken by the edge's node indices, a total order on the edges (LEPP then terminates: the
longest edge grows strictly along a path).

Pure numerics: arrays in, arrays out; node indices as the schedule numbers them (grid node
(i_V, i_h) is i_V n_h + i_h, mesh node e is n_V n_h + e).
"""

import dataclasses
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt


@dataclasses.dataclass(frozen=True)
class Mesh:
    """The mesh nodes (m/s, m) and the triangles (node indices, counter-clockwise) of a
    schedule's triangulated cells: ``Schedule(..., mesh_speeds, mesh_altitudes,
    mesh_triangles)``. ``parents[e]`` is the pair of nodes mesh node e is the midpoint of."""

    mesh_speeds: npt.NDArray[np.float64]
    mesh_altitudes: npt.NDArray[np.float64]
    triangles: npt.NDArray[np.int64]
    parents: npt.NDArray[np.int64]

    @property
    def node_count(self) -> int:
        return self.mesh_speeds.size


class _Triangulation:
    """A mutable conforming triangulation of some cells of a tensor grid."""

    def __init__(
        self,
        speeds: npt.ArrayLike,
        altitudes: npt.ArrayLike,
        mesh_speeds: npt.NDArray[np.float64],
        mesh_altitudes: npt.NDArray[np.float64],
        triangles: npt.NDArray[np.int64],
        parents: npt.NDArray[np.int64],
    ) -> None:
        self.speeds = np.asarray(speeds, dtype=float)
        self.altitudes = np.asarray(altitudes, dtype=float)
        self.n_h = self.altitudes.size
        self.grid_nodes = self.speeds.size * self.n_h
        grid_v, grid_h = np.meshgrid(self.speeds, self.altitudes, indexing='ij')
        self.v = [*grid_v.ravel().tolist(), *np.asarray(mesh_speeds, dtype=float).tolist()]
        self.h = [*grid_h.ravel().tolist(), *np.asarray(mesh_altitudes, dtype=float).tolist()]
        known = [tuple(int(n) for n in pair) for pair in np.reshape(parents, (-1, 2))]
        # A mesh read from a file does not say whose midpoint a node is: (-1, -1).
        self.parents = (known + [(-1, -1)] * len(mesh_speeds))[: len(mesh_speeds)]
        self.scale = (
            float(np.mean(np.diff(self.speeds))) if self.speeds.size > 1 else 1.0,
            float(np.mean(np.diff(self.altitudes))) if self.n_h > 1 else 1.0,
        )
        self.triangles: dict[int, tuple[int, int, int]] = {}
        self.edges: dict[tuple[int, int], set[int]] = {}
        self.midpoints = {
            _edge(*pair): self.grid_nodes + e for e, pair in enumerate(self.parents) if pair[0] >= 0
        }
        self._next = 0
        self.cells_split: set[tuple[int, int]] = set()
        for triangle in np.reshape(triangles, (-1, 3)).tolist():
            self.cells_split.add(self.cell_of(triangle))
            self._add(tuple(triangle))

    def cell_of(self, triangle: Sequence[int]) -> tuple[int, int]:
        v = sum(self.v[n] for n in triangle) / 3.0
        h = sum(self.h[n] for n in triangle) / 3.0
        i = int(np.clip(np.searchsorted(self.speeds, v) - 1, 0, self.speeds.size - 2))
        j = int(np.clip(np.searchsorted(self.altitudes, h) - 1, 0, self.n_h - 2))
        return i, j

    def _add(self, triangle: Sequence[int]) -> int:
        a, b, c = triangle
        cross = (self.v[b] - self.v[a]) * (self.h[c] - self.h[a]) - (self.v[c] - self.v[a]) * (
            self.h[b] - self.h[a]
        )
        ordered = (a, c, b) if cross < 0.0 else (a, b, c)
        key = self._next
        self._next = key + 1
        self.triangles[key] = ordered
        for edge in _edges(ordered):
            self.edges.setdefault(edge, set()).add(key)
        return key

    def _remove(self, key: int) -> None:
        for edge in _edges(self.triangles.pop(key)):
            self.edges[edge].discard(key)

    def split_cell(self, i: int, j: int) -> None:
        """Split plain cell (i, j) into two triangles along its rising diagonal."""
        if (i, j) in self.cells_split:
            return
        self.cells_split.add((i, j))
        n00, n01 = i * self.n_h + j, i * self.n_h + j + 1
        n10, n11 = n00 + self.n_h, n01 + self.n_h
        self._add((n00, n10, n11))
        self._add((n00, n11, n01))

    def length(self, edge: tuple[int, int]) -> tuple[float, tuple[int, int]]:
        a, b = edge
        dv = (self.v[b] - self.v[a]) / self.scale[0]
        dh = (self.h[b] - self.h[a]) / self.scale[1]
        return (dv * dv + dh * dh, edge)

    def longest(self, key: int) -> tuple[int, int]:
        return max(_edges(self.triangles[key]), key=self.length)

    def neighbour(self, key: int, edge: tuple[int, int]) -> int | None:
        """The triangle across ``edge`` from triangle ``key`` (a plain cell there is split
        first), or None on the grid's boundary."""
        others = self.edges[edge] - {key}
        if others:
            return next(iter(others))
        cell = self._cell_across(key, edge)
        if cell is None:
            return None
        self.split_cell(*cell)
        others = self.edges[edge] - {key}
        return next(iter(others)) if others else None

    def _cell_across(self, key, edge):
        """The plain cell across a triangle's edge on a grid line, or None (boundary)."""
        a, b = edge
        i, j = self.cell_of(self.triangles[key])
        if self.v[a] == self.v[b] == self.speeds[i]:
            return (i - 1, j) if i > 0 else None
        if self.v[a] == self.v[b] == self.speeds[i + 1]:
            return (i + 1, j) if i + 2 < self.speeds.size else None
        if self.h[a] == self.h[b] == self.altitudes[j]:
            return (i, j - 1) if j > 0 else None
        if self.h[a] == self.h[b] == self.altitudes[j + 1]:
            return (i, j + 1) if j + 2 < self.n_h else None
        return None

    def bisect(self, key: int, edge: tuple[int, int]) -> None:
        """Split triangle ``key`` through the midpoint of ``edge`` (made once per edge)."""
        if edge not in self.midpoints:
            self.midpoints[edge] = len(self.v)
            self.v.append(0.5 * (self.v[edge[0]] + self.v[edge[1]]))
            self.h.append(0.5 * (self.h[edge[0]] + self.h[edge[1]]))
            self.parents.append(edge)
        middle = self.midpoints[edge]
        (opposite,) = set(self.triangles[key]) - set(edge)
        self._remove(key)
        self._add((edge[0], middle, opposite))
        self._add((middle, edge[1], opposite))

    def refine(self, key: int) -> None:
        """Rivara's LEPP refinement: bisect triangle ``key`` conformingly."""
        while key in self.triangles:
            path = [key]
            while True:
                current = path[-1]
                edge = self.longest(current)
                other = self.neighbour(current, edge)
                if other is None:
                    self.bisect(current, edge)
                    break
                if self.longest(other) == edge:
                    self.bisect(current, edge)
                    self.bisect(other, edge)
                    break
                path.append(other)

    def mesh(self) -> Mesh:
        extra = slice(self.grid_nodes, None)
        return Mesh(
            np.asarray(self.v[extra], dtype=float),
            np.asarray(self.h[extra], dtype=float),
            np.asarray(list(self.triangles.values()), dtype=np.int64).reshape(-1, 3),
            np.asarray(self.parents, dtype=np.int64).reshape(-1, 2),
        )


def _edge(a: int, b: int) -> tuple[int, int]:
    return (a, b) if a < b else (b, a)


def _edges(triangle):
    a, b, c = triangle
    return (_edge(a, b), _edge(b, c), _edge(c, a))


def empty_mesh() -> Mesh:
    """No triangulated cell."""
    return Mesh(np.zeros(0), np.zeros(0), np.zeros((0, 3), np.int64), np.zeros((0, 2), np.int64))


def mesh_of(schedule: Any) -> Mesh:
    """The :class:`Mesh` of a :class:`hsv_controller.schedule.Schedule` (parents unknown:
    -1)."""
    count = schedule.mesh_speeds.size
    return Mesh(
        np.asarray(schedule.mesh_speeds, dtype=float),
        np.asarray(schedule.mesh_altitudes, dtype=float),
        np.asarray(schedule.mesh_triangles, dtype=np.int64).reshape(-1, 3),
        np.full((count, 2), -1, dtype=np.int64),
    )


def refine_mesh(
    speeds: npt.ArrayLike,
    altitudes: npt.ArrayLike,
    mesh: Mesh | None = None,
    cells: Iterable[tuple[int, int]] = (),
    triangles: Iterable[int] = (),
) -> Mesh:
    """The mesh of a schedule on the grid speeds x altitudes (m/s, m) with ``mesh`` (None:
    no triangulated cell yet), its plain ``cells`` (i_V, i_h) and its ``triangles`` (rows of
    ``mesh.triangles``) refined by longest-edge bisection, conformingly.

    A plain cell refined is split into two triangles and both are bisected (a node at its
    centre); a triangle is bisected through its longest edge, its neighbours first where
    that edge is not theirs (the module's docstring). The nodes of ``mesh`` keep their
    indices; the new ones follow, each the midpoint of an edge (``Mesh.parents``).
    """
    before = mesh or empty_mesh()
    work = _Triangulation(
        speeds,
        altitudes,
        before.mesh_speeds,
        before.mesh_altitudes,
        before.triangles,
        before.parents,
    )
    marked = sorted({int(t) for t in triangles})
    if any(t < 0 or t >= len(before.triangles) for t in marked):
        raise ValueError(f'no triangle {marked} in a mesh of {len(before.triangles)}')
    for i, j in sorted({(int(i), int(j)) for i, j in cells}):
        if not (0 <= i < work.speeds.size - 1 and 0 <= j < work.n_h - 1):
            raise ValueError(f'no cell ({i}, {j}) in a grid of {work.speeds.size} x {work.n_h}')
        if (i, j) in work.cells_split:
            continue
        first = work._next
        work.split_cell(i, j)
        for key in (first, first + 1):
            work.refine(key)
    for key in marked:
        work.refine(key)
    return work.mesh()
