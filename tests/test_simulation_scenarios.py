"""Offline closed loop: the paper's scenarios, robustness, integrator accuracy, divergence.

Requirements (issue 4) are checked on the recorded arrays directly: the setpoint and the
output at t = 100 s, the applied commands against the limits, the state against the
envelope. The metrics function itself is checked on signals with known answers.
"""

import math

import numpy as np
import pytest
from hsv_bringup.gain_presets import integral_gains
from hsv_controller.gains import PAPER_GAINS
from hsv_controller.scenarios import SCENARIOS, Scenario, SetpointStep, scenario
from hsv_controller.simulation import (
    actuator_summary,
    paper_trim,
    run_metrics,
    simulate,
    step_metrics,
)
from hsv_sim.integrate import reference_solution
from hsv_sim.vehicle import Uncertainty

CORNERS = [(0.5, 0.5), (0.5, 1.5), (1.5, 0.5), (1.5, 1.5)]
# Measured (see test_rk4_matches_dop853_over_the_scenario): RK4 at 10 ms against DOP853 at
# rtol = atol = 1e-10 over the 100 s altitude-velocity run differs by at most 7.9e-10 m in h
# and 2.0e-8 m/s in V. The bounds leave one decade for platform round-off.
RK4_MAX_H_DIFFERENCE = 1e-8  # m
RK4_MAX_V_DIFFERENCE = 2e-7  # m/s


@pytest.fixture(scope='module')
def point():
    return paper_trim()


@pytest.fixture(scope='module')
def altitude_velocity(point):
    return simulate(SCENARIOS['altitude-velocity'], trim_point=point)


@pytest.fixture(scope='module')
def pitch_step(point):
    return simulate(SCENARIOS['pitch-step'], trim_point=point)


def final_errors(result, point):
    """|h - h_d| and |V - V_d| at the last sample, from the arrays (commands: trim + step)."""
    assert result.t[-1] == pytest.approx(100.0)
    h_error = result.state('h')[-1] - (point.altitude + 50.0)
    v_error = result.state('V')[-1] - (point.speed + 30.0)
    return abs(h_error), abs(v_error)


# -- metrics on signals with known answers -------------------------------------------------


def test_metrics_of_a_first_order_step():
    t = np.arange(0.0, 20.0, 0.001)
    tau = 1.5
    y = np.where(t >= 1.0, 1.0 - np.exp(-(t - 1.0) / tau), 0.0)
    m = step_metrics(t, 3.0 + 2.0 * y, np.full(t.size, 5.0), 1.0, 3.0)
    assert m.overshoot_pct == 0.0
    assert m.settling_s == pytest.approx(tau * math.log(50.0), abs=2e-3)  # e^-t/tau = 0.02
    assert m.final_error == pytest.approx(-2.0 * math.exp(-(t[-1] - 1.0) / tau), abs=1e-12)


def test_metrics_of_an_underdamped_step():
    zeta, wn = 0.3, 2.0
    wd = wn * math.sqrt(1 - zeta**2)
    t = np.arange(0.0, 30.0, 0.0005)
    phi = math.acos(zeta)
    y = 1.0 - np.exp(-zeta * wn * t) * np.sin(wd * t + phi) / math.sqrt(1 - zeta**2)
    m = step_metrics(t, -y, np.full(t.size, -1.0), 0.0, 0.0)  # a negative step
    assert m.overshoot_pct == pytest.approx(
        100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), rel=1e-4
    )
    # Settled once the envelope exp(-zeta wn t)/sqrt(1-zeta^2) is below 2 %, within a cycle.
    envelope_time = -math.log(0.02 * math.sqrt(1 - zeta**2)) / (zeta * wn)
    assert envelope_time - 2 * math.pi / wd < m.settling_s <= envelope_time


def test_metrics_of_a_run_that_never_settles():
    t = np.linspace(0.0, 10.0, 101)
    m = step_metrics(t, np.sin(t), np.ones(t.size), 0.0, 0.0)
    assert m.settling_s is None


# -- scenarios as data ---------------------------------------------------------------------


def test_scenarios_are_the_papers():
    pitch = scenario('pitch-step')
    assert pitch.mode == 'pitch'
    assert pitch.steps == (SetpointStep(2.0, 'theta', math.radians(2.0)),)
    both = scenario('altitude-velocity')
    assert both.mode == 'altitude' and both.duration == 100.0
    assert {(s.loop, s.delta) for s in both.steps} == {('h', 50.0), ('V', 30.0)}
    with pytest.raises(ValueError, match='unknown scenario'):
        scenario('loop-the-loop')


def test_steps_fall_on_exact_samples():
    steps = Scenario('s', 'altitude', 1.0, (SetpointStep(0.3, 'h', 1.0), SetpointStep(0.0, 'V', 1)))
    assert [s.sample(0.01) for s in steps.steps] == [0, 30]  # 0.3 / 0.01 = 29.999999999999996
    assert steps.steps_between(-1, 0, 0.01) == [steps.steps[0]]
    assert steps.steps_between(29, 30, 0.01) == [steps.steps[1]]
    assert steps.steps_between(30, 100, 0.01) == []


def test_step_is_applied_at_its_sample(pitch_step, point):
    reference = pitch_step.reference('theta')
    k = np.flatnonzero(reference != point.theta)[0]
    assert pitch_step.t[k] == pytest.approx(2.0, abs=1e-12)
    assert reference[k] == point.theta + math.radians(2.0)


