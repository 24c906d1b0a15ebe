"""Certificates of the cells of a schedule (gm_tuner.cell_certificate, docs/scheduling.md):
the 2-D zero exclusion against functions whose zeros are known, and real cells, plain and
triangulated, against the eigenvalues at points the certificate never sampled and against the
areas of their pieces measured another way (shoelace formula, Monte Carlo counts)."""

import json

import matplotlib.figure
import matplotlib.path
import numpy as np
import pytest
from gm_tuner.cell_certificate import (
    CHECKS,
    NODES,
    TrianglePiece,
    certify_cell,
    certify_schedule,
    collapsed_area,
    collapsed_map,
    collapsed_weights,
    piece_status,
    polynomial_lower_bound,
)
from gm_tuner.guarded_domain import condition_loops
from gm_tuner.presets import preset
from gm_tuner.region import Region
from gm_tuner.scheduling import with_stage_regions, without_alternatives
from hsv_bringup import envelope_plot
from hsv_bringup.ros import config_files
from hsv_controller.schedule import Schedule, barycentric, load_schedule
from numpy.polynomial import chebyshev

from gm_tuner import cell_certificate

CASCADE = without_alternatives(preset('cascade'))


def _samples(function):
    """(node values, check values) of a scalar function of (x, y) on [-1, 1]^2, as the
    certificate samples a piece (one component)."""
    nodes = np.array([[[function(x, y)] for y in NODES] for x in NODES])
    checks = np.array([[[function(x, y)] for y in CHECKS] for x in CHECKS])
    return nodes, checks


def test_the_lower_bound_never_exceeds_the_smallest_value():
    generator = np.random.default_rng(7)
    dense = np.linspace(-1.0, 1.0, 801)
    size = NODES.size
    for _ in range(20):
        decay = 0.5 ** np.add.outer(np.arange(size), np.arange(size))
        coefficients = generator.normal(size=(size, size)) * decay
        coefficients[0, 0] += generator.uniform(-3.0, 3.0)
        smallest = np.abs(chebyshev.chebgrid2d(dense, dense, coefficients)).min()
        assert polynomial_lower_bound(coefficients[:, :, None])[0] <= smallest


@pytest.mark.parametrize(
    ('function', 'expected'),
    [
        # A zero-free function (not a polynomial): certified.
        (lambda x, y: 2.0 + np.sin(x + y) * np.exp(0.3 * x), 'certified'),
        # A circle of zeros through the piece: the samples change sign.
        (lambda x, y: (x - 0.2) ** 2 + (y + 0.1) ** 2 - 0.25, 'crossing'),
        # A small island of zeros between the samples (none of them in it, all positive):
        # a grid of samples says "no zero"; the certificate must not.
        (lambda x, y: (x - 0.31) ** 2 + (y + 0.17) ** 2 - 0.05**2, 'unresolved'),
        # The same island lifted off zero: certified again.
        (lambda x, y: (x - 0.31) ** 2 + (y + 0.17) ** 2 + 0.05, 'certified'),
    ],
    ids=['zero-free', 'crossing', 'island', 'lifted'],
)
def test_no_zero_is_skipped(function, expected):
    nodes, checks = _samples(function)
    if expected == 'unresolved':
        assert np.all(nodes > 0.0) and np.all(checks > 0.0)
    assert piece_status(nodes, checks)[0] == expected


def _constant_schedule(gains, speeds, altitudes):
    tables = {name: np.full((2, 2), gains[name]) for name in gains.law.gain_names}
    return Schedule(np.asarray(speeds, float), np.asarray(altitudes, float), tables, gains.law)


def _regions(schedule):
    """The preset's regions at every node: the grid's rows, then the mesh nodes' row."""
    regions = tuple(spec.region for spec in CASCADE.stages)
    rows = [[regions] * schedule.altitudes.size for _ in schedule.speeds]
    return rows + ([[regions] * schedule.mesh_speeds.size] if schedule.mesh_speeds.size else [])


def _inside_at(schedule, speed, altitude):
    loops = condition_loops(speed, altitude, CASCADE)
    return loops.inside(schedule.gains(speed, altitude)[0])


