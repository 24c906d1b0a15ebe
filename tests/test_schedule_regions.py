"""A design at every trimmed point: region families down to a floor, and the outer integral
gains (docs/scheduling.md). Every verdict is checked against eigenvalues at the point."""

import json
import math

import numpy as np
import pytest
from cli import assert_one_line_error, run_hsv
from gm_tuner.cascade import run_cascade
from gm_tuner.guarded_domain import closed_loop_abscissa, condition_loops
from gm_tuner.iteration import InfeasibleRegionError
from gm_tuner.presets import preset
from gm_tuner.region import Region
from gm_tuner.region_family import BeyondFloorError, RegionFamily
from gm_tuner.scheduling import design_point, with_stage_regions, without_alternatives
from hsv_controller.closed_loop import acting_integrators, closed_loop
from hsv_controller.gains import PAPER_GAINS
from hsv_controller.loops import PAPER_LAW
from hsv_sim.linearize import linearize
from hsv_sim.trim import trim

from gm_tuner import region_family

CASCADE = without_alternatives(preset('cascade'))
PITCH = [spec.stage for spec in CASCADE.stages].index('pitch')
# Above ~34.5 km the cascade's pitch stage cannot meet Re s < -0.02 (the pitch loop's slow mode,
# which its gains hardly move, sits at about -0.0156 rad/s at 36 km).
HIGH = (4500.0, 36000.0)


@pytest.fixture(scope='module')
def high_design():
    return design_point(CASCADE, *HIGH)


def test_the_preset_region_fails_there_and_the_tightest_member_is_met(high_design):
    target = CASCADE.stages[PITCH].region
    with pytest.raises(InfeasibleRegionError, match='stage pitch'):
        run_cascade(CASCADE, linearize(trim(*HIGH)))
    assert high_design.gains is not None and high_design.adapted == ('pitch',)
    achieved = high_design.regions[PITCH]
    floor = region_family.FLOORS['pitch']
    assert target.alpha < achieved.alpha < floor.alpha
    assert (achieved.xi, achieved.omega) == (target.xi, target.omega)
    # Eigenvalues at the point: every stage inside the region it was designed in ...
    loops = condition_loops(*HIGH, with_stage_regions(CASCADE, high_design.regions))
    assert loops.inside(high_design.gains)
    pitch_poles = loops.loops[PITCH][1].poles(high_design.gains)
    # ... the pitch stage not inside the preset's.
    assert not target.contains(pitch_poles)
    # The tightest member met, to the bisection's resolution: the one recorded as not met
    # lies between it and the preset's, and the tuner indeed does not meet it.
    unmet = high_design.unmet[PITCH]
    assert target.alpha <= unmet.alpha < achieved.alpha
    with pytest.raises(InfeasibleRegionError):
        regions = [None] * len(CASCADE.stages)
        regions[PITCH] = unmet
        run_cascade(with_stage_regions(CASCADE, regions), linearize(trim(*HIGH)))


def test_a_family_without_a_feasible_member_is_refused_with_the_numbers(monkeypatch):
    family = RegionFamily(Region(alpha=-0.02, xi=0.1, omega=5.0), Region(alpha=-0.002, xi=0.05))
    with pytest.raises(BeyondFloorError, match=r'Re s = -0\.001 rad/s .* floor Re s < -0\.002'):
        family.member(np.array([-0.001 + 0.01j, -0.001 - 0.01j, -1.0]))
    with pytest.raises(BeyondFloorError, match=r'damping 0\.0196 .* floor zeta > 0\.05'):
        family.member(np.array([-0.02 + 1.02j, -0.02 - 1.02j]))
    with pytest.raises(BeyondFloorError, match=r'\|s\| = 6 rad/s .* disk'):
        family.member(np.array([-6.0, -1.0]))
    # A floor the point cannot meet: no design, and the reason names the pole and the floor.
    monkeypatch.setitem(region_family.FLOORS, 'pitch', Region(alpha=-0.019, xi=0.1))
    design = design_point(CASCADE, *HIGH)
    assert design.gains is None
    assert 'stage pitch' in design.reason and 'floor Re s < -0.019' in design.reason


def _ramp_response(gains, integrators):
    """(a, b) of the linear closed loop's altitude following a unit ramp of its reference at
    the nominal trim: with x' = A x + B r and r = t, x -> -A^-1 B t - A^-2 B, so h -> a t + b
    and the tracking error t - h = (1 - a) t - b (a = 1, b = 0: no standing lag)."""
    model = linearize(trim(4500.0, 33500.0))
    loop = closed_loop(model.A7, model.B7, gains, 'altitude', integrators)
    column = loop.B[:, PAPER_LAW.loop_names.index('h')]
    inverse = np.linalg.inv(loop.A)
    return float(-(inverse @ column)[3]), float(-(inverse @ inverse @ column)[3])