# -- the paper's scenarios, paper gains ----------------------------------------------------


def test_nominal_altitude_velocity_meets_the_commands(altitude_velocity, point):
    assert altitude_velocity.completed
    h_error, v_error = final_errors(altitude_velocity, point)
    assert h_error < 1.0 and v_error < 0.5
    metrics = run_metrics(altitude_velocity)
    assert metrics['h'].settling_s is not None and metrics['h'].settling_s < 20.0


def test_nominal_altitude_velocity_respects_the_actuators(altitude_velocity):
    limits = altitude_velocity.controller.limits
    delta_e, beta_c = altitude_velocity.u[:, 0], altitude_velocity.u[:, 1]
    assert limits.delta_e[0] <= delta_e.min() and delta_e.max() <= limits.delta_e[1]
    assert limits.beta_c[0] <= beta_c.min() and beta_c.max() <= limits.beta_c[1]
    rates = np.abs(np.diff(delta_e)) / altitude_velocity.controller.period
    assert rates.max() <= limits.delta_e_rate * (1 + 1e-12)
    # The law itself never asks for more deflection or throttle than the actuators have;
    # only the elevator rate limit acts, for a few samples after the steps.
    unsaturated = altitude_velocity.unsaturated
    assert np.all((limits.delta_e[0] < unsaturated[:, 0]) & (unsaturated[:, 0] < limits.delta_e[1]))
    assert np.all((limits.beta_c[0] < unsaturated[:, 1]) & (unsaturated[:, 1] < limits.beta_c[1]))
    clipped = actuator_summary(altitude_velocity)['limited_samples']
    assert clipped['delta_e'] == 0 and clipped['beta_c'] == 0
    assert 0 < clipped['delta_e_rate'] < 50


def test_pitch_step_settles_fast_with_small_overshoot(pitch_step):
    assert pitch_step.completed
    theta = run_metrics(pitch_step)['theta']
    assert theta.settling_s is not None and theta.settling_s < 3.0
    assert theta.overshoot_pct < 25.0
    # The throttle is held at trim in pitch mode.
    assert np.all(pitch_step.u[:, 1] == pitch_step.trim_point.u[1])


# -- robustness ----------------------------------------------------------------------------


@pytest.mark.parametrize(('cl', 'cd'), CORNERS)
def test_paper_pd_law_does_not_diverge_under_cl_cd_errors(point, cl, cd):
    result = simulate(
        SCENARIOS['altitude-velocity'], uncertainty=Uncertainty(cl=cl, cd=cd), trim_point=point
    )
    assert result.completed, result.stop
    # Converging, not drifting: the flight path is level and the speed steady at the end.
    x_dot = point.model.with_uncertainty(result.uncertainty).derivatives(result.x[-1], result.u[-1])
    assert abs(x_dot[3]) < 0.5 and abs(x_dot[0]) < 0.05  # h' (m/s), V' (m/s^2)


@pytest.mark.parametrize(('cl', 'cd'), CORNERS)
def test_integral_law_meets_the_commands_under_cl_cd_errors(point, cl, cd):
    gains = integral_gains()  # guardian-map tuned Ki_h, Kp_V, Ki_V on the paper's gains
    assert gains['ki_h'] > 0 and gains['ki_v'] > 0
    result = simulate(
        SCENARIOS['altitude-velocity'],
        gains=gains,
        uncertainty=Uncertainty(cl=cl, cd=cd),
        trim_point=point,
    )
    assert result.completed, result.stop
    h_error, v_error = final_errors(result, point)
    assert h_error < 1.0 and v_error < 0.5


def test_pd_law_leaves_errors_that_the_integral_law_removes(point):
    """The reason for the extension: with CL x0.5 the PD law misses the altitude by tens of m."""
    result = simulate(
        SCENARIOS['altitude-velocity'], uncertainty=Uncertainty(cl=0.5, cd=0.5), trim_point=point
    )
    h_error, _ = final_errors(result, point)
    assert h_error > 10.0


# -- integrator accuracy -------------------------------------------------------------------


def test_rk4_matches_dop853_over_the_scenario(altitude_velocity, point):
    reference = simulate(
        SCENARIOS['altitude-velocity'],
        trim_point=point,
        propagator=lambda model, x, u, duration: reference_solution(model, x, u, duration),
    )
    h_difference = np.max(np.abs(altitude_velocity.state('h') - reference.state('h')))
    v_difference = np.max(np.abs(altitude_velocity.state('V') - reference.state('V')))
    assert h_difference < RK4_MAX_H_DIFFERENCE
    assert v_difference < RK4_MAX_V_DIFFERENCE


# -- divergence ----------------------------------------------------------------------------


def test_wrong_sign_gains_stop_at_the_envelope(point):
    wrong = PAPER_GAINS.replace(
        k_a_alpha=-PAPER_GAINS['k_a_alpha'], kp_theta=-PAPER_GAINS['kp_theta']
    )
    result = simulate(SCENARIOS['altitude-velocity'], gains=wrong, trim_point=point)
    assert not result.completed
    assert 0.0 < result.stop.time < 100.0
    assert 'envelope' in result.stop.reason or 'finite' in result.stop.reason
    # Every recorded state is inside the envelope; the run stopped at the first one outside.
    assert result.t[-1] == pytest.approx(result.stop.time - result.controller.period)
    assert run_metrics(result)['h'].settling_s is None
