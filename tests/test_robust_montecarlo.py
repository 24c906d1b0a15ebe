"""Monte Carlo statistics and the distributed engine (issue 13, items 3 and 5)."""

import math

import numpy as np
import pytest
from gm_tuner.robust.engine import EngineError, run_montecarlo
from gm_tuner.robust.montecarlo import (
    DEFAULT_THRESHOLDS,
    SamplingSpec,
    check_thresholds,
    clopper_pearson,
    run_samples,
)
from gm_tuner.robust.multipliers import MULTIPLIER_NAMES, MultiplierError
from hsv_controller.gains import PAPER_GAINS
from scipy import stats

SPEC = SamplingSpec(('cl_scale', 'cd_scale', 'cm_delta_e_scale'), spread=0.6, samples=4, seed=7)
# A 20 s run is enough to compare engines (the requirements are judged on whatever ran).
DURATION = 20.0


def test_clopper_pearson_against_the_binomial_tails():
    low, high = clopper_pearson(3, 50)
    # The interval's ends are where the binomial tail probabilities equal 2.5 %.
    assert stats.binom.sf(2, 50, low) == pytest.approx(0.025, rel=1e-8)
    assert stats.binom.cdf(3, 50, high) == pytest.approx(0.025, rel=1e-8)
    # Zero failures: the upper end is 1 - 0.025^(1/n); below 1e-3 from n = 3688.
    assert clopper_pearson(0, 3000)[1] == pytest.approx(1 - 0.025 ** (1 / 3000), rel=1e-10)
    assert clopper_pearson(0, 3688)[1] < 1e-3 < clopper_pearson(0, 3687)[1]


def test_draws_are_seeded_in_sample_order_and_respect_the_law():
    values = SamplingSpec(('cl_scale', 'cd_scale'), samples=4000, seed=1).draw()
    assert np.array_equal(
        values[:10], SamplingSpec(('cl_scale', 'cd_scale'), seed=1, samples=10).draw()
    )
    assert values.min() >= 0.5 and values.max() <= 1.5
    normal = SamplingSpec(MULTIPLIER_NAMES, 'normal', 0.1, 4000, 2).draw()
    assert normal.mean() == pytest.approx(1.0, abs=0.005)
    assert normal.std() == pytest.approx(0.1, rel=0.03)


def test_the_default_draw_is_3000_uniform_samples_of_seed_0_within_half():
    """The defaults (3000 samples, seed 0, uniform, spread 0.5), drawn again with numpy."""
    values = SamplingSpec(('cl_scale', 'cd_scale')).draw()
    expected = np.random.default_rng(0).uniform(0.5, 1.5, (3000, 2))
    assert np.array_equal(values, expected)


def test_uniform_draws_fill_their_interval():
    values = SamplingSpec(('cl_scale',), spread=0.2, samples=4000, seed=3).draw()[:, 0]
    assert 0.8 <= values.min() < 0.801 and 1.199 < values.max() <= 1.2
    assert stats.kstest(values, stats.uniform(0.8, 0.4).cdf).pvalue > 1e-3


@pytest.mark.parametrize(
    ('kwargs', 'message'),
    [
        ({'samples': 2.0}, 'samples must be an integer, not 2.0'),
        ({'seed': True}, 'seed must be an integer, not True'),
        ({'spread': True}, 'spread must be a number'),
        ({'spread': 0.0}, r'finite and > 0, not 0.0'),
        ({'spread': 1.0}, 'a uniform spread must be < 1'),
        ({'multipliers': ()}, 'no multiplier to sample'),
        ({'multipliers': ('cl_scale', 'cl_scale')}, 'named twice'),
        ({'samples': 0}, r'samples must be in \[1, 1000000\] samples, not 0'),
        ({'samples': -3}, r'samples must be in \[1, 1000000\]'),
        ({'samples': 10**12}, r'samples must be in \[1, 1000000\]'),  # 14.6 TiB of draws
        ({'seed': -1}, r'seed must be in \[0, 4294967295\], not -1'),
        ({'spread': math.nan}, 'finite'),
        ({'spread': math.inf}, 'finite'),
        ({'multipliers': ('lift',)}, 'unknown multiplier'),
        ({'distribution': 'cauchy'}, 'unknown distribution'),
    ],
)
def test_bad_sampling_is_refused(kwargs, message):
    arguments = {'multipliers': ('cl_scale',), **kwargs}
    with pytest.raises(MultiplierError, match=message):
        SamplingSpec(**arguments)


def test_outcomes_and_the_linear_prediction_per_sample():
    values = np.array([[1.0, 1.0, 1.0], [1.0, 1.0, 0.3]])
    out = run_samples(
        values, SPEC.multipliers, PAPER_GAINS.as_dict(), 'altitude-velocity', duration=30.0
    )
    # Nominal: stable, predicted stable; a weak elevator: diverges, predicted unstable.
    assert out['unstable'].tolist() == [False, True]
    assert out['predicted_stable'].tolist() == [True, False]
    assert not out['settling_violation_h'][0] and out['settling_violation_h'][1]


@pytest.fixture(scope='module')
def in_process():
    return run_montecarlo(SPEC, PAPER_GAINS, batch_size=4, duration=DURATION)


def test_any_split_and_a_two_worker_cluster_give_identical_results(in_process):
    clustered = run_montecarlo(SPEC, PAPER_GAINS, batch_size=1, workers=2, duration=DURATION)
    assert clustered.engine.startswith('dask local cluster') and not clustered.partial
    for key, values in in_process.outcomes.items():
        assert np.array_equal(values, clustered.outcomes[key], equal_nan=True), key
    assert in_process.summary == clustered.summary


def test_interrupt_keeps_the_finished_batches_marked_partial(in_process):
    def interrupt_after_first(done, total):
        if done < total:
            raise KeyboardInterrupt

    partial = run_montecarlo(
        SPEC, PAPER_GAINS, batch_size=2, progress=interrupt_after_first, duration=DURATION
    )
    assert partial.partial and partial.finished.tolist() == [True, True, False, False]
    assert partial.summary['samples'] == 2
    for key, values in in_process.outcomes.items():
        assert np.array_equal(values[:2], partial.outcomes[key][:2], equal_nan=True), key


def test_an_unreachable_scheduler_is_a_clear_error():
    with pytest.raises(EngineError, match='cannot reach the Dask scheduler'):
        run_montecarlo(SPEC, PAPER_GAINS, scheduler='tcp://127.0.0.1:9')


def test_thresholds_are_the_defaults_updated_and_bad_ones_are_named():
    assert check_thresholds(None) == DEFAULT_THRESHOLDS
    merged = check_thresholds({'limit_s': 2, 'overshoot_pct': 0.0})
    assert merged == {**DEFAULT_THRESHOLDS, 'limit_s': 2.0, 'overshoot_pct': 0.0}
    for value in (-1.0, math.nan, math.inf):
        with pytest.raises(MultiplierError, match='threshold settling_s must be finite and >= 0'):
            check_thresholds({'settling_s': value})
    with pytest.raises(MultiplierError, match="unknown threshold 'settle'"):
        check_thresholds({'settle': 1.0})
