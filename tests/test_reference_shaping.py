"""Reference shaping and ramps in the controller (docs/control_law.md, "Reference shaping").

The shaped reference is checked against its own limits and against the time-optimal bound of
a rate- and acceleration-limited move (distance / rate + rate / accel), the feed-forward of
the reference's rate against the law written out by hand, and the ramp's lag against the
type-1 lag Kd r' / Kp that the measured rate alone would leave.
"""

import math

import numpy as np
import pytest
from hsv_controller.closed_loop import closed_loop
from hsv_controller.control_law import OUTPUTS, law_matrices
from hsv_controller.controller import Controller, trim_values
from hsv_controller.gains import PAPER_GAINS
from hsv_controller.loops import PAPER_LAW
from hsv_controller.reference_model import Shaping, recommended
from hsv_controller.scenarios import Scenario, SetpointStep
from hsv_controller.simulation import paper_trim, simulate
from hsv_sim.linearize import linearize

PERIOD = 0.01
# The paper's law, whose loops these tests shape.
LOOPS = PAPER_LAW.loop_names


@pytest.fixture(scope='module')
def point():
    return paper_trim()


def _replay(controller, loop, samples):
    """The reference of ``loop`` and its rate over ``samples`` samples, without a plant."""
    values, rates = [], []
    index = LOOPS.index(loop)
    for _ in range(samples):
        values.append(controller.reference_values()[index])
        rates.append(controller.reference_rates()[index])
        controller.advance_references()
    return np.array(values), np.array(rates)


@pytest.mark.parametrize(('distance', 'rate', 'accel'), [(500.0, 50.0, 2.0), (-30.0, 50.0, 2.0)])
def test_a_shaped_step_keeps_its_limits_and_arrives_without_overshoot(point, distance, rate, accel):
    controller = Controller(trim_values(point), PAPER_GAINS, shaping=Shaping({'h': (rate, accel)}))
    start = controller.references['h']
    controller.set_reference('h', start + distance)
    values, rates = _replay(controller, 'h', 20000)
    assert np.max(np.abs(rates)) <= rate * (1 + 1e-12)
    assert np.max(np.abs(np.diff(rates))) <= accel * PERIOD * (1 + 1e-12)
    moved = (values - start) * math.copysign(1.0, distance)
    assert np.max(moved) <= abs(distance) + 1e-9  # no overshoot
    arrived = np.flatnonzero(np.abs(moved - abs(distance)) < 1e-3 * abs(distance))[0] * PERIOD
    # No faster than the time-optimal move (triangular or trapezoidal speed profile); the
    # braking at accel / 2 costs at most 1.5 times that.
    peak = min(rate, math.sqrt(accel * abs(distance)))
    optimal = abs(distance) / peak + peak / accel
    assert optimal <= arrived <= 1.5 * optimal
    assert values[-1] == pytest.approx(start + distance, abs=1e-9)
    assert abs(rates[-1]) < 1e-9


def test_unshaped_a_ramp_is_the_ramp_itself_and_its_rate(point):
    controller = Controller(trim_values(point), PAPER_GAINS)
    start = controller.references['V']
    controller.set_target('V', start + 100.0, 5.0)
    values, rates = _replay(controller, 'V', 3000)
    t = np.arange(3000) * PERIOD
    ramp = np.minimum(start + 5.0 * t, start + 100.0)
    assert np.max(np.abs(values - ramp)) <= 1e-9
    assert np.all(rates[t < 20.0 - 1e-9] == 5.0) and np.all(rates[t > 20.0 + 1e-9] == 0.0)
    assert values[-1] == start + 100.0  # stops exactly on its end


def test_shaped_a_ramp_is_caught_up_with_and_followed_at_its_rate(point):
    shaping = Shaping({'h': (50.0, 2.0)})
    controller = Controller(trim_values(point), PAPER_GAINS, shaping=shaping)
    start = controller.references['h']
    controller.set_target('h', start + 3000.0, 20.0)
    values, rates = _replay(controller, 'h', 20000)
    t = np.arange(20000) * PERIOD
    ramp = np.minimum(start + 20.0 * t, start + 3000.0)
    middle = (t > 60.0) & (t < 120.0)
    assert np.max(np.abs(values[middle] - ramp[middle])) < 1e-6
    assert np.max(np.abs(rates[middle] - 20.0)) < 1e-6
    assert np.max(values) <= start + 3000.0 + 1e-9  # rounds the corner, no overshoot
    # It leaves the ramp where the braking curve v = sqrt(a d) meets 20 m/s (200 m before
    # the end) and stops on the end in about 2 v / a = 20 s.
    assert np.all(rates[(t > 60.0) & (t < 139.0)] == pytest.approx(20.0, abs=1e-6))
    arrived = t[np.flatnonzero(np.abs(values - start - 3000.0) < 1e-3)[0]]
    assert 150.0 < arrived < 165.0
    assert values[-1] == pytest.approx(start + 3000.0, abs=1e-9)


def test_the_reference_rate_enters_the_law_as_written_by_hand():
    """d_de = ... + Kp_theta (Kp_h e_h + Kd_h (r_h' - h')) and
    d_beta_c = Kp_V e_V + Kd_V (r_V' - V')."""
    g = PAPER_GAINS
    law = law_matrices(g, 'altitude')
    de, bc = OUTPUTS.index('delta_e'), OUTPUTS.index('beta_c')
    h, v, theta = LOOPS.index('h'), LOOPS.index('V'), LOOPS.index('theta')
    assert law.Dv[de, h] == pytest.approx(g['kp_theta'] * g['kd_h'], rel=1e-15)
    assert law.Dv[bc, v] == pytest.approx(g['kd_v'], rel=1e-15)
    assert law.Dv[bc, h] == 0.0 and law.Dv[de, v] == 0.0 and not law.Dv[:, theta].any()
    # z_theta' = e_theta = d_theta_d - d_theta, and d_theta_d holds Kd_h r_h'; nothing else.
    assert law.Ev[theta, h] == pytest.approx(g['kd_h'], rel=1e-15)
    ev = law.Ev.copy()
    ev[theta, h] = 0.0
    assert not ev.any()
    # In pitch mode the outer loops are off: no feed-forward at all.
    assert not law_matrices(g, 'pitch').Dv.any()


