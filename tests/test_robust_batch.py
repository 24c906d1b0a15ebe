"""The batch simulator against the scalar offline simulation, sample by sample (issue 13, 4)."""

import numpy as np
import pytest
from hsv_bringup.gain_presets import integral_gains
from hsv_controller.batch import simulate_batch
from hsv_controller.scenarios import scenario
from hsv_controller.simulation import LIMIT_NAMES, run_metrics, simulate
from hsv_sim.vehicle import Uncertainty

SCENARIO = scenario('altitude-velocity')
SAMPLES = {
    'converging': Uncertainty(),
    'off-nominal': Uncertainty(cl=0.5, cd=1.5),
    # Weak elevator: the short period goes unstable, alpha leaves the envelope at ~2.4 s.
    'diverging': Uncertainty(cm_delta_e=0.3),
    # Weak engine and thin air: the throttle sits at its limit for most of the run.
    'saturating': Uncertainty(ct=0.4, cl=0.6, density=0.7),
}


@pytest.fixture(scope='module', params=['paper', 'tuned-integral'])
def runs(request):
    gains = {} if request.param == 'paper' else {'gains': integral_gains()}
    batch = simulate_batch(SCENARIO, list(SAMPLES.values()), record=True, **gains)
    scalar = [simulate(SCENARIO, uncertainty=u, **gains) for u in SAMPLES.values()]
    return batch, scalar


def test_every_sample_equals_its_scalar_run(runs):
    batch, scalar = runs
    for i, (label, run) in enumerate(zip(SAMPLES, scalar, strict=True)):
        n = run.t.size
        x = batch.history['x'][i]
        assert np.all(np.isfinite(x[:n])) and np.all(np.isnan(x[n:])), label
        scale = np.maximum(1.0, np.abs(run.x))
        assert np.max(np.abs(x[:n] - run.x) / scale) < 1e-9, label
        assert np.max(np.abs(batch.history['u'][i, :n] - run.u)) < 1e-9, label
        assert batch.completed[i] == run.completed, label
        if not run.completed:
            assert batch.stop_time[i] == pytest.approx(run.stop.time)
            assert batch.stop_reason[i] == run.stop.reason
        counts = run.limited.sum(axis=0)
        assert batch.limited_samples[:, i].tolist() == counts.tolist(), label
        assert batch.limited_any[i] == np.count_nonzero(run.limited.any(axis=1)), label


def test_streamed_metrics_equal_the_scalar_metrics(runs):
    batch, scalar = runs
    for i, run in enumerate(scalar):
        for loop, metric in run_metrics(run).items():
            assert batch.overshoot_pct[loop][i] == pytest.approx(metric.overshoot_pct, abs=1e-9)
            assert batch.final_error[loop][i] == pytest.approx(metric.final_error, abs=1e-9)
            if metric.settling_s is None:
                assert np.isnan(batch.settling_s[loop][i])
            else:
                assert batch.settling_s[loop][i] == pytest.approx(metric.settling_s, abs=1e-9)


def test_the_samples_cover_saturation_divergence_and_convergence(runs):
    batch, _ = runs
    labels = list(SAMPLES)
    assert not batch.completed[labels.index('diverging')]
    assert batch.completed[labels.index('converging')]
    throttle = LIMIT_NAMES.index('beta_c')
    assert batch.limited_samples[throttle, labels.index('saturating')] > 1000


def test_a_diverging_sample_does_not_touch_the_others():
    short = SCENARIO.with_duration(5.0)
    alone = simulate_batch(short, [SAMPLES['converging']], record=True)
    mixed = simulate_batch(short, [SAMPLES['diverging'], SAMPLES['converging']], record=True)
    assert not mixed.completed[0] and mixed.completed[1]
    assert np.array_equal(alone.history['x'][0], mixed.history['x'][1])


def test_at_another_period_the_batch_still_equals_its_scalar_runs():
    # 50 Hz: the plant core splits the period into two RK4 steps, for both simulators.
    short = SCENARIO.with_duration(4.0)
    samples = [SAMPLES['converging'], SAMPLES['off-nominal']]
    batch = simulate_batch(short, samples, period=0.02, record=True)
    for i, u in enumerate(samples):
        run = simulate(short, uncertainty=u, period=0.02)
        assert run.t.size == 201 and batch.completed[i]
        scale = np.maximum(1.0, np.abs(run.x))
        assert np.max(np.abs(batch.history['x'][i] - run.x) / scale) < 1e-9
        assert np.max(np.abs(batch.history['u'][i] - run.u)) < 1e-9


def test_samples_stopping_at_different_steps_each_fly_exactly_their_scalar_run():
    # The compiled batch steps each sample with the scalar run's operations in its order:
    # the same bits, including around the two samples that diverge (weak elevators) at
    # 2.41 s and 5.11 s and leave the arrays there, and a stable one flying on.
    short = SCENARIO.with_duration(8.0)
    samples = [
        Uncertainty(cm_delta_e=0.35),
        Uncertainty(cl=0.5, cd=1.5),
        Uncertainty(cm_delta_e=0.3),
        Uncertainty(ct=0.4, cl=0.6, density=0.7),
    ]
    batch = simulate_batch(short, samples, record=True)
    stops = []
    for i, u in enumerate(samples):
        run = simulate(short, uncertainty=u)
        n = run.t.size
        assert np.array_equal(batch.history['x'][i, :n], run.x), i
        assert np.array_equal(batch.history['u'][i, :n], run.u), i
        assert batch.completed[i] == run.completed
        assert np.all(np.isnan(batch.history['x'][i, n:]))
        if not run.completed:
            assert batch.stop_time[i] == run.stop.time and batch.stop_reason[i] == run.stop.reason
            stops.append(run.stop.time)
    assert stops == pytest.approx([5.11, 2.41])


def test_a_start_outside_the_envelope_stops_every_sample_at_zero_with_the_plants_reason():
    from hsv_controller.simulation import paper_trim
    from hsv_sim.envelope import Envelope
    from hsv_sim.plant import Plant

    point = paper_trim()
    low = Envelope(altitude=(5_000.0, point.x[3] - 1.0))  # the trim altitude is 1 m too high
    batch = simulate_batch(SCENARIO.with_duration(1.0), [SAMPLES['converging']] * 2, envelope=low)
    plant = Plant(point.model, point.x, point.u, 0.01, envelope=low)
    assert not batch.completed.any() and list(batch.stop_time) == [0.0, 0.0]
    assert batch.stop_reason == [plant.stop.reason] * 2 and 'h = ' in plant.stop.reason
    assert np.all(batch.end_time < 0.0)  # no sample recorded
