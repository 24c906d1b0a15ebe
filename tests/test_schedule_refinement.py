"""Local refinement of a schedule (gm_tuner.scheduling.refine_locally) on one cell across the
strip where the designs change steeply (docs/scheduling.md): the new nodes are designs the code
makes again to the digit, the table passes through them, a check grid of the cell that is not
the refinement's samples finds more of it inside after the refinement than before, the budget
stops it, and a mapper returning its results in another order gives the same schedule."""

import numpy as np
import pytest
from gm_tuner.presets import preset
from gm_tuner.scheduling import (
    Designer,
    build_schedule,
    check_schedule,
    design_in_regions,
    failing_elements,
    node_region,
    refine_locally,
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
    schedule, node_regions, designed, rounds, _ = refine_locally(
        grid, grid_regions, designer, rounds=2, budget=50
    )
    return designer, grid, grid_regions, schedule, node_regions, designed, rounds


def test_the_cell_fails_before_and_the_rounds_add_nodes(refined):
    designer, grid, grid_regions, schedule, node_regions, designed, rounds = refined
    failing, trimmed, failed = failing_elements(grid, grid_regions, PRESET)
    assert failing == {('cell', 0, 0)} and failed > 0
    assert (rounds[0].samples, rounds[0].failed_samples) == (trimmed, failed)
    assert rounds[0].nodes_added == 1  # the cell's centre
    assert schedule.mesh_speeds.size == sum(r.nodes_added for r in rounds) == len(designed)
    assert len(node_regions) == len(SPEEDS) + 1 and len(node_regions[-1]) == len(designed)


def test_the_new_nodes_are_the_designs_the_code_makes(refined):
    designer, grid, grid_regions, schedule, node_regions, designed, _ = refined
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
    # The first one again, from nothing: one cascade run in the regions it records gives its
    # gains (they are its edge's ends' loosest, or a full design's where those were not met).
    speed, altitude = float(schedule.mesh_speeds[0]), float(schedule.mesh_altitudes[0])
    again = design_in_regions(PRESET, speed, altitude, node_regions[-1][0])
    assert again.gains == schedule.node_gains(grid_nodes)
    assert again.regions == node_regions[-1][0]


def test_a_check_grid_of_the_cell_finds_more_inside_after(refined):
    _, grid, grid_regions, schedule, node_regions, _, _ = refined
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
    assert schedule.mesh_speeds.size == 1 and len(rounds) == 2 and rounds[-1].nodes_added == 0
    first, *_ = refine_locally(grid, grid_regions, designer, rounds=5, budget=1)
    assert schedule.as_parameters() == first.as_parameters()
