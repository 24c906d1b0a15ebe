"""Reproduction of the paper's gains by the guardian-map cascade (docs/tuning.md).

Truth: the published numbers (copied here, Liu, Liu, Sun 2014 section 5), and eigenvalues of
the controller's closed loop computed directly, independently of the tuner's pencils.
"""

import dataclasses
import json
import math

import numpy as np
import published
import pytest
from gm_tuner.cascade import paper_linear_model, run_cascade
from gm_tuner.intervals import feasible_intervals, guarded_interval, map_zeros
from gm_tuner.iteration import iterative_region
from gm_tuner.presets import preset
from gm_tuner.region import Region
from gm_tuner.stages import NotAffineError, Stage, affine_in_gain, paper_stages
from hsv_controller.closed_loop import closed_loop
from hsv_controller.gains import Gains
from hsv_controller.loops import LAW, PAPER_LAW
from scipy.optimize import brentq

PUBLISHED = published.GAINS
PUBLISHED_SHORT_PERIOD = published.SHORT_PERIOD_ROOTS[0]
STATED_REGIONS = {
    'k_a_q': Region(alpha=-1.0, xi=0.35, omega=10.0),
    'pitch': Region(alpha=-0.02, xi=0.1, omega=5.0),
}


@pytest.fixture(scope='module')
def linear_model():
    return paper_linear_model()


@pytest.fixture(scope='module')
def paper(linear_model):
    return run_cascade(preset('paper'), linear_model)


def stage_report(result, name):
    return next(report for report in result.stages if report.result.stage == name)


def relative_error(value, published):
    return abs(value - published) / abs(published)


def test_ka_alpha_reproduced_within_one_percent_and_literal_region_reported(paper):
    assert relative_error(paper.gains['k_a_alpha'], PUBLISHED['k_a_alpha']) < 0.01
    report = stage_report(paper, 'k_a_alpha')
    assert report.result.region == Region(alpha=0.01, omega=5.0)
    (literal,) = report.alternatives.values()
    assert literal['region'] == {'alpha': 0.01, 'omega': 10.0}
    assert 15.5 < literal['gains']['k_a_alpha'] < 16.0


def test_ka_q_within_three_percent(paper):
    assert relative_error(paper.gains['k_a_q'], PUBLISHED['k_a_q']) < 0.03


def test_pitch_gains_within_two_percent(paper):
    assert relative_error(paper.gains['kp_theta'], PUBLISHED['kp_theta']) < 0.02
    assert relative_error(paper.gains['ki_theta'], PUBLISHED['ki_theta']) < 0.02


def test_all_final_poles_inside_their_regions(paper):
    for report in paper.stages:
        assert report.result.inside, report.result.stage
        assert report.final_inside, report.result.stage
        assert report.result.converged, report.result.stage


def test_short_period_model_gives_the_published_roots_with_the_published_gains(linear_model):
    # Independent of the tuner: the controller's closed loop, (alpha, q) block.
    gains = Gains(k_a_alpha=PUBLISHED['k_a_alpha'], k_a_q=PUBLISHED['k_a_q'])
    A = closed_loop(linear_model.A5, linear_model.B5, gains, 'pitch', integrators=()).A
    poles = np.linalg.eigvals(A[1:3, 1:3])
    assert np.min(np.abs(poles - PUBLISHED_SHORT_PERIOD)) < 0.01


def test_pitch_poles_checked_on_the_undeflated_closed_loop(linear_model, paper):
    # The deflation must only remove the structural zero root: the full 6-state closed loop
    # has the same poles plus one at 0.
    gains = paper.gains
    full = closed_loop(linear_model.A5, linear_model.B5, gains, 'pitch', integrators=('theta',))
    poles = np.linalg.eigvals(full.A)
    structural = np.argmin(np.abs(poles))
    assert abs(poles[structural]) < 1e-9
    rest = np.delete(poles, structural)
    assert STATED_REGIONS['pitch'].contains(rest)
    deflated = stage_report(paper, 'pitch').final_poles
    assert np.sort_complex(deflated) == pytest.approx(np.sort_complex(rest), abs=1e-9)


