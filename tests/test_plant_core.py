"""The ROS-free plant core (hsv_sim.plant.Plant) against a second integrator and its own contract:
a refused step keeps the last good state, a model change acts at once."""

import math

import numpy as np
import pytest
from hsv_sim.envelope import Envelope
from hsv_sim.integrate import propagate, reference_solution
from hsv_sim.plant import BatchPlant, Plant, Stop, _derivative_violation
from hsv_sim.trim import trim
from hsv_sim.vehicle import Uncertainty


@pytest.fixture(scope='module')
def point():
    return trim(4500.0, 33500.0)


def test_steps_follow_dop853_with_the_command_held(point):
    plant = Plant(point.model, point.x, point.u, period=0.01)
    command = [point.u[0] + math.radians(0.5), point.u[1]]
    for _ in range(200):
        assert plant.step(command) is None
    assert plant.step_index == 200 and plant.time == pytest.approx(2.0, abs=1e-12)
    truth = reference_solution(point.model, point.x, command, 2.0)
    scale = np.maximum(np.abs(truth), 1.0)
    assert np.max(np.abs(plant.x - truth) / scale) < 1e-7
    # The held command moved the state: the comparison is not trim against trim.
    assert abs(plant.x[2] - point.x[2]) > 1e-4
    np.testing.assert_allclose(plant.derivative, point.model.derivatives(truth, command), atol=1e-6)


def test_a_refused_step_keeps_the_last_good_state_and_says_when_and_why(point):
    # A narrow alpha band (+-0.05 deg about the trim) that a full-nose-down command leaves.
    alpha = point.x[1]
    envelope = Envelope(alpha=(alpha - math.radians(0.05), alpha + math.radians(0.05)))
    plant = Plant(point.model, point.x, point.u, period=0.01, envelope=envelope)
    command = [math.radians(20.0), point.u[1]]
    stop = None
    while stop is None:
        x_good, t_good, x_dot_good = plant.x.copy(), plant.time, plant.derivative.copy()
        stop = plant.step(command)
    assert isinstance(stop, Stop) and 'alpha' in stop.reason and 'left the envelope' in stop.reason
    assert stop.time == pytest.approx(t_good + 0.01, abs=1e-12)
    np.testing.assert_array_equal(plant.x, x_good)
    np.testing.assert_array_equal(plant.derivative, x_dot_good)
    assert plant.time == t_good
    # Stopped for good: a later, harmless command is refused with the same stop.
    assert plant.step(point.u) is stop and plant.time == t_good


def test_a_start_outside_the_envelope_is_a_stop_at_zero(point):
    x = np.array(point.x)
    x[3] = 90_000.0
    plant = Plant(point.model, x, point.u, period=0.01)
    assert plant.stop.time == 0.0 and 'h = 90000' in plant.stop.reason
    assert plant.step(point.u) is plant.stop


def test_a_new_model_acts_at_once_and_the_period_is_checked(point):
    plant = Plant(point.model, point.x, point.u, period=0.01)
    assert np.max(np.abs(plant.derivative[:3])) < 1e-9  # trimmed
    plant.model = point.model.with_uncertainty(Uncertainty(cl=0.8))
    assert plant.derivative[1] > 1e-4  # less lift: alpha grows at once
    with pytest.raises(ValueError, match='period'):
        Plant(point.model, point.x, point.u, period=0.0)