def test_a_certified_cell_has_its_poles_inside_everywhere_and_a_crossing_is_found():
    shipped = load_schedule(config_files.schedule_file('default'))
    i, j = list(shipped.speeds).index(4500.0), list(shipped.altitudes).index(33500.0)
    gains = shipped.node_gains(i, j)
    # The nominal gains held over 4500..4750 m/s, 33.4..33.6 km: inside their guarded band
    # (docs/scheduling.md, section 2).
    narrow = _constant_schedule(gains, (4500.0, 4750.0), (33400.0, 33600.0))
    certificate = certify_cell((narrow, _regions(narrow), CASCADE, None, None, 0, 0))
    assert certificate.status == 'certified'
    generator = np.random.default_rng(3)
    for speed, altitude in zip(
        generator.uniform(4500.0, 4750.0, 6), generator.uniform(33400.0, 33600.0, 6), strict=True
    ):
        assert _inside_at(narrow, speed, altitude), (speed, altitude)
    # Held up to 35 km they leave the pitch region within the cell: never certified whole.
    wide = _constant_schedule(gains, (4500.0, 4750.0), (33500.0, 35000.0))
    assert _inside_at(wide, 4500.0, 33500.0) and not _inside_at(wide, 4500.0, 35000.0)
    certificate = certify_cell((wide, _regions(wide), CASCADE, None, None, 0, 0))
    assert certificate.status == 'partial'
    assert 0.0 < certificate.certified_area < certificate.trimmed_area
    for piece in certificate.pieces:
        (v0, v1), (h0, h1) = piece.speeds, piece.altitudes
        middle = (0.5 * (v0 + v1), 0.5 * (h0 + h1))
        if piece.status == 'certified':
            assert _inside_at(wide, *middle), piece
        elif piece.status == 'outside':
            assert not _inside_at(wide, *middle), piece


def test_a_piece_without_trim_is_left_out(monkeypatch):
    monkeypatch.setattr(cell_certificate, 'MAX_DEPTH', 0)
    shipped = load_schedule(config_files.schedule_file('default'))
    gains = shipped.node_gains(0, 0)
    # Slow and high: no trim at any sample (docs/scheduling.md, section 1).
    beyond = _constant_schedule(gains, (2500.0, 2700.0), (43000.0, 44000.0))
    certificate = certify_cell((beyond, _regions(beyond), CASCADE, None, None, 0, 0))
    assert certificate.status == 'untrimmed' and certificate.trimmed_area == 0.0


# Triangulated cells. Grid nodes of a 2 x 2 schedule: 0 (V0, h0), 1 (V0, h1), 2 (V1, h0),
# 3 (V1, h1); mesh node 4 at the cell's centre.
FAN = [0, 2, 4, 2, 3, 4, 3, 1, 4, 1, 0, 4]  # four triangles about the centre
DIAGONAL = [0, 2, 3, 0, 3, 1]  # two triangles: node 2 is a vertex of the first only


def _shipped_cell(speeds, altitudes, triangles=None, mesh=()):
    """The shipped schedule's gains at the cell's corners (and mesh nodes), on a 2 x 2 grid:
    plain, it is the shipped bilinear blend itself wherever the cell lies in a shipped cell."""
    shipped = load_schedule(config_files.schedule_file('default'))
    nodes = [(v, h) for v in speeds for h in altitudes] + list(mesh)
    tables = {
        name: [shipped.gains(v, h)[0].as_dict()[name] for v, h in nodes]
        for name in shipped.law.gain_names
    }
    if triangles is None:
        return Schedule(np.asarray(speeds), np.asarray(altitudes), tables, shipped.law)
    return Schedule(
        np.asarray(speeds),
        np.asarray(altitudes),
        tables,
        shipped.law,
        mesh_speeds=[v for v, _ in mesh],
        mesh_altitudes=[h for _, h in mesh],
        mesh_triangles=triangles,
    )


def _shoelace(polygon):
    x, y = np.asarray(polygon, dtype=float).T
    return 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _points_in(piece, schedule, count=5):
    """(V, h) on a count x count grid of the piece's own coordinates, none a sample of the
    certificate's (those are Chebyshev points)."""
    unit = np.linspace(0.05, 0.95, count)
    if isinstance(piece, TrianglePiece):
        s = piece.s[0] + (piece.s[1] - piece.s[0]) * unit
        t = piece.t[0] + (piece.t[1] - piece.t[0]) * unit
        nodes = list(piece.nodes)
        corners = np.column_stack([schedule.node_speeds[nodes], schedule.node_altitudes[nodes]])
        grid_s, grid_t = np.meshgrid(s, t)
        return [tuple(p) for p in collapsed_map(corners, grid_s.ravel(), grid_t.ravel())]
    (v0, v1), (h0, h1) = piece.speeds, piece.altitudes
    return [(v0 + (v1 - v0) * a, h0 + (h1 - h0) * b) for a in unit for b in unit]


