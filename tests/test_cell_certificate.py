"""Certificates of the cells of a schedule (gm_tuner.cell_certificate, docs/scheduling.md):
the 2-D zero exclusion against functions whose zeros are known, and real cells against the
eigenvalues at points the certificate never sampled."""

import numpy as np
import pytest
from gm_tuner.cell_certificate import (
    CHECKS,
    NODES,
    certify_cell,
    piece_status,
    polynomial_lower_bound,
)
from gm_tuner.guarded_domain import condition_loops
from gm_tuner.presets import preset
from gm_tuner.scheduling import without_alternatives
from hsv_bringup.ros import config_files
from hsv_controller.schedule import Schedule, load_schedule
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
    regions = tuple(spec.region for spec in CASCADE.stages)
    return [[regions, regions], [regions, regions]]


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