def test_the_linear_closed_loop_follows_a_ramp_without_the_type_1_lag(point):
    """[x; z]' = A [x; z] + B r + B_rate r' for the altitude ramp r = rho t, after 400 s:
    the feed-forward removes the lag Kd_h rho / Kp_h of the measured rate alone."""
    linear = linearize(point)
    closed = closed_loop(linear.A7, linear.B7, PAPER_GAINS, 'altitude')
    h = LOOPS.index('h')
    rho = 20.0  # m/s

    def ramp_error(rate_input):
        from scipy.signal import StateSpace, lsim

        c = np.zeros((1, closed.A.shape[0]))
        c[0, 3] = 1.0  # h (deviation)
        b = np.column_stack([closed.B[:, h], rate_input[:, h]])
        t = np.linspace(0.0, 400.0, 40001)
        u = np.column_stack([rho * t, np.full(t.size, rho)])
        _, y, _ = lsim(StateSpace(closed.A, b, c, np.zeros((1, 2))), u, t)
        return float(rho * t[-1] - y[-1])

    with_feed_forward = ramp_error(closed.B_rate)
    without = ramp_error(np.zeros_like(closed.B_rate))
    type_1 = PAPER_GAINS['kd_h'] * rho / PAPER_GAINS['kp_h']  # 80 m
    # On the ramp h' = r' (up to the slow growth of the rest of the error, which the trim's
    # dependence on h causes and only integral action removes), so the feed-forward is worth
    # Kd_h r' / Kp_h of error.
    assert without - with_feed_forward == pytest.approx(type_1, rel=0.02)


def test_an_altitude_ramp_is_flown_with_a_small_lag(point):
    plan = Scenario(
        'climb', 'altitude', 120.0, (SetpointStep(10.0, 'h', 1000.0, 10.0),), 'h +1 km at 10 m/s'
    )
    for shaping in (None, recommended()):
        result = simulate(plan, shaping=shaping, trim_point=point)
        assert result.completed
        error = result.measured('h') - result.reference('h')
        # Under half the type-1 lag Kd_h rho / Kp_h = 40 m that the measured rate alone leaves.
        assert np.max(np.abs(error)) < 0.5 * PAPER_GAINS['kd_h'] * 10.0 / PAPER_GAINS['kp_h']
        assert result.reference('h')[-1] == pytest.approx(point.x[3] + 1000.0, abs=1e-6)


def test_shaping_off_by_default_and_a_step_steps(point):
    controller = Controller(trim_values(point), PAPER_GAINS)
    assert not controller.shaping.active
    controller.set_reference('h', controller.references['h'] + 50.0)
    assert controller.references['h'] == point.x[3] + 50.0
    assert controller.reference_rates() == [0.0, 0.0, 0.0]


def test_state_and_restore_keep_the_shaped_reference_and_its_target(point):
    shaping = recommended()
    first = Controller(trim_values(point), PAPER_GAINS, shaping=shaping)
    first.set_target('V', first.references['V'] + 200.0, 5.0)
    for _ in range(700):
        first.advance_references()
    second = Controller(trim_values(point), PAPER_GAINS, shaping=shaping)
    second.restore(first.state)
    for _ in range(2000):
        first.advance_references()
        second.advance_references()
    assert second.reference_values() == first.reference_values()
    assert second.reference_rates() == first.reference_rates()
    assert second.target_values() == first.target_values()


def test_switching_shaping_off_puts_the_reference_on_its_target(point):
    controller = Controller(trim_values(point), PAPER_GAINS, shaping=recommended())
    controller.set_reference('h', controller.references['h'] + 500.0)
    controller.advance_references()
    assert controller.references['h'] < point.x[3] + 1.0
    controller.shaping = None
    assert controller.references['h'] == point.x[3] + 500.0


@pytest.mark.parametrize(
    ('limits', 'fragment'),
    [
        ({'h': (-1.0, 2.0)}, 'h_rate_max must be finite and >= 0 (0: unshaped), not -1'),
        ({'V': (5.0, 0.0)}, 'v_accel_max must be finite and > 0, not 0'),
        ({'theta': (math.nan, 1.0)}, 'theta_rate_max must be finite'),
        ({'h': (10.0, math.inf)}, 'h_accel_max must be finite'),
        ({'gamma': (1.0, 1.0)}, "unknown loop 'gamma'"),
        ({'h': ('fast', 1.0)}, 'h_rate_max must be a number'),
    ],
)
def test_bad_shaping_limits_are_refused_with_the_name(limits, fragment):
    with pytest.raises(ValueError, match='') as error:
        Shaping(limits)
    assert fragment in str(error.value)


def test_bad_ramps_are_refused(point):
    controller = Controller(trim_values(point), PAPER_GAINS)
    with pytest.raises(ValueError, match='rate must be finite and >= 0'):
        controller.set_target('h', 34000.0, -1.0)
    with pytest.raises(ValueError, match='rate must be finite and >= 0'):
        controller.set_target('h', 34000.0, math.nan)
    with pytest.raises(ValueError, match='step rate must be >= 0'):
        SetpointStep(1.0, 'h', 10.0, -2.0)