def test_the_collapsed_map_covers_the_triangle_with_the_areas_it_reports():
    generator = np.random.default_rng(11)
    for _ in range(5):
        corners = generator.uniform([4000.0, 30000.0], [5000.0, 31000.0], size=(3, 2))
        triangle = _shoelace(corners)
        # Every piece of a 4 x 4 split of (s, t): its exact area is the shoelace area of its
        # mapped corners (the map is bilinear: straight edges), and they add up to the triangle.
        edges = np.linspace(0.0, 1.0, 5)
        areas = []
        for s in zip(edges[:-1], edges[1:], strict=True):
            for t in zip(edges[:-1], edges[1:], strict=True):
                mapped = collapsed_map(
                    corners, np.array([s[0], s[1], s[1], s[0]]), np.array(t).repeat(2)
                )
                areas.append(collapsed_area(corners, s, t))
                assert areas[-1] == pytest.approx(_shoelace(mapped), rel=1e-9)
        assert sum(areas) == pytest.approx(triangle, rel=1e-12)
        # The weights are the barycentric coordinates the schedule flies the gains with.
        s, t = generator.uniform(0.0, 1.0, 2)
        point = collapsed_map(corners, s, t)
        expected = barycentric(corners[:, 0], corners[:, 1], 0, 1, 2, *point)
        np.testing.assert_allclose(collapsed_weights(s, t), expected, atol=1e-9)
    # Monte Carlo: uniform points of the triangle (by reflection of the parallelogram, not the
    # map) fall in the image of [0.5, 1] x [0.25, 0.75] as often as its area says.
    u = generator.uniform(0.0, 1.0, (40000, 2))
    u[u.sum(axis=1) > 1.0] = 1.0 - u[u.sum(axis=1) > 1.0]
    points = (
        corners[0] + u[:, :1] * (corners[1] - corners[0]) + u[:, 1:] * (corners[2] - corners[0])
    )
    piece = collapsed_map(
        corners, np.array([0.5, 1.0, 1.0, 0.5]), np.array([0.25, 0.25, 0.75, 0.75])
    )
    share = matplotlib.path.Path(piece).contains_points(points).mean()
    expected = collapsed_area(corners, (0.5, 1.0), (0.25, 0.75)) / _shoelace(corners)
    assert share == pytest.approx(expected, abs=4.0 * np.sqrt(expected * (1 - expected) / 40000))


def test_a_triangulated_cell_with_the_plain_cells_gains_at_its_nodes_is_certified_alike():
    speeds, altitudes = (4500.0, 4750.0), (33400.0, 33600.0)
    centre = [(4625.0, 33500.0)]
    plain = _shipped_cell(speeds, altitudes)
    fan = _shipped_cell(speeds, altitudes, FAN, centre)
    area = (speeds[1] - speeds[0]) * (altitudes[1] - altitudes[0])
    for schedule in (plain, fan):
        certificate = certify_cell((schedule, _regions(schedule), CASCADE, None, None, 0, 0))
        assert certificate.status == 'certified'
        assert certificate.certified_area == pytest.approx(area, rel=1e-12)
    assert certificate.triangles == (0, 1, 2, 3)
    assert sum(_shoelace(p.polygon) for p in certificate.pieces) == pytest.approx(area, rel=1e-9)
    # Up to 35 km a pole leaves its region inside the cell: both partial, the areas exact, and
    # the poles where the certificate says (eigenvalues at points it never sampled).
    speeds, altitudes = (4500.0, 4750.0), (33500.0, 35000.0)
    area = (speeds[1] - speeds[0]) * (altitudes[1] - altitudes[0])
    fan = _shipped_cell(speeds, altitudes, FAN, [(4625.0, 34250.0)])
    certificate = certify_cell((fan, _regions(fan), CASCADE, None, None, 0, 0))
    assert certificate.status == 'partial'
    assert certificate.trimmed_area == pytest.approx(area, rel=1e-12)
    assert {p.triangle for p in certificate.pieces} == {0, 1, 2, 3}
    for piece in certificate.pieces:
        if piece.status in ('certified', 'outside'):
            inside = [_inside_at(fan, *point) for point in _points_in(piece, fan, 3)]
            assert all(inside) if piece.status == 'certified' else not any(inside), piece