def test_a_batch_plant_steps_each_sample_as_its_plant_and_stops_it_with_its_reason(point):
    # Three draws: nominal, less lift, and a strong elevator that the held command throws out
    # of a +-2 deg alpha band at 0.48 s (the stop must be that sample's alone); open loop.
    alpha = point.x[1]
    envelope = Envelope(alpha=(alpha - math.radians(2.0), alpha + math.radians(2.0)))
    samples = [Uncertainty(), Uncertainty(cl=0.9), Uncertainty(cm_delta_e=3.0)]
    batch = BatchPlant(point.model, samples, point.x, point.u, 0.02, envelope=envelope)
    plants = [
        Plant(point.model.with_uncertainty(s), point.x, point.u, 0.02, envelope=envelope)
        for s in samples
    ]
    command = [point.u[0] + math.radians(0.1), point.u[1]]
    for _ in range(150):
        flying = list(batch.index)
        for i in flying:
            plants[i].step(command)
        kept = batch.step(np.repeat(np.array(command)[:, None], len(flying), axis=1))
        assert [i for i, k in zip(flying, kept, strict=True) if not k] == [
            i for i in flying if plants[i].stop is not None
        ]
        for column, i in enumerate(batch.index):  # the compiled batch: the same bits
            assert np.array_equal(batch.x[:, column], plants[i].x)
            assert np.array_equal(batch.derivative[:, column], plants[i].derivative)
    assert batch.time == pytest.approx(3.0, abs=1e-12)
    stopped = [i for i, stop in enumerate(batch.stops) if stop is not None]
    assert stopped == [2] and list(batch.index) == [0, 1]
    assert batch.stops[2] == plants[2].stop and 'alpha' in batch.stops[2].reason
    assert batch.stops[2].time == pytest.approx(0.48, abs=1e-12)
    assert plants[0].stop is None and plants[1].stop is None
    with pytest.raises(ValueError, match='at least one sample'):
        BatchPlant(point.model, [], point.x, point.u, 0.01)


def test_the_float_path_is_bit_identical_to_numpy_arrays(point):
    # Plant steps plain floats (for speed); the same RK4 and derivative on numpy arrays and
    # numpy scalars (how it stepped before) must give the same bits, step after step, with a
    # command that changes every period (arrays, as the controller returns them) and with
    # the uncertainty multipliers off their defaults.
    model = point.model.with_uncertainty(Uncertainty(cl=0.8, cd=1.3, cm_q=1.1, density=0.97))
    plant = Plant(model, point.x, point.u, period=0.01)
    x = np.array(point.x, dtype=float)
    rng = np.random.default_rng(3)
    for _ in range(300):
        u = np.asarray(point.u, dtype=float) + rng.normal(0.0, [0.01, 0.02])
        assert plant.step(u) is None
        x = propagate(model, x, u, 0.01, 0.01)
        x_dot = model.derivatives(x, u)
        assert np.array_equal(plant.x, x) and np.array_equal(plant.derivative, x_dot)
    assert abs(plant.x[0] - point.x[0]) > 1e-3  # the commands moved the vehicle


def test_the_floats_and_the_arrays_of_a_step_are_the_same_numbers(point):
    # The plant keeps x and x' as floats and makes the arrays when read: the same bits, a new
    # array after every step (a reader's copy never changes under it).
    plant = Plant(point.model, point.x, point.u, period=0.01)
    command = [point.u[0] + math.radians(0.2), point.u[1]]
    x_before, x_dot_before = plant.x, plant.derivative
    assert plant.step(command) is None
    assert plant.x is not x_before and plant.derivative is not x_dot_before
    np.testing.assert_array_equal(x_before, point.x)
    assert plant.x.tolist() == plant.x_values
    assert plant.derivative.tolist() == list(plant.derivative_values)
    assert plant.derivative.tolist() == list(point.model.rates(plant.x_values, command))


def test_finite_derivatives_whose_sum_overflows_are_accepted():
    # The check sums x' first (inf and NaN propagate); a sum that overflows on finite entries
    # must not stop a run, while one infinite or NaN entry must.
    assert _derivative_violation((1e308, 1e308, 0.0, 0.0, 0.0, 0.0, 0.0)) is None
    assert 'not finite' in _derivative_violation((1.0, math.inf, 0.0, 0.0, 0.0, 0.0, 0.0))
    assert 'not finite' in _derivative_violation((math.nan, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    assert 'not finite' in _derivative_violation((math.inf, -math.inf, 0.0, 0.0, 0.0, 0.0, 0.0))
