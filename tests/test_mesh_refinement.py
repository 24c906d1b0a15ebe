"""Longest-edge refinement of a schedule's cells (gm_tuner.mesh_refinement), against geometry
computed here: the triangles' areas add up to their cells', every point of a random sample of
the grid lies in exactly one triangle or plain cell, no node lies inside an edge (conforming),
every new node is the midpoint of an edge."""

import collections

import numpy as np
import pytest
from gm_tuner.mesh_refinement import empty_mesh, mesh_of, refine_mesh
from hsv_controller.schedule import Schedule

from hsv_controller import loops

SPEEDS = np.array([2500.0, 3000.0, 3250.0, 4000.0, 4500.0])
ALTITUDES = np.array([30000.0, 31500.0, 33500.0, 34000.0])


def _nodes(mesh):
    grid_v, grid_h = np.meshgrid(SPEEDS, ALTITUDES, indexing='ij')
    return (
        np.concatenate([grid_v.ravel(), mesh.mesh_speeds]),
        np.concatenate([grid_h.ravel(), mesh.mesh_altitudes]),
    )


def _refined(rounds, seed=0):
    """A mesh refined ``rounds`` times at random triangles and cells."""
    rng = np.random.default_rng(seed)
    mesh = refine_mesh(SPEEDS, ALTITUDES, cells=[(1, 1)])
    for _ in range(rounds):
        marked = rng.choice(len(mesh.triangles), size=max(1, len(mesh.triangles) // 3))
        cells = [(int(rng.integers(0, 4)), int(rng.integers(0, 3)))]
        mesh = refine_mesh(SPEEDS, ALTITUDES, mesh, cells=cells, triangles=marked)
    return mesh


def _triangle_area(v, h, triangle):
    a, b, c = triangle
    return 0.5 * ((v[b] - v[a]) * (h[c] - h[a]) - (v[c] - v[a]) * (h[b] - h[a]))


def _cells_of(mesh):
    v, h = _nodes(mesh)
    cells = collections.defaultdict(list)
    for triangle in mesh.triangles:
        i = int(np.searchsorted(SPEEDS, v[triangle].mean()) - 1)
        j = int(np.searchsorted(ALTITUDES, h[triangle].mean()) - 1)
        cells[(i, j)].append(triangle)
    return cells


@pytest.mark.parametrize('rounds', [0, 1, 4])
def test_the_triangles_tile_their_cells(rounds):
    mesh = _refined(rounds)
    v, h = _nodes(mesh)
    for (i, j), members in _cells_of(mesh).items():
        areas = [_triangle_area(v, h, t) for t in members]
        assert min(areas) > 0.0  # counter-clockwise, none degenerate
        cell = (SPEEDS[i + 1] - SPEEDS[i]) * (ALTITUDES[j + 1] - ALTITUDES[j])
        assert sum(areas) == pytest.approx(cell, rel=1e-12)
        assert (
            v[np.ravel(members)].min() >= SPEEDS[i] and v[np.ravel(members)].max() <= SPEEDS[i + 1]
        )


def test_every_point_lies_in_exactly_one_triangle_or_plain_cell():
    mesh = _refined(4, seed=1)
    v, h = _nodes(mesh)
    cells = _cells_of(mesh)
    rng = np.random.default_rng(7)
    points = np.column_stack(
        [rng.uniform(SPEEDS[0], SPEEDS[-1], 2000), rng.uniform(ALTITUDES[0], ALTITUDES[-1], 2000)]
    )
    for pv, ph in points:
        holders = 0
        for a, b, c in mesh.triangles:
            # the sign of the point against each edge (counter-clockwise: all >= 0 inside)
            signs = [
                (v[q] - v[p]) * (ph - h[p]) - (h[q] - h[p]) * (pv - v[p])
                for p, q in ((a, b), (b, c), (c, a))
            ]
            holders += min(signs) > 0.0
        i = int(np.searchsorted(SPEEDS, pv) - 1)
        j = int(np.searchsorted(ALTITUDES, ph) - 1)
        holders += (i, j) not in cells
        assert holders == 1, (pv, ph)


def test_the_mesh_is_conforming_and_its_nodes_are_midpoints():
    mesh = _refined(4, seed=2)
    v, h = _nodes(mesh)
    grid_nodes = SPEEDS.size * ALTITUDES.size
    for e, (a, b) in enumerate(mesh.parents):
        assert v[grid_nodes + e] == 0.5 * (v[a] + v[b])
        assert h[grid_nodes + e] == 0.5 * (h[a] + h[b])
    scale = np.array([np.ptp(SPEEDS), np.ptp(ALTITUDES)])
    points = np.column_stack([v, h]) / scale
    edges = collections.Counter(
        tuple(sorted((int(p), int(q))))
        for a, b, c in mesh.triangles
        for p, q in ((a, b), (b, c), (c, a))
    )
    for (p, q), count in edges.items():
        # no node strictly inside the edge (no hanging node)
        d = points[q] - points[p]
        t = (points - points[p]) @ d / (d @ d)
        off = np.abs((points[:, 0] - points[p, 0]) * d[1] - (points[:, 1] - points[p, 1]) * d[0])
        inside = (t > 1e-9) & (t < 1 - 1e-9) & (off < 1e-12)
        assert not inside.any(), (p, q, np.flatnonzero(inside))
        if count == 1:  # on the triangulated region's boundary: a grid line
            assert v[p] == v[q] or h[p] == h[q]
        else:
            assert count == 2


def test_the_schedule_takes_the_mesh_and_refuses_a_broken_one():
    mesh = _refined(3)
    count = SPEEDS.size * ALTITUDES.size + mesh.node_count
    tables = {name: np.zeros(count) for name in loops.LAW.gain_names}
    schedule = Schedule(
        SPEEDS,
        ALTITUDES,
        tables,
        mesh_speeds=mesh.mesh_speeds,
        mesh_altitudes=mesh.mesh_altitudes,
        mesh_triangles=mesh.triangles,
    )
    again = mesh_of(schedule)
    assert np.array_equal(again.triangles, mesh.triangles)
    # refining a schedule read back (parents unknown) still conforms
    more = refine_mesh(SPEEDS, ALTITUDES, again, triangles=[0])
    count = SPEEDS.size * ALTITUDES.size + more.node_count
    Schedule(
        SPEEDS,
        ALTITUDES,
        {n: np.zeros(count) for n in tables},
        mesh_speeds=more.mesh_speeds,
        mesh_altitudes=more.mesh_altitudes,
        mesh_triangles=more.triangles,
    )
    with pytest.raises(ValueError, match='no triangle'):
        refine_mesh(SPEEDS, ALTITUDES, empty_mesh(), triangles=[0])
    with pytest.raises(ValueError, match='no cell'):
        refine_mesh(SPEEDS, ALTITUDES, cells=[(4, 0)])


def test_a_refined_cell_gets_its_centre_and_bisection_crosses_into_a_plain_neighbour():
    mesh = refine_mesh(SPEEDS, ALTITUDES, cells=[(0, 0)])
    assert mesh.node_count == 1 and len(mesh.triangles) == 4
    assert (mesh.mesh_speeds[0], mesh.mesh_altitudes[0]) == (2750.0, 30750.0)
    # Bisecting the triangles on the cell's right edge splits cell (1, 0) as well.
    mesh = refine_mesh(SPEEDS, ALTITUDES, mesh, triangles=range(4))
    assert set(_cells_of(mesh)) >= {(0, 0), (1, 0)}
    v, h = _nodes(mesh)
    assert any(v[n] == 3000.0 and h[n] == 30750.0 for n in range(len(v)))