def test_the_outer_integral_gains_remove_the_ramp_lag():
    nominal = linearize(trim(4500.0, 33500.0))
    pd = run_cascade(CASCADE, nominal).gains
    integral = run_cascade(without_alternatives(preset('cascade-integral')), nominal).gains
    assert pd['ki_h'] == pd['ki_v'] == 0.0
    assert integral['ki_h'] > 0.0 and integral['ki_v'] > 0.0
    # The PD gains are those of the cascade; only the integral gains are added.
    assert integral.replace(ki_h=0.0, ki_v=0.0) == pd
    # The whole loop with every acting integrator keeps the outer region (eigenvalues).
    every = acting_integrators(integral, 'altitude')
    assert {'h', 'V'} <= set(every)
    poles = closed_loop(nominal.A7, nominal.B7, integral, 'altitude', every).poles
    assert Region(alpha=-0.01, xi=0.4, omega=6.0).contains(poles)
    # PD: the error of a ramp grows (a != 1); with Ki_h it settles to a lag of a few
    # hundredths of a second (b, s: 0.25 m at 10 m/s of climb).
    pd_rate, _ = _ramp_response(pd, acting_integrators(pd, 'altitude'))
    rate, lag = _ramp_response(integral, every)
    assert abs(1.0 - pd_rate) > 1e-3
    assert rate == pytest.approx(1.0, abs=1e-9) and abs(lag) < 0.05


def test_fixed_gains_stability_is_that_of_the_whole_closed_loop():
    # The paper's gains are stable at the design point and not in the slow, high corner.
    assert closed_loop_abscissa(4500.0, 33500.0, PAPER_GAINS) < 0.0
    corner = closed_loop_abscissa(3000.0, 39000.0, PAPER_GAINS)
    model = linearize(trim(3000.0, 39000.0))
    loop = closed_loop(model.A7, model.B7, PAPER_GAINS, 'altitude')
    # The default integrators of the mode include the h and V ones (zero gains: poles at 0).
    assert corner > 0.0 and corner == pytest.approx(loop.poles.real.max(), abs=1e-9)
    assert math.isnan(closed_loop_abscissa(2500.0, 44000.0, PAPER_GAINS))


def test_envelope_cli_maps_the_stability_of_fixed_gains(tmp_path):
    grid = ('--speeds', 3000, 4500, 1500, '--altitudes', 33500, 39000, 5500, '--no-guard')
    out = tmp_path / 'env'
    result = run_hsv('envelope', *grid, '--gains', 'paper', '--out', out, check=True)
    report = json.loads((out / 'envelope.json').read_text())['fixed_gains']
    values = report['max_real_part']
    for i, speed in enumerate((3000.0, 4500.0)):
        for j, altitude in enumerate((33500.0, 39000.0)):
            assert values[i][j] == pytest.approx(
                closed_loop_abscissa(speed, altitude, PAPER_GAINS), abs=1e-12
            )
    assert values[0][1] > 0.0 and report['unstable_points'] == 1
    assert 'unstable at 1 of 4 trimmed points' in result.stdout
    assert (out / 'envelope.png').read_bytes()[:4] == b'\x89PNG'
    missing = tmp_path / 'missing.yaml'
    assert_one_line_error(
        run_hsv('envelope', *grid, '--gains', missing, '--out', out), 'missing.yaml'
    )


def test_a_stage_that_settles_outside_its_region_stops_and_says_where():
    from gm_tuner.cascade import build_stage
    from gm_tuner.iteration import tune_stage
    from hsv_controller.gains import Gains

    model = linearize(trim(*HIGH))
    gains = Gains()
    for spec in CASCADE.stages[:PITCH]:
        gains, _ = tune_stage(build_stage(model, spec), spec.region, gains)
    spec = CASCADE.stages[PITCH]
    sweeps = []
    with pytest.raises(InfeasibleRegionError) as caught:
        tune_stage(
            build_stage(model, spec),
            spec.region,
            gains,
            progress=lambda stage, sweep, at: sweeps.append(sweep),
        )
    assert 'settled outside the target' in str(caught.value) or 'stalled' in str(caught.value)
    assert max(sweeps) < 200  # the iteration's limit: it stopped by itself
    # The poles it ended at are handed back: the slow pitch mode outside Re s < -0.02.
    assert caught.value.gain_names == spec.gain_names
    assert -0.02 < caught.value.poles.real.max() < 0.0
