"""Nodes where the cascade started from the open loop stalls beyond a floor get a design from
a second start, the nominal design's gains (gm_tuner.scheduling.design_point,
docs/scheduling.md); nodes designed from the open loop keep their gains to the digit. Every
verdict is checked against eigenvalues of the closed loop built by hsv_controller."""

import json

import numpy as np
import pytest
from gm_tuner.cascade import run_cascade
from gm_tuner.iteration import InfeasibleRegionError
from gm_tuner.presets import preset
from gm_tuner.region import Region
from gm_tuner.region_family import BeyondFloorError, family_for
from gm_tuner.scheduling import (
    NOMINAL_START,
    OPEN_LOOP,
    design_point,
    without_alternatives,
)
from hsv_bringup.ros import config_files
from hsv_controller.closed_loop import acting_integrators, closed_loop
from hsv_controller.schedule import load_schedule
from hsv_sim.linearize import linearize
from hsv_sim.trim import trim

from gm_tuner import region_family

PRESET = without_alternatives(preset('cascade-integral'))
STAGES = [spec.stage for spec in PRESET.stages]
OUTER_PD = STAGES.index('outer')  # the PD outer stage, tuned before the integral one
# A shipped node without a design: from the open loop the outer PD stage settles with a slow
# real pole at -0.0016 rad/s, beyond the floor -0.002.
STALLED = (4000.0, 34500.0)


def _whole_loop_abscissa(speed, altitude, gains):
    """Largest real part (rad/s) of the 7-state model with every loop closed (altitude mode)."""
    linear_model = linearize(trim(speed, altitude))
    loop = closed_loop(
        linear_model.A7,
        linear_model.B7,
        gains,
        'altitude',
        acting_integrators(gains, 'altitude'),
    )
    return float(np.linalg.eigvals(loop.A).real.max())


@pytest.fixture(scope='module')
def stalled_design():
    return design_point(PRESET, *STALLED)


def test_the_open_loop_start_stalls_beyond_the_floor_there():
    with pytest.raises(InfeasibleRegionError, match='stage outer') as failed:
        run_cascade(PRESET, linearize(trim(*STALLED)))
    assert failed.value.gain_names == PRESET.stages[OUTER_PD].gain_names
    family = family_for('outer', PRESET.stages[OUTER_PD].region)
    worst = failed.value.poles.real.max()
    assert region_family.FLOORS['outer'].alpha < worst < 0.0
    with pytest.raises(BeyondFloorError, match='beyond it'):
        family.member(failed.value.poles)
    first = design_point(PRESET, *STALLED, second_start=False)
    assert first.gains is None and first.reason.endswith('rad/s beyond it)')


def test_the_stalled_node_is_designed_from_the_nominal_design(stalled_design):
    design = stalled_design
    assert design.gains is not None, design.reason
    assert design.start == NOMINAL_START
    for stage, region in zip(STAGES, design.regions, strict=True):
        floor = region_family.FLOORS.get(stage)
        if floor is not None:  # every adapted region at least as tight as its floor
            assert region.alpha <= floor.alpha and region.xi >= floor.xi
    # Independent of the tuner: the whole closed loop (hsv_controller's matrices, numpy's
    # eigenvalues) decays faster than the floor's rate, and faster than the outer region's.
    abscissa = _whole_loop_abscissa(*STALLED, design.gains)
    assert abscissa < design.regions[OUTER_PD].alpha <= region_family.FLOORS['outer'].alpha


def test_a_node_designed_from_the_open_loop_keeps_its_gains_to_the_digit():
    schedule = load_schedule(config_files.schedule_file('default'))
    regions = json.loads(config_files.config_file('schedule_default_regions.json').read_text())
    speeds, altitudes = list(schedule.speeds), list(schedule.altitudes)
    # The stalled node's neighbour in V, designed from the open loop in the shipped file.
    i, j = speeds.index(4250.0), altitudes.index(STALLED[1])
    assert regions['designed'][i][j]
    design = design_point(PRESET, speeds[i], altitudes[j])
    assert design.start == OPEN_LOOP
    assert design.gains == schedule.node_gains(i, j)
    assert [r.as_dict() for r in design.regions] == regions['regions'][i][j]


def test_a_node_no_start_designs_says_why_with_numbers(monkeypatch):
    # A pitch floor tighter than the slow pitch mode's -0.0156 (open loop) and -0.0178 rad/s
    # (nominal start) at 2500 m/s, 31.4 km: both starts end beyond it.
    monkeypatch.setitem(region_family.FLOORS, 'pitch', Region(alpha=-0.019, xi=0.1))
    design = design_point(PRESET, 2500.0, 31397.017720881166)
    assert design.gains is None
    opened, nominal = design.reason.split(f'; from the {NOMINAL_START}: ')
    assert opened.startswith(f'from the {OPEN_LOOP}: stage pitch')
    assert nominal.startswith('stage pitch')
    for reason in (opened, nominal):
        assert 'needs a region looser than the floor Re s < -0.019' in reason
        assert 'rad/s beyond it' in reason
