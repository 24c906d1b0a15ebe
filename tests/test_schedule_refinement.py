"""Local refinement of a schedule (gm_tuner.scheduling.refine_locally) on one cell across the
strip where the designs change steeply (docs/scheduling.md): the new nodes are designs the code
makes again to the digit, the table passes through them, a check grid of the cell that is not
the refinement's samples finds more of it inside after the refinement than before, the budget
stops it, and a mapper returning its results in another order gives the same schedule."""

import numpy as np
import pytest
from gm_tuner.cascade import run_cascade
from gm_tuner.guarded_domain import linear_model_at
from gm_tuner.presets import preset
from gm_tuner.region import Region
from gm_tuner.scheduling import (
    Designer,
    build_schedule,
    check_schedule,
    design_in_regions,
    element_nodes,
    failing_elements,
    node_region,
    refine_locally,
    refinement_samples,
    with_stage_regions,
    without_alternatives,
)

PRESET = without_alternatives(preset('cascade-integral'))
SPEEDS, ALTITUDES = [4000.0, 4250.0], [33500.0, 34500.0]
# 7 x 7 points of the cell at fractions k/6 (none a refinement sample: those are at
# barycentric 1/3 and 1/6, 2/3 of the triangles, which fall at fractions k/12 of the cell).
CHECK_SPEEDS = np.linspace(SPEEDS[0], SPEEDS[1], 8)
CHECK_ALTITUDES = np.linspace(ALTITUDES[0], ALTITUDES[1], 8)


def _reversed(function, items, on_result=None):
    """A mapper that runs the items last first (as workers may finish them)."""
    items = list(items)
    results = {}
    for k in reversed(range(len(items))):
        results[k] = function(items[k])
        if on_result:
            on_result(k, results[k])
    return [results[k] for k in range(len(items))]


@pytest.fixture(scope='module')
def refined():
    designer = Designer(PRESET)
    grid, _, grid_regions = build_schedule(SPEEDS, ALTITUDES, designer)
    schedule, node_regions, designed, rounds, parents = refine_locally(
        grid, grid_regions, designer, rounds=2, budget=50
    )
    return designer, grid, grid_regions, schedule, node_regions, designed, rounds, parents


def test_the_cell_fails_before_and_the_rounds_add_nodes(refined):
    designer, grid, grid_regions, schedule, node_regions, designed, rounds, _ = refined
    failing, trimmed, failed = failing_elements(grid, grid_regions, PRESET)
    assert failing == {('cell', 0, 0)} and failed > 0
    assert (rounds[0].samples, rounds[0].failed_samples) == (trimmed, failed)
    assert rounds[0].nodes_added == 1  # the cell's centre
    assert schedule.mesh_speeds.size == sum(r.nodes_added for r in rounds) == len(designed)
    assert len(node_regions) == len(SPEEDS) + 1 and len(node_regions[-1]) == len(designed)


def test_the_new_nodes_are_the_designs_the_code_makes(refined):
    designer, grid, grid_regions, schedule, node_regions, designed, _, parents = refined
    grid_nodes = grid.speeds.size * grid.altitudes.size
    for e, (speed, altitude) in enumerate(
        zip(schedule.mesh_speeds, schedule.mesh_altitudes, strict=True)
    ):
        node = grid_nodes + e
        made = designer(speed, altitude)
        assert designed[e] == (made.gains is not None)
        if made.gains is None:
            continue
        assert schedule.node_gains(node) == made.gains
        assert schedule.gains(speed, altitude)[0].as_dict() == pytest.approx(made.gains.as_dict())
        assert node_region(schedule, node_regions, node) == made.regions
    # The first one again, from nothing: one cascade run in the regions it records, from the
    # mean of the gains at the ends of the edge it bisects (the cell's diagonal), gives its
    # gains (they are its edge's ends' loosest, or a full design's where those were not met).
    speed, altitude = float(schedule.mesh_speeds[0]), float(schedule.mesh_altitudes[0])
    a, b = (schedule.node_gains(int(n)) for n in parents[0])
    start = a.replace(**{name: 0.5 * (a[name] + b[name]) for name in a.law.gain_names})
    again = design_in_regions(PRESET, speed, altitude, node_regions[-1][0], initial=start)
    assert again.gains == schedule.node_gains(grid_nodes)
    assert again.regions == node_regions[-1][0]


def test_a_node_started_from_its_edge_reaches_the_gains_from_zero_in_fewer_sweeps(refined):
    """The tuner's fixed point does not depend on the start within its interval: from the
    edge's mean the same gains to the tuner's tolerance (1e-8 relative per sweep), fewer
    sweeps of the iteration (counted, not timed)."""
    *_, schedule, node_regions, _, _, parents = refined
    speed, altitude = float(schedule.mesh_speeds[0]), float(schedule.mesh_altitudes[0])
    a, b = (schedule.node_gains(int(n)) for n in parents[0])
    start = a.replace(**{name: 0.5 * (a[name] + b[name]) for name in a.law.gain_names})
    chosen = with_stage_regions(PRESET, node_regions[-1][0])
    linear_model = linear_model_at(speed, altitude)
    cold = run_cascade(chosen, linear_model)
    warm = run_cascade(chosen, linear_model, initial=start)
    assert warm.gains.as_dict() == pytest.approx(cold.gains.as_dict(), rel=1e-6)
    assert warm.gains != cold.gains  # started elsewhere: not the same run
    sweeps = [sum(stage.result.sweeps for stage in run.stages) for run in (cold, warm)]
    assert sweeps[1] < sweeps[0], sweeps


