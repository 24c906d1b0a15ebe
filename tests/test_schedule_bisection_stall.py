"""The bisection of design_point ends its stalled runs sooner (scheduling.BISECTION_STALL_SWEEPS)
and designs the same.

Truth: design_point with the bisection's runs stalling after the iteration's own STALL_SWEEPS,
at two nodes of the shipped schedule's grid whose pitch stage is adapted: one whose two
bisection members are not met (V 4835 m/s, h 26 km), one designed from the nominal design
where a shorter stall (3 sweeps) does change the design (V 7000 m/s, h 38.5 km).
"""

import pytest
from gm_tuner.cascade import run_cascade
from gm_tuner.iteration import STALL_SWEEPS, InfeasibleRegionError
from gm_tuner.presets import preset
from gm_tuner.scheduling import design_point, without_alternatives
from hsv_sim.dynamics import Model
from hsv_sim.linearize import linearize
from hsv_sim.trim import trim

from gm_tuner import scheduling

CHOSEN = without_alternatives(preset('cascade-integral'))


def designs(monkeypatch, speed, altitude, stalls):
    """design_point at (V, h) with the bisection's runs stalling after each of ``stalls``."""
    made = []
    for sweeps in stalls:
        monkeypatch.setattr(scheduling, 'BISECTION_STALL_SWEEPS', sweeps)
        made.append(design_point(CHOSEN, speed, altitude))
    return made


@pytest.mark.parametrize('speed, altitude', [(4835.365807607606, 26000.0), (7000.0, 38500.0)])
def test_a_shorter_stall_in_the_bisection_designs_the_same(monkeypatch, speed, altitude):
    assert scheduling.BISECTION_STALL_SWEEPS < STALL_SWEEPS
    sooner, full = designs(
        monkeypatch, speed, altitude, [scheduling.BISECTION_STALL_SWEEPS, STALL_SWEEPS]
    )
    assert sooner.adapted == full.adapted == ('pitch',)
    assert sooner.gains == full.gains
    assert (sooner.regions, sooner.unmet, sooner.start) == (full.regions, full.unmet, full.start)


def test_too_short_a_stall_changes_a_design(monkeypatch):
    # At V 7000 m/s, h 38.5 km (designed from the nominal design) a bisection member that
    # the full runs meet is not met when its runs stall after 3 sweeps.
    short, full = designs(monkeypatch, 7000.0, 38500.0, [3, STALL_SWEEPS])
    assert full.start == short.start == 'nominal design'
    assert short.regions != full.regions and short.gains != full.gains


def test_the_cascade_stalls_each_stage_after_its_own_sweeps():
    linear_model = linearize(trim(4835.365807607606, 26000.0, Model()))
    stalls = [STALL_SWEEPS, STALL_SWEEPS, 5, STALL_SWEEPS, STALL_SWEEPS]
    with pytest.raises(InfeasibleRegionError) as sooner:
        run_cascade(CHOSEN, linear_model, stall_sweeps=stalls)
    with pytest.raises(InfeasibleRegionError) as full:
        run_cascade(CHOSEN, linear_model)
    assert sooner.value.stage == full.value.stage == 'pitch'
    assert 'not improved in 5 sweeps' in str(sooner.value)
    assert f'not improved in {STALL_SWEEPS} sweeps' in str(full.value)
    assert sooner.value.gains != full.value.gains  # it ended sooner, elsewhere