def test_a_crossing_planted_in_one_triangle_is_found_there_and_not_in_its_neighbour():
    speeds, altitudes = (4500.0, 4750.0), (33400.0, 33600.0)
    good = _shipped_cell(speeds, altitudes, DIAGONAL)
    tables = {name: good.node_tables[name].copy() for name in good.law.gain_names}
    tables['kp_theta'][2] *= 2.0  # node 2 (4750 m/s, 33.4 km), a vertex of triangle 0 only
    planted = Schedule(good.speeds, good.altitudes, tables, good.law, mesh_triangles=DIAGONAL)
    assert not _inside_at(planted, 4750.0, 33400.0)
    assert all(_inside_at(planted, v, h) for v, h in [(4500, 33400), (4500, 33600), (4750, 33600)])
    certificate = certify_cell((planted, _regions(planted), CASCADE, None, None, 0, 0))
    assert certificate.status == 'partial'
    neighbour = [p for p in certificate.pieces if p.triangle == 1]
    assert [p.status for p in neighbour] == ['certified'] and neighbour[0].area == pytest.approx(
        25000.0, rel=1e-12
    )
    crossings = [p for p in certificate.pieces if p.status == 'crossing']
    assert crossings and all(p.triangle == 0 for p in crossings)
    for piece in crossings:
        # The piece holds the planted node, and poles inside and outside its region.
        assert (4750.0, 33400.0) in piece.polygon
        inside = {_inside_at(planted, *point) for point in _points_in(piece, planted)}
        assert inside == {True, False}
    for piece in certificate.pieces:
        if piece.status == 'certified':
            assert all(_inside_at(planted, *point) for point in _points_in(piece, planted, 3))


def test_a_mesh_schedules_certificate_counts_its_triangles_pieces(tmp_path):
    # Two cells: the first plain, the second triangulated (the diagonal: no mesh node, so the
    # plain cell's shared edge keeps its own gains).
    schedule = _shipped_cell((4500.0, 4625.0, 4750.0), (33400.0, 33600.0))
    triangles = [2, 4, 5, 2, 5, 3]
    mesh = Schedule(schedule.speeds, schedule.altitudes, schedule.node_tables, schedule.law,
                    mesh_triangles=triangles)  # fmt: skip
    certificate = certify_schedule(mesh, _regions(mesh), CASCADE)
    document = json.loads(json.dumps(certificate.as_dict()))
    plain_cell, triangulated = document['cells']
    assert plain_cell['triangles'] == [] and 'V' in plain_cell['pieces'][0]
    assert triangulated['triangles'] == [0, 1]
    assert document['cells_triangulated'] == 1 and document['triangles'] == 2
    # A reader of the file: the pieces' polygons tile the table, and the certified fraction
    # is the certified polygons' share of it.
    pieces = plain_cell['pieces'] + triangulated['pieces']
    total = 250.0 * 200.0
    areas = [
        _shoelace(p['polygon']) if 'polygon' in p else np.ptp(p['V']) * np.ptp(p['h'])
        for p in pieces
    ]
    assert sum(areas) == pytest.approx(total, rel=1e-9)
    certified = sum(a for a, p in zip(areas, pieces, strict=True) if p['status'] == 'certified')
    assert document['certified_fraction_of_trimmed_area'] == pytest.approx(certified / total)
    assert certificate.certified_fraction == pytest.approx(1.0, rel=1e-12)
    # The figure shades every piece.
    figure = matplotlib.figure.Figure()
    ax = figure.add_subplot()
    envelope_plot.draw_certificate(ax, certificate)
    assert len(ax.patches) == len(pieces)


def test_each_triangle_is_held_to_its_own_vertices_regions():
    # Pitch poles left of -2 rad/s at nodes 0, 2, 3 (not met there), the preset's at node 1
    # alone: triangle 1 (nodes 0, 3, 1) is held to the looser of them, triangle 0 (0, 2, 3)
    # to the tight one. Cell-wide corners would hold both to the preset's.
    schedule = _shipped_cell((4500.0, 4750.0), (33400.0, 33600.0), DIAGONAL)
    loose = tuple(spec.region for spec in CASCADE.stages)
    pitch = [spec.stage for spec in CASCADE.stages].index('pitch')
    tight = tuple(
        Region(alpha=-2.0, xi=r.xi, omega=r.omega) if k == pitch else r for k, r in enumerate(loose)
    )
    node_regions = [[tight, loose], [tight, tight]]
    certificate = certify_cell((schedule, node_regions, CASCADE, None, None, 0, 0))
    statuses = {t: {p.status for p in certificate.pieces if p.triangle == t} for t in (0, 1)}
    assert statuses == {0: {'outside'}, 1: {'certified'}}
    held = with_stage_regions(CASCADE, tight)
    for piece in certificate.pieces:
        if piece.triangle == 0:
            for point in _points_in(piece, schedule, 3):
                loops = condition_loops(*point, held)
                assert not loops.inside(schedule.gains(*point)[0]), point
