"""Infeasible and invalid regions end with a clear error naming the stage and the region."""

import numpy as np
import pytest
from gm_tuner.cascade import paper_linear_model, run_cascade
from gm_tuner.iteration import (
    InfeasibleRegionError,
    iterative_region,
    midpoint,
    tune_stage,
    update_gain,
)
from gm_tuner.presets import preset
from gm_tuner.region import Region
from gm_tuner.stages import augmentation_stage, pitch_stage
from hsv_controller.gains import PAPER_GAINS, Gains


@pytest.fixture(scope='module')
def linear_model():
    return paper_linear_model()


def test_single_gain_stage_with_an_unreachable_half_plane(linear_model):
    stage = augmentation_stage(linear_model, 'k_a_alpha', ('k_a_alpha',))
    # Truth: Ka_alpha only enters the q row at the alpha column, so the trace (the sum of
    # the two short-period poles) does not depend on it; Re < -5 for both would need a
    # trace below -10.
    traces = [np.trace(stage.matrix(Gains(k_a_alpha=k))) for k in (0.0, 3.0, 50.0)]
    assert np.ptp(traces) < 1e-12 and traces[0] > -10.0
    region = Region(alpha=-5.0)
    with pytest.raises(InfeasibleRegionError) as caught:
        tune_stage(stage, region, Gains())
    message = str(caught.value)
    assert 'stage k_a_alpha' in message and 'Re(s) < -5' in message
    assert caught.value.stage == 'k_a_alpha' and caught.value.region == region
    assert caught.value.proven  # exact: feasible_intervals is empty


def test_two_gain_stage_with_an_unreachable_half_plane(linear_model):
    stage = pitch_stage(linear_model)
    gains = PAPER_GAINS
    # Truth: the pitch gains act through the elevator on the q row only, via the theta and
    # integrator columns, so the trace of the (deflated) loop is the same for all of them;
    # five poles left of Re = -2 would need a trace below -10.
    traces = [
        np.trace(stage.matrix(gains.replace(kp_theta=kp, ki_theta=ki)))
        for kp, ki in ((0.0, 0.0), (4.0, 13.0), (40.0, 1.0))
    ]
    assert np.ptp(traces) < 1e-9 and traces[0] > -10.0
    with pytest.raises(InfeasibleRegionError, match=r'stage pitch: region Re\(s\) < -2') as caught:
        tune_stage(stage, Region(alpha=-2.0), gains, max_sweeps=30)
    assert not caught.value.proven  # several gains: the iteration only failed to find them


def test_cascade_stops_at_the_infeasible_stage(linear_model):
    plan = preset('paper').with_regions({'k_a_q': Region(alpha=-1.0, xi=0.99, omega=1.5)})
    with pytest.raises(InfeasibleRegionError, match='stage k_a_q'):
        run_cascade(plan, linear_model)


def test_unknown_stage_in_a_region_override():
    with pytest.raises(ValueError, match='unknown stage'):
        preset('paper').with_regions({'velocity': Region(alpha=-1.0)})
    with pytest.raises(ValueError, match='unknown preset'):
        preset('best')


def test_iterative_region_contains_the_poles_and_meets_the_target():
    target = Region(alpha=-1.0, xi=0.35, omega=10.0)
    unstable = np.array([0.6, -0.7])
    relaxed = iterative_region(target, unstable)
    assert relaxed.xi is None and relaxed.alpha > 0.6 and relaxed.contains(unstable)
    poor = np.array([-0.2 + 3j, -0.2 - 3j, -12.0])
    relaxed = iterative_region(target, poor)
    assert relaxed.contains(poor)
    assert relaxed.alpha > -0.2 and relaxed.xi < 0.35 and relaxed.omega > 12.0
    good = np.array([-3 + 1j, -3 - 1j])
    assert iterative_region(target, good) == target


def test_midpoint_rule():
    assert midpoint((1.0, 3.0), 2.5) == 2.0
    assert midpoint((1.0, np.inf), 2.0) == 3.0  # steps away from the finite end
    assert midpoint((-np.inf, 5.0), 4.0) == 3.0
    assert midpoint((-np.inf, np.inf), 7.0) == 7.0


def test_a_reachable_target_is_met_where_the_iterative_region_alone_stalls():
    # Wang-Stengel variant (centrifugal term, inverse-square gravity): from Kp = Ki = 0 the
    # Eqs. 8-11 midpoints stall with the long-term pair just right of Re = -0.02; moving to
    # the exact target interval along a gain as soon as one exists meets the region.
    linear_model = paper_linear_model('wang-stengel')
    stage = pitch_stage(linear_model)
    region = Region(alpha=-0.02, xi=0.1, omega=5.0)
    start = PAPER_GAINS.replace(kp_theta=0.0, ki_theta=0.0)
    assert region.contains(stage.poles(start.replace(ki_theta=0.5)))  # truth: feasible
    gains, result = tune_stage(stage, region, start)
    assert result.inside and result.converged
    assert region.contains(np.linalg.eigvals(stage.matrix(gains)))


def test_reach_rule_lands_inside_an_open_ended_target_interval():
    # A(r) = [[-r]]: Re(s) < -1 exactly for r > 1; from r0 = 0.2 the gain must land inside
    # (1, inf) at a distance of the gain's own size, not jump by an absolute amount.
    A0, A1 = np.array([[0.0]]), np.array([[-1.0]])
    new, interval, _, region, rule = update_gain(A0, A1, 0.2, Region(alpha=-1.0))
    assert rule == 'reach' and interval == pytest.approx((1.0, np.inf))
    assert 1.0 < new <= 2.0
    small = update_gain(A0 * 1e-3, A1 * 1e3, 0.2e-6, Region(alpha=-1.0))[0]
    assert 1e-3 < small <= 2e-3