def test_a_sample_is_interpolated_from_its_element_nodes(refined):
    """failing_elements takes a sample's nodes from its element, not from a lookup: they are
    the nodes Schedule.weights interpolates its gains from, at every sample."""
    _, grid, _, schedule, *_ = refined
    kinds = set()
    for table in (grid, schedule):  # the plain cell, then its triangles
        elements, points = refinement_samples(table)
        kinds |= {element[0] for element in elements}
        for element, (speed, altitude) in zip(elements, points, strict=True):
            nodes = sorted({int(n) for n in table.weights(speed, altitude)[0]})
            assert list(element_nodes(table, element)) == nodes, element
    assert kinds == {'cell', 'triangle'}


def test_a_check_grid_of_the_cell_finds_more_inside_after(refined):
    _, grid, grid_regions, schedule, node_regions, _, _, _ = refined
    before = check_schedule(grid, CHECK_SPEEDS, CHECK_ALTITUDES, PRESET, node_regions=grid_regions)
    after = check_schedule(
        schedule, CHECK_SPEEDS, CHECK_ALTITUDES, PRESET, node_regions=node_regions
    )
    assert after.trimmed.sum() == before.trimmed.sum() > 0
    assert after.inside.sum() > before.inside.sum(), (before.coverage, after.coverage)


def test_the_budget_stops_the_rounds_and_another_order_gives_the_same_schedule(refined):
    designer, grid, grid_regions, *_ = refined
    again = Designer(PRESET, mapper=_reversed)
    again.designs.update(designer.designs)  # the same syntheses, looked up
    schedule, _, _, rounds, _ = refine_locally(grid, grid_regions, again, rounds=5, budget=1)
    assert schedule.mesh_speeds.size == 1 and len(rounds) == 1 and rounds[0].nodes_added == 1
    first, *_ = refine_locally(grid, grid_regions, designer, rounds=5, budget=1)
    assert schedule.as_parameters() == first.as_parameters()


def _halfway_by_hand(first, second):
    """Per stage: the mean alpha and xi of two regions, the larger disk (None: held fixed)."""

    def part(name, combine):
        values = [getattr(first, name), getattr(second, name)]
        return None if None in values else combine(values)

    if first is None or second is None:
        return None
    return Region(
        alpha=part('alpha', lambda v: (v[0] + v[1]) / 2),
        xi=part('xi', lambda v: (v[0] + v[1]) / 2),
        omega=part('omega', max),
    )


def test_between_designs_a_new_node_halfway_between_its_ends_regions(refined):
    """``design='between'``: one cascade run in the regions halfway between those of the two
    nodes whose edge the new node bisects; where they differ, tighter than their loosest
    ('ends'). Here the cell's first corner (4000 m/s, 33.5 km) is recorded in a looser pitch
    member than the others (alpha -0.018 against -0.02): the cell's centre, the midpoint of
    its diagonal from that corner, is seeded with -0.019."""
    designer, grid, grid_regions, *_ = refined
    pitch = grid_regions[0][0][2]
    assert (pitch.alpha, grid_regions[1][1][2].alpha) == (-0.02, -0.02)
    looser = Region(alpha=-0.018, xi=pitch.xi, omega=pitch.omega)
    regions = [list(row) for row in grid_regions]
    regions[0][0] = (*grid_regions[0][0][:2], looser, *grid_regions[0][0][3:])
    again = Designer(PRESET)
    grid_keys = set(zip(grid.node_speeds.tolist(), grid.node_altitudes.tolist(), strict=True))
    again.designs.update({k: d for k, d in designer.designs.items() if k in grid_keys})
    schedule, node_regions, designed, _, parents = refine_locally(
        grid, regions, again, rounds=1, budget=50, design='between'
    )
    assert parents.tolist() == [[0, 3]] and designed == (True,)  # the centre, on the diagonal
    ends = [node_region(schedule, node_regions, n) for n in (0, 3)]
    seeds = tuple(_halfway_by_hand(*stage) for stage in zip(*ends, strict=True))
    assert seeds[2].alpha == pytest.approx(-0.019)
    key = (float(schedule.mesh_speeds[0]), float(schedule.mesh_altitudes[0]))
    assert key == (4125.0, 34000.0)
    made = again(*key)
    assert made.regions == seeds == node_regions[-1][0]
    a, b = (schedule.node_gains(n) for n in (0, 3))  # from the mean of its ends' gains
    start = a.replace(**{name: 0.5 * (a[name] + b[name]) for name in a.law.gain_names})
    assert made.gains == design_in_regions(PRESET, *key, seeds, initial=start).gains
    assert schedule.node_gains(grid.speeds.size * grid.altitudes.size) == made.gains
