"""A line's trimmed runs and guarded segments where the line starts untrimmed and where the
vehicle is not the nominal one, against the trim and the closed loop's eigenvalues computed
at the points themselves."""

import math

import pytest
from gm_tuner.cascade import paper_linear_model, run_cascade
from gm_tuner.guarded_domain import closed_loop_abscissa, guarded_segment, trimmed_runs
from gm_tuner.presets import preset
from hsv_sim.dynamics import Model
from hsv_sim.trim_map import classify
from hsv_sim.vehicle import Uncertainty

CASCADE = preset('cascade')
NO_LIMITS = (-math.inf, math.inf)
ALTITUDE = 40000.0  # m: the line of constant h, too slow to trim at 2500 m/s
SPEEDS = [2500.0, 3500.0, 4000.0, 4500.0]
# Less lift: the vehicle needs more speed to trim on the same line.
WEAK_LIFT = Model(uncertainty=Uncertainty(cl=0.8))
# A weak elevator: the closed loop of the nominal gains is unstable at the design point.
WEAK_ELEVATOR = Model(uncertainty=Uncertainty(cm_delta_e=0.3))


def _trims(speed, model):
    return classify(speed, ALTITUDE, NO_LIMITS, model)[0] is not None


@pytest.mark.parametrize('model', [Model(), WEAK_LIFT], ids=['nominal', 'weak-lift'])
def test_a_run_after_an_untrimmed_node_starts_at_the_trim_boundary(model):
    trimmed = [_trims(v, model) for v in SPEEDS]
    assert trimmed == [False, True, True, True]
    ((low, high),) = trimmed_runs('V', ALTITUDE, SPEEDS, trimmed, model)
    assert high == SPEEDS[-1] and SPEEDS[0] < low < SPEEDS[1]
    # The start is the trim boundary of this vehicle to 1e-6 of the bracket.
    assert _trims(low, model) and not _trims(low - 1e-5 * (SPEEDS[1] - SPEEDS[0]), model)


def test_the_weaker_lift_moves_the_runs_start_to_higher_speed():
    starts = [
        trimmed_runs('V', ALTITUDE, SPEEDS, [_trims(v, m) for v in SPEEDS], m)[0][0]
        for m in (Model(), WEAK_LIFT)
    ]
    assert starts[1] > starts[0] + 1.0


@pytest.fixture(scope='module')
def nominal_gains():
    return run_cascade(CASCADE, paper_linear_model()).gains


def test_a_guarded_segment_is_judged_on_the_vehicle_it_is_given(nominal_gains):
    speed, altitude, run = 4500.0, 33500.0, (4450.0, 4550.0)
    # Eigenvalues of the whole closed loop, the other reading: stable for the nominal
    # vehicle, unstable with the weak elevator.
    assert closed_loop_abscissa(speed, altitude, nominal_gains) < 0.0
    assert closed_loop_abscissa(speed, altitude, nominal_gains, WEAK_ELEVATOR) > 0.0
    nominal = guarded_segment('V', altitude, speed, run, nominal_gains, CASCADE)
    assert nominal is not None and nominal.low <= speed <= nominal.high
    weak = guarded_segment('V', altitude, speed, run, nominal_gains, CASCADE, WEAK_ELEVATOR)
    assert weak is None