def interval_by_eigenvalues(A0, A1, r0, region):
    """(r-, r+) by bracketing the worst-pole margin with eigenvalues only, then brentq."""

    def margin(r):
        return region.margin(np.linalg.eigvals(A0 + r * A1))

    ends = []
    for direction in (-1.0, 1.0):
        step = 1e-3 * (1.0 + abs(r0))
        inner = r0
        while margin(r0 + direction * step) > 0:
            inner = r0 + direction * step
            step *= 1.05
        # The first grid point outside lies in (inner, r0 + direction * step]: refine.
        outer = r0 + direction * step
        ends.append(brentq(margin, min(inner, outer), max(inner, outer), xtol=1e-13))
    return tuple(ends)


@pytest.mark.parametrize('stage_name', ['k_a_alpha', 'k_a_q', 'pitch', 'outer'])
def test_tuned_gains_are_midpoints_of_their_exact_intervals(paper, stage_name):
    report = stage_report(paper, stage_name)
    region = report.result.region
    for name in report.stage.gain_names:
        A0, A1 = affine_in_gain(report.stage, report.tuned_at, name)
        r0 = report.tuned_at[name]
        exact = guarded_interval(A0, A1, r0, region)
        assert exact == pytest.approx(report.result.final_intervals[name], rel=1e-9)
        scanned = interval_by_eigenvalues(A0, A1, r0, region)
        assert exact == pytest.approx(scanned, rel=1e-6), name
        assert r0 == pytest.approx(0.5 * (exact[0] + exact[1]), rel=1e-7), name


def test_the_final_intervals_read_as_the_report_writes_them(paper):
    # Computed when first read (FinalIntervals): one interval per gain, in sweep order, the
    # same in the JSON report as through the mapping, and the same at a second reading.
    for report in paper.stages:
        intervals = report.result.final_intervals
        names = list(report.stage.gain_names) if report.result.region is not None else []
        assert list(intervals) == names and len(intervals) == len(names)
        written = json.loads(json.dumps(report.as_dict()))['final_intervals']
        assert written == {name: list(intervals[name]) for name in names}
        assert dict(intervals) == dict(report.result.final_intervals)


def test_every_sweep_is_reported(paper):
    for report in paper.stages:
        steps = report.result.steps
        assert len(steps) == report.result.sweeps * len(report.stage.gain_names)
        for step in steps:
            lo, hi = step.interval
            if step.rule == 'guarded':
                assert lo < step.before < hi
            else:  # moved into the nearest target interval along the gain
                assert step.rule == 'reach' and step.region == report.result.region
                assert not lo < step.before < hi
            if math.isfinite(lo) and math.isfinite(hi):
                assert step.after == pytest.approx(0.5 * (lo + hi))
    document = json.loads(json.dumps(paper.as_dict(), allow_nan=False))
    assert set(document['gains']) == set(LAW.gain_names)
    assert [s['stage'] for s in document['stages']] == ['k_a_alpha', 'k_a_q', 'pitch', 'outer']
    assert document['stages'][2]['steps'][0]['interval'][0] is not None


def test_published_outer_preset_holds_the_published_gains(linear_model):
    result = run_cascade(preset('paper-published-outer'), linear_model)
    for name in ('kp_h', 'kd_h', 'kp_v', 'kd_v'):
        assert result.gains[name] == PUBLISHED[name]
    assert result.gains['ki_h'] == 0.0 and result.gains['ki_v'] == 0.0
    outer = stage_report(result, 'outer')
    assert outer.result.region is None and outer.result.sweeps == 0
    assert np.all(outer.final_poles.real < 0)  # the published outer loop is stable


def test_cascade_preset_meets_every_region(linear_model):
    result = run_cascade(preset('cascade'), linear_model)
    assert all(report.final_inside for report in result.stages)
    # Its pitch stage starts from the tuned (not the published) augmentation gains.
    pitch = stage_report(result, 'pitch')
    assert pitch.upstream['k_a_q'] == pytest.approx(result.gains['k_a_q'])


# The tuner's results as docs/tuning.md publishes them (six significant figures).
DOCUMENTED_TUNED = {
    'k_a_alpha': 4.04022,
    'k_a_q': 2.11848,
    'kp_theta': 3.95214,
    'ki_theta': 13.3049,
    'kp_h': 0.00177831,
    'kd_h': 0.00389939,
    'ki_h': 0.0,
    'kp_v': 0.154961,
    'kd_v': 0.018438,
    'ki_v': 0.0,
}
DOCUMENTED_INTEGRAL = {**PUBLISHED, 'ki_h': 1.16245e-4, 'kp_v': 0.207411, 'ki_v': 0.128290}


