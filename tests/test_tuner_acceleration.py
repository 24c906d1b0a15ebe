"""The accelerated tuning iteration reaches the fixed point of the plain one (issue 15).

Truth: the plain Fig. 4 iteration (every sweep the midpoint rule, no extrapolation) run to a
tolerance a thousand times tighter than the default; and the fixed-point property itself,
checked with guarded intervals computed afresh at the final gains.
"""

import dataclasses
import json

import numpy as np
import pytest
from gm_tuner.cascade import build_stage, paper_linear_model, run_cascade
from gm_tuner.intervals import guarded_interval
from gm_tuner.iteration import DEFAULT_MAX_SWEEPS, DEFAULT_TOLERANCE, Trajectories, tune_stage
from gm_tuner.presets import preset
from gm_tuner.region import Region
from gm_tuner.scheduling import with_stage_regions, without_alternatives
from gm_tuner.stages import affine_in_gain
from hsv_controller.gains import PAPER_GAINS
from hsv_sim.dynamics import Model
from hsv_sim.linearize import linearize
from hsv_sim.trim import trim

TIGHT = 1e-11


@pytest.fixture(scope='module')
def linear_model():
    return paper_linear_model()


def stage_start(linear_model, preset_name, stage_name):
    """The stage and its start gains as the cascade sets them (published upstream gains)."""
    spec = next(s for s in preset(preset_name).stages if s.stage == stage_name)
    stage = build_stage(linear_model, spec)
    start = PAPER_GAINS.replace(**{name: 0.0 for name in spec.gain_names}, **spec.fixed)
    return stage, spec.region, start


@pytest.mark.parametrize(
    'preset_name, stage_name', [('paper', 'pitch'), ('paper', 'outer'), ('paper-integral', 'outer')]
)
def test_accelerated_gains_equal_the_plain_fixed_point(linear_model, preset_name, stage_name):
    stage, region, start = stage_start(linear_model, preset_name, stage_name)
    fast, fast_result = tune_stage(stage, region, start)
    plain, plain_result = tune_stage(
        stage, region, start, tolerance=TIGHT, max_sweeps=400, accelerate=False
    )
    assert fast_result.converged and fast_result.accelerated > 0
    assert plain_result.accelerated == 0
    for name in stage.gain_names:
        assert fast[name] == pytest.approx(plain[name], rel=1e-6), name
    # Fewer sweeps than the plain iteration at the same tolerance (about half of them here).
    _, same_tolerance = tune_stage(stage, region, start, accelerate=False)
    assert fast_result.sweeps < 0.6 * same_tolerance.sweeps


@pytest.mark.parametrize('stage_name', ['pitch', 'outer'])
def test_final_gains_are_the_midpoints_of_their_intervals(linear_model, stage_name):
    # The fixed point of Eq. 12 itself, with the intervals computed afresh at the end.
    stage, region, start = stage_start(linear_model, 'paper', stage_name)
    gains, _ = tune_stage(stage, region, start)
    for name in stage.gain_names:
        A0, A1 = affine_in_gain(stage, gains, name)
        lo, hi = guarded_interval(A0, A1, gains[name], region)
        assert gains[name] == pytest.approx(0.5 * (lo + hi), rel=10 * DEFAULT_TOLERANCE)


def test_the_report_says_how_many_sweeps_and_why_it_stopped(linear_model):
    result = run_cascade(preset('paper'), linear_model)
    document = json.loads(json.dumps(result.as_dict(), allow_nan=False))
    for stage in document['stages']:
        assert stage['accelerated_sweeps'] <= stage['sweeps']
        assert 'tolerance 1e-08' in stage['stopped'], stage['stage']
    outer = document['stages'][-1]
    assert outer['accelerated_sweeps'] > 0
    assert len(outer['steps']) == 4 * outer['sweeps']


def test_max_sweeps_reached_is_reported_as_not_converged(linear_model):
    stage, region, start = stage_start(linear_model, 'paper', 'outer')
    # Eight sweeps do not settle the outer stage; its poles are already inside, so no error.
    gains, result = tune_stage(stage, region, start, max_sweeps=8, accelerate=False)
    assert not result.converged and result.sweeps == 8
    assert result.stopped == 'no convergence in 8 sweeps'
    assert region.contains(np.asarray(result.poles))


def test_a_run_restarted_without_extrapolation_is_the_plain_run(linear_model):
    # The paper's outer stage first extrapolates after its fourth sweep and settles in ten;
    # told to give up extrapolating after four, it does at the end of its fifth (the first
    # with an extrapolation made) and restarts: the result is the plain iteration's.
    stage, region, start = stage_start(linear_model, 'paper', 'outer')
    plain, plain_result = tune_stage(stage, region, start, accelerate=False)
    runs = Trajectories()
    gains, result = tune_stage(stage, region, start, trajectories=runs, restart_sweeps=4)
    assert gains == plain and result.accelerated == 0 and result.converged
    assert result.as_dict()['steps'] == plain_result.as_dict()['steps']
    assert result.stopped == (
        f'{plain_result.stopped} (without extrapolation: 5 sweeps with it did not settle)'
    )
    # The plain run's four sweeps before the extrapolated point are the abandoned run's.
    abandoned, restarted = runs.runs
    assert len(abandoned) == 5 * 4 and len(restarted) == 4 * plain_result.sweeps
    assert runs.reuses == 4 * 4
    assert [u.answer for u in restarted[:16]] == [u.answer for u in abandoned[:16]]
    assert restarted[16].gains != abandoned[16].gains
    # Without the restart, the run extrapolates and settles sooner.
    _, kept = tune_stage(stage, region, start, restart_sweeps=None)
    assert kept.accelerated > 0 and kept.converged and kept.sweeps < plain_result.sweeps


def test_an_extrapolation_that_does_not_settle_gives_way_to_the_plain_iteration():
    # The outer PD stage at V 7000 m/s, h 31.4 km (a node of the shipped schedule's grid)
    # after the pitch stage tuned in a member of its family (the second probe of the
    # bisection there): its extrapolated points wander inside the region for all 200 sweeps;
    # the plain iteration settles in 33, and so does the run told to restart after 40
    # sweeps, at the same gains.
    linear_model = linearize(trim(7000.0, 31397.017720881166, Model()))
    chosen = without_alternatives(preset('cascade-integral'))
    pitch = Region(alpha=-0.018100368001969732, xi=0.1, omega=5.0)
    adapted = with_stage_regions(chosen, [None, None, pitch, None, None])
    spec = chosen.stages[3]
    assert spec.stage == 'outer' and len(spec.gain_names) == 4
    upstream = dataclasses.replace(adapted, stages=adapted.stages[:3])
    start = run_cascade(upstream, linear_model).gains.replace(**spec.fixed)
    stage = build_stage(linear_model, spec)
    _, wandering = tune_stage(stage, spec.region, start, restart_sweeps=None)
    assert not wandering.converged and wandering.sweeps == DEFAULT_MAX_SWEEPS
    assert wandering.accelerated > 0
    plain, plain_result = tune_stage(stage, spec.region, start, accelerate=False)
    assert plain_result.converged and plain_result.sweeps < 40
    gains, result = tune_stage(stage, spec.region, start, restart_sweeps=40)
    assert result.converged and gains == plain
    assert result.stopped.endswith('(without extrapolation: 40 sweeps with it did not settle)')
