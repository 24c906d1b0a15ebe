"""The shipped default schedule (config/schedule_default.yaml, docs/scheduling.md) is what the
code computes: nodes redesigned here, of the grid and of the mesh, give its gains and regions
to the last digit."""

import json

import pytest
from cli import assert_one_line_error, run_hsv
from gm_tuner.presets import preset
from gm_tuner.region import Region
from gm_tuner.scheduling import (
    achieved_preset,
    cell_regions,
    design_in_regions,
    design_point,
    node_region,
    regions_of_document,
    with_stage_regions,
    without_alternatives,
)
from hsv_bringup.cli import common
from hsv_bringup.ros import config_files
from hsv_controller.schedule import load_schedule
from hsv_sim.trim import TrimError, trim

PRESET = without_alternatives(preset('cascade-integral'))
SHIPPED = config_files.schedule_file('default')
REGIONS = json.loads(config_files.config_file('schedule_default_regions.json').read_text())


def _picks(schedule):
    """(i, j) of three trimmed nodes: the design point, the first made in an adapted region
    and the fastest, lowest node."""
    speeds, altitudes = list(schedule.speeds), list(schedule.altitudes)
    picks = [(speeds.index(4500.0), altitudes.index(33500.0))]
    nominal = REGIONS['regions'][picks[0][0]][picks[0][1]]
    adapted = [
        (i, j)
        for i in range(len(speeds))
        for j in range(len(altitudes))
        if REGIONS['regions'][i][j] != nominal
    ]
    picks.append(adapted[0])
    picks.append((len(speeds) - 1, 0))
    return picks


def test_the_shipped_schedule_is_what_the_code_computes():
    schedule = load_schedule(SHIPPED)
    assert REGIONS['speeds'] == schedule.speeds.tolist()
    assert REGIONS['altitudes'] == schedule.altitudes.tolist()
    for i, j in _picks(schedule):
        speed, altitude = float(schedule.speeds[i]), float(schedule.altitudes[j])
        design = design_point(PRESET, speed, altitude)
        assert design.gains is not None, design.reason
        assert design.gains == schedule.node_gains(i, j), (speed, altitude)
        assert [r.as_dict() for r in design.regions] == REGIONS['regions'][i][j]


def test_a_node_without_a_design_is_one_the_code_cannot_design_from_the_open_loop():
    schedule = load_schedule(SHIPPED)
    missing = [
        (float(speed), float(altitude))
        for i, speed in enumerate(schedule.speeds)
        for j, altitude in enumerate(schedule.altitudes)
        if not REGIONS['designed'][i][j]
    ]
    trimless = 0
    for speed, altitude in missing:
        try:
            trim(speed, altitude)
        except TrimError:
            trimless += 1
            continue
        # Trimmed: from the open loop the cascade ends beyond a floor there (a file made
        # without design_point's second start lacks such a node; tests/test_schedule_stalls.py
        # designs one from the nominal design).
        design = design_point(PRESET, speed, altitude, second_start=False)
        assert design.gains is None, (speed, altitude)
        assert 'needs a region looser than the floor' in design.reason
    assert trimless > 0


def test_the_default_schedule_is_used_by_name():
    assert common.schedule_path('default') == str(SHIPPED)
    assert common.schedule_path('my/schedule.yaml') == 'my/schedule.yaml'
    here = achieved_preset(PRESET, REGIONS, 4500.0, 33500.0)
    assert [spec.region for spec in here.stages][2].alpha == pytest.approx(-0.02)
    assert_one_line_error(
        run_hsv('maneuver', '--schedule', 'nonesuch', '--duration', 1), 'nonesuch'
    )


def test_a_mesh_node_of_the_shipped_schedule_is_what_the_code_computes():
    """The first mesh node whose edge joins two designed grid nodes: one cascade run in the
    regions halfway between theirs, from the mean of their gains (or the full design where
    those are not met)."""
    schedule = load_schedule(SHIPPED)
    assert REGIONS['mesh_speeds'] == schedule.mesh_speeds.tolist()
    assert REGIONS['mesh_altitudes'] == schedule.mesh_altitudes.tolist()
    assert REGIONS['mesh_triangles'] == schedule.mesh_triangles.ravel().tolist()
    grid_nodes = schedule.speeds.size * schedule.altitudes.size
    _, node_regions = regions_of_document(REGIONS)
    designed = [flag for row in REGIONS['designed'] for flag in row]
    e = next(
        e
        for e, (a, b) in enumerate(REGIONS['mesh_parents'])
        if REGIONS['mesh_designed'][e] and max(a, b) < grid_nodes and designed[a] and designed[b]
    )
    a, b = REGIONS['mesh_parents'][e]
    speed, altitude = float(schedule.mesh_speeds[e]), float(schedule.mesh_altitudes[e])
    assert (speed, altitude) == (
        0.5 * (schedule.node_speeds[a] + schedule.node_speeds[b]),
        0.5 * (schedule.node_altitudes[a] + schedule.node_altitudes[b]),
    )
    ends = [node_region(schedule, node_regions, n) for n in (a, b)]
    seeds = [
        None if x is None or y is None else halfway_of(x, y) for x, y in zip(*ends, strict=True)
    ]
    # From the mean of the two nodes' gains (the table's value along the edge).
    ga, gb = schedule.node_gains(a), schedule.node_gains(b)
    start = ga.replace(**{name: 0.5 * (ga[name] + gb[name]) for name in ga.law.gain_names})
    design = design_in_regions(PRESET, speed, altitude, seeds, initial=start)
    assert design.gains == schedule.node_gains(grid_nodes + e)
    recorded = [None if r is None else r.as_dict() for r in design.regions]
    assert recorded == REGIONS['regions'][schedule.speeds.size][e]


def halfway_of(first, second):
    """The region halfway between two, computed here: the mean alpha and xi, the larger
    omega (a part absent from one is absent)."""

    def pick(name, choose):
        values = [getattr(first, name), getattr(second, name)]
        return None if None in values else choose(values)

    def mean(values):
        return (values[0] + values[1]) / 2

    return Region(alpha=pick('alpha', mean), xi=pick('xi', mean), omega=pick('omega', max))


def loosest_of(first, second):
    """The loosest region of two, computed here: largest alpha and omega, smallest xi."""

    def pick(name, choose):
        values = [getattr(first, name), getattr(second, name)]
        return None if None in values else choose(values)

    return Region(alpha=pick('alpha', max), xi=pick('xi', min), omega=pick('omega', max))


def test_the_regions_document_gives_the_regions_of_the_triangle_a_point_is_in():
    schedule = load_schedule(SHIPPED)
    _, node_regions = regions_of_document(REGIONS)
    grid_nodes = schedule.speeds.size * schedule.altitudes.size
    triangle = schedule.mesh_triangles[0]
    speed = float(schedule.node_speeds[triangle].mean())
    altitude = float(schedule.node_altitudes[triangle].mean())
    assert max(triangle) >= grid_nodes  # a triangle with a mesh vertex
    expected = with_stage_regions(PRESET, cell_regions(schedule, node_regions, speed, altitude))
    assert achieved_preset(PRESET, REGIONS, speed, altitude) == expected
    # and they are the loosest of the triangle's three vertices', per stage
    vertices = [node_region(schedule, node_regions, int(n)) for n in triangle]
    for spec, *regions in zip(expected.stages, *vertices, strict=True):
        if spec.region is not None and all(r is not None for r in regions):
            assert spec.region == loosest_of(loosest_of(regions[0], regions[1]), regions[2])
