"""Two limits of the schedule's design (docs/scheduling.md), each reached on purpose with small
inputs: the number of steps a region family may take at one condition (MAX_ADAPTATIONS), and a
walk's forced minimum step, which stops at the end of the run rather than passing it."""

import pytest
from gm_tuner.cascade import run_cascade
from gm_tuner.guarded_domain import guarded_segment
from gm_tuner.iteration import InfeasibleRegionError
from gm_tuner.presets import preset
from gm_tuner.region_family import family_for
from gm_tuner.scheduling import (
    Designer,
    design_point,
    walk_line,
    with_stage_regions,
    without_alternatives,
)
from hsv_sim.linearize import linearize
from hsv_sim.trim import trim

from gm_tuner import scheduling

CASCADE = without_alternatives(preset('cascade'))
PITCH = [spec.stage for spec in CASCADE.stages].index('pitch')
# At 36 km the cascade's pitch stage cannot meet its preset region (its slow mode sits near
# -0.0156 rad/s): one member of its family, fitted to the poles it settled at, is met.
HIGH = (4500.0, 36000.0)


def test_a_design_that_needs_one_family_step_is_refused_with_none_allowed(monkeypatch):
    # The truth, by hand: the preset's region fails at the pitch stage, the member of the
    # pitch family holding the poles it settled at is met: exactly one step.
    linear_model = linearize(trim(*HIGH))
    with pytest.raises(InfeasibleRegionError, match='stage pitch') as failed:
        run_cascade(CASCADE, linear_model)
    member = family_for('pitch', CASCADE.stages[PITCH].region).member(failed.value.poles)
    regions = [None] * len(CASCADE.stages)
    regions[PITCH] = member
    run_cascade(with_stage_regions(CASCADE, regions), linear_model)  # met: no exception

    monkeypatch.setattr(scheduling, 'MAX_ADAPTATIONS', 1)
    allowed = design_point(CASCADE, *HIGH)
    assert allowed.gains is not None and allowed.adapted == ('pitch',)
    monkeypatch.setattr(scheduling, 'MAX_ADAPTATIONS', 0)
    refused = design_point(CASCADE, *HIGH)
    assert refused.gains is None
    assert refused.reason == 'no member of the region families met in 0 steps'


def test_a_forced_minimum_step_stops_at_the_end_of_the_run():
    # The design point's guarded domain along V at 33.5 km ends less than a minimum step of
    # 600 m/s from 4500 m/s on both sides, and a full step would pass the run's ends.
    designer = Designer(CASCADE)
    run, start, min_step = (4000.0, 5000.0), 4500.0, 600.0
    design = designer(start, 33500.0)
    achieved = with_stage_regions(CASCADE, design.regions)
    segment = guarded_segment('V', 33500.0, start, run, design.gains, achieved)
    assert run[0] < segment.low and segment.high < run[1]
    assert start - segment.low < min_step and segment.high - start < min_step
    assert start + min_step > run[1] and start - min_step < run[0]

    walk = walk_line('V', 33500.0, start, run, designer, min_step)
    assert walk.points == (4000.0, 4500.0, 5000.0)  # both ends of the run, nothing beyond
    assert walk.stopped == ()


def test_a_walk_searches_only_the_end_it_walks_towards():
    # The one-sided searches find the same ends, to the bit, as the two-sided one (each end's
    # zero search runs from the design point alone), and leave the other end unsearched.
    designer = Designer(CASCADE)
    run, start = (4000.0, 5000.0), 4500.0
    design = designer(start, 33500.0)
    achieved = with_stage_regions(CASCADE, design.regions)
    both = guarded_segment('V', 33500.0, start, run, design.gains, achieved)
    up = guarded_segment('V', 33500.0, start, run, design.gains, achieved, direction=+1)
    down = guarded_segment('V', 33500.0, start, run, design.gains, achieved, direction=-1)
    assert (up.low, up.low_zero, up.high, up.high_zero) == (None, None, both.high, both.high_zero)
    assert (down.low, down.low_zero, down.high, down.high_zero) == (
        both.low,
        both.low_zero,
        None,
        None,
    )
    assert up.samples + down.samples == both.samples + 1  # the design point, checked by each
    with pytest.raises(ValueError, match='direction must be -1, 0 or \\+1'):
        guarded_segment('V', 33500.0, start, run, design.gains, achieved, direction=2)
    # A walk's start design has both ends (one from each direction); a later design only the
    # end its direction walked towards.
    walk = walk_line('V', 33500.0, start, run, designer, 100.0)
    domains = {point: (low, high) for point, low, high in walk.domains}
    assert domains[start] == (both.low, both.high)
    for point, (low, high) in domains.items():
        if point != start:
            assert (low is None) != (high is None)
            assert (low if high is None else point) <= (point if high is None else high)
