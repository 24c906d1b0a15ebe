"""Schedules with triangulated cells for the tests: a schedule's cells split into four
triangles about a mesh node at each cell's centre (hsv_controller.schedule's file layout)."""

from collections.abc import Iterable

import numpy as np
from hsv_controller.schedule import Schedule


def triangulated(
    schedule: Schedule, cells: Iterable[tuple[int, int]], scale: float = 1.0
) -> Schedule:
    """``schedule`` with each cell (i, j) of ``cells`` (V_i..V_i+1 x h_j..h_j+1) split into
    four triangles about a mesh node at its centre, whose gains are the cell's bilinear
    value there times ``scale`` (1: the plain schedule's gains at the node). A mesh of
    ``schedule``'s own is dropped first: its grid alone is triangulated so."""
    schedule = plain(schedule)
    parameters = schedule.as_parameters()
    n_h = schedule.altitudes.size
    node = schedule.node_count
    speeds, altitudes, triangles = [], [], []
    centre_gains: dict[str, list[float]] = {name: [] for name in schedule.node_tables}
    for i, j in cells:
        v = 0.5 * (schedule.speeds[i] + schedule.speeds[i + 1])
        h = 0.5 * (schedule.altitudes[j] + schedule.altitudes[j + 1])
        speeds.append(float(v))
        altitudes.append(float(h))
        gains = schedule.gains(v, h)[0].as_dict()
        for name in centre_gains:
            centre_gains[name].append(scale * gains[name])
        corners = [i * n_h + j, (i + 1) * n_h + j, (i + 1) * n_h + j + 1, i * n_h + j + 1]
        for a, b in zip(corners, corners[1:] + corners[:1], strict=True):
            triangles += [a, b, node]
        node += 1
    parameters['mesh_speeds'] = speeds
    parameters['mesh_altitudes'] = altitudes
    parameters['mesh_triangles'] = triangles
    for name, values in centre_gains.items():
        parameters[name] = list(parameters[name]) + values
    return Schedule.from_parameters(parameters, law=schedule.law)


def plain(schedule: Schedule) -> Schedule:
    """The grid of ``schedule`` alone: its mesh nodes and triangles dropped (bilinear cells)."""
    return Schedule(schedule.speeds, schedule.altitudes, dict(schedule.tables), law=schedule.law)


def cells_around(schedule: Schedule, speed: float, altitude: float, reach: int = 1) -> list:
    """The cells within ``reach`` cells of the one holding (V, h), inside the grid."""
    i = int(np.clip(np.searchsorted(schedule.speeds, speed) - 1, 0, schedule.speeds.size - 2))
    j = int(
        np.clip(np.searchsorted(schedule.altitudes, altitude) - 1, 0, schedule.altitudes.size - 2)
    )
    return [
        (a, b)
        for a in range(max(0, i - reach), min(schedule.speeds.size - 1, i + reach + 1))
        for b in range(max(0, j - reach), min(schedule.altitudes.size - 1, j + reach + 1))
    ]
