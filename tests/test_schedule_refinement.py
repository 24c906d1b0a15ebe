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