@pytest.mark.parametrize(
    ('integral', 'documented'),
    [(False, DOCUMENTED_TUNED), (True, DOCUMENTED_INTEGRAL)],
    ids=['paper', 'paper-integral'],
)
def test_paper_law_tuned_gains_are_the_documented_ones(integral, documented):
    plan = preset('paper-integral' if integral else 'paper')
    gains = run_cascade(dataclasses.replace(plan, law=PAPER_LAW), paper_linear_model()).gains
    assert gains.law == PAPER_LAW
    gains = gains.as_dict()
    assert gains == pytest.approx(documented, rel=5e-6, abs=0.0)


def test_every_stage_is_affine_in_each_of_its_gains(linear_model):
    gains = Gains(**{name: 0.3 + 0.1 * k for k, name in enumerate(LAW.gain_names)})
    for stage in paper_stages(linear_model):
        for name in stage.gain_names:
            A0, A1 = affine_in_gain(stage, gains, name)
            r = -1.7
            np.testing.assert_allclose(
                stage.matrix(gains.replace(**{name: r})), A0 + r * A1, atol=1e-9
            )


def test_a_non_affine_loop_is_refused(linear_model):
    # In the 5-state model V' depends on the throttle, so Kd_V closes an algebraic loop.
    def matrix(gains):
        loop = closed_loop(linear_model.A5, linear_model.B5, gains, 'altitude', ('theta',))
        return loop.A

    stage = Stage('five-state-velocity', 'test', ('kd_v',), matrix)
    with pytest.raises(NotAffineError, match='kd_v'):
        affine_in_gain(stage, Gains(kp_v=0.01, kd_v=0.3), 'kd_v')


@pytest.mark.parametrize('stage_name', ['pitch', 'outer'])
def test_guarded_intervals_on_the_plant_never_contain_an_outside_gain(paper, stage_name):
    # The plant's scaling (entries from 1e-7 to 4.5e3, outer gains ~1e-3) is where the
    # pencils are hardest; random gains around the tuned ones, iterative regions around
    # their poles, and a dense eigenvalue scan inside each exact interval.
    report = stage_report(paper, stage_name)
    rng = np.random.default_rng(len(stage_name))
    checked = 0
    for _ in range(25):
        gains = report.tuned_at.replace(
            **{n: report.tuned_at[n] * rng.uniform(0.3, 1.7) for n in report.stage.gain_names}
        )
        for name in report.stage.gain_names:
            A0, A1 = affine_in_gain(report.stage, gains, name)
            r0 = gains[name]
            region = iterative_region(report.result.region, np.linalg.eigvals(A0 + r0 * A1))
            lo, hi = guarded_interval(A0, A1, r0, region)
            finite_lo = lo if math.isfinite(lo) else r0 - 10 * abs(r0)
            finite_hi = hi if math.isfinite(hi) else r0 + 10 * abs(r0)
            inner = np.linspace(finite_lo, finite_hi, 402)[1:-1]
            eigenvalues = np.linalg.eigvals(A0[None] + inner[:, None, None] * A1[None])
            assert np.all(region.contains(eigenvalues)), (name, r0, lo, hi)
            for end in (lo, hi):
                if math.isfinite(end):
                    margin = region.margin(np.linalg.eigvals(A0 + end * A1))
                    assert abs(margin) < 1e-6, (name, end, margin)
            checked += 1
    assert checked == 25 * len(report.stage.gain_names)


def test_without_deflation_the_structural_root_blocks_the_pitch_stage(linear_model):
    # The 5-state pitch loop keeps the structural zero root for every gain: the damping
    # cone's map vanishes identically and no gain is feasible until it is deflated.
    def full(gains):
        return closed_loop(
            linear_model.A5, linear_model.B5, gains, 'pitch', integrators=('theta',)
        ).A

    gains = Gains(**{name: PUBLISHED[name] for name in ('k_a_alpha', 'k_a_q', 'kp_theta')})
    A0 = full(gains.replace(ki_theta=0.0))
    A1 = full(gains.replace(ki_theta=1.0)) - A0
    region = STATED_REGIONS['pitch']
    assert map_zeros(A0, A1, region).vanishing
    assert feasible_intervals(A0, A1, region) == []
    pitch = paper_stages(linear_model)[2]
    D0, D1 = affine_in_gain(pitch, gains, 'ki_theta')
    assert not map_zeros(D0, D1, region).vanishing
    assert any(lo < PUBLISHED['ki_theta'] < hi for lo, hi in feasible_intervals(D0, D1, region))
