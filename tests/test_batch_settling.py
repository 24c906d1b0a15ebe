"""The batch simulator's streamed settling times at the edges of the 2 % band: a completed
sample still outside the band at its last sample has not settled, one that comes in has,
and a sample that stopped has no settling time, each as its own scalar run says."""

import numpy as np
import pytest
from hsv_controller.batch import simulate_batch
from hsv_controller.scenarios import Scenario, SetpointStep
from hsv_controller.simulation import SETTLING_BAND, run_metrics, simulate
from hsv_sim.vehicle import Uncertainty

# Speed stepped at once, altitude a second later; 20 s: the nominal vehicle's altitude comes
# into the band (at ~12 s), its speed is still outside at the last sample; off-nominal lift
# and drag leave both outside; a weak elevator diverges at ~2.4 s, a weaker one flies on
# longer: samples that stop at two different steps.
SCENARIO = Scenario(
    name='settling-edges',
    mode='altitude',
    duration=20.0,
    steps=(SetpointStep(0.0, 'V', 30.0), SetpointStep(1.0, 'h', 50.0)),
)
SAMPLES = (
    Uncertainty(),
    Uncertainty(cl=0.5, cd=1.5),
    Uncertainty(cm_delta_e=0.3),
    Uncertainty(cm_delta_e=0.35),
)


def _settling_from_history(t, output, target, size, step_time):
    """The 2 % settling time of ``output`` after ``step_time`` counted from the samples
    directly: the time of the first sample after the last one outside the band, None if the
    last sample is outside (never settled), 0.0 if none is."""
    after = t >= step_time - 1e-9
    outside = np.abs(output[after] - target) > SETTLING_BAND * abs(size)
    if not outside.any():
        return 0.0
    last = np.flatnonzero(outside)[-1]
    if last == outside.size - 1:
        return None
    return float(t[after][last + 1] - step_time)


@pytest.fixture(scope='module')
def runs():
    batch = simulate_batch(SCENARIO, list(SAMPLES))
    return batch, [simulate(SCENARIO, uncertainty=u) for u in SAMPLES]


def test_the_samples_cover_every_edge_of_the_band(runs):
    batch, scalar = runs
    nominal = run_metrics(scalar[0])
    assert nominal['h'].settling_s is not None and nominal['V'].settling_s is None
    assert scalar[0].completed and scalar[1].completed
    stops = [run.stop.time for run in scalar[2:]]
    assert not batch.completed[2:].any() and stops[0] != stops[1]
    assert batch.stop_time[2:] == pytest.approx(stops)


def test_a_completed_sample_outside_the_band_at_its_last_sample_has_not_settled(runs):
    batch, scalar = runs
    for i, run in enumerate(scalar[:2]):
        for step in SCENARIO.steps:
            target = run.target(step.loop)[-1]
            expected = _settling_from_history(
                run.t, run.measured(step.loop), target, step.delta, step.time
            )
            assert expected == run_metrics(run)[step.loop].settling_s, (i, step.loop)
            got = batch.settling_s[step.loop][i]
            if expected is None:
                assert np.isnan(got), (i, step.loop, got)
            else:
                assert got == pytest.approx(expected, abs=1e-9), (i, step.loop)


def test_a_stopped_sample_has_no_settling_time_but_keeps_its_overshoot(runs):
    batch, scalar = runs
    for i, run in enumerate(scalar[2:], start=2):
        metrics = run_metrics(run)
        for loop in batch.loops:
            assert metrics[loop].settling_s is None
            assert np.isnan(batch.settling_s[loop][i]), (i, loop)
            assert batch.overshoot_pct[loop][i] == pytest.approx(
                metrics[loop].overshoot_pct, abs=1e-9
            )
            assert batch.final_error[loop][i] == pytest.approx(metrics[loop].final_error, abs=1e-9)


def test_a_loop_stepped_twice_is_measured_from_its_second_step():
    # h +50 m at 0 s, then +20 m at 6 s: the second step is -30 m, from the first's setpoint
    # (the scalar metrics take it from the reference just before the step, as flown).
    twice = Scenario(
        name='altitude-twice',
        mode='altitude',
        duration=20.0,
        steps=(SetpointStep(0.0, 'h', 50.0), SetpointStep(6.0, 'h', 20.0)),
    )
    samples = SAMPLES[:2]
    batch = simulate_batch(twice, list(samples))
    for i, u in enumerate(samples):
        (metric,) = run_metrics(simulate(twice, uncertainty=u)).values()
        assert metric.step_size == pytest.approx(-30.0)
        assert batch.overshoot_pct['h'][i] == pytest.approx(metric.overshoot_pct, abs=1e-9)
        assert batch.final_error['h'][i] == pytest.approx(metric.final_error, abs=1e-9)
        if metric.settling_s is None:
            assert np.isnan(batch.settling_s['h'][i])
        else:
            assert batch.settling_s['h'][i] == pytest.approx(metric.settling_s, abs=1e-9)
    # The size and its sign matter: a settling band (nominal) and an overshoot (off-nominal).
    assert np.isfinite(batch.settling_s['h'][0]) and batch.overshoot_pct['h'][1] > 100.0
