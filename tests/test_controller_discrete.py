"""The discrete controller: limits, anti-windup, bumpless transfer, state, input checks.

Truths are computed here from the law's definition (docs/control_law.md) and the documented
discretization z[k+1] = z[k] + T e[k], not read back from the controller.
"""

import dataclasses
import math

import numpy as np
import pytest
from hsv_controller.controller import ActuatorLimits, Controller, trim_values
from hsv_controller.gains import PAPER_GAINS, paper_gains
from hsv_controller.loops import PAPER_LAW
from hsv_controller.simulation import paper_trim
from hsv_sim.integrate import propagate

T = 0.01
INTEGRAL_GAINS = PAPER_GAINS.replace(ki_h=2e-5, ki_v=1e-3)


@pytest.fixture(scope='module')
def point():
    return paper_trim()


def make(point, gains=PAPER_GAINS, mode='altitude', **kwargs):
    return Controller(trim_values(point), gains, mode, **kwargs)


def hold_at_trim(controller, point, samples):
    """Updates with the plant frozen at trim; returns the commands."""
    return np.array([controller.update(point.x, np.zeros(7)) for _ in range(samples)])


def fly(controller, point, samples, x=None, u=None):
    """Closed loop on the nominal model, as the simulation runs it; returns (x, u, commands)."""
    x = np.array(point.x if x is None else x, dtype=float)
    u = np.array(point.u if u is None else u, dtype=float)
    commands = []
    for _ in range(samples):
        u = controller.update(x, point.model.derivatives(x, u))
        commands.append(u)
        x = propagate(point.model, x, u, T, T)
    return x, u, np.array(commands)


# -- the law at trim and the discretization ----------------------------------------------


def test_at_trim_the_command_is_the_trim(point):
    commands = hold_at_trim(make(point), point, 5)
    assert np.array_equal(commands, np.tile(point.u, (5, 1)))


def test_pitch_integrator_is_forward_euler_of_the_error(point):
    controller = make(point, mode='pitch')
    error = math.radians(0.1)  # small enough to stay clear of every limit
    controller.set_reference('theta', point.theta + error)
    commands = hold_at_trim(controller, point, 4)
    k = np.arange(4)
    # d_de[k] = Kp e + Ki z[k], z[k] = k T e (plant frozen, so e is constant)
    expected = (
        point.u[0] + PAPER_GAINS['kp_theta'] * error + PAPER_GAINS['ki_theta'] * k * T * error
    )
    assert np.allclose(commands[:, 0], expected, rtol=0, atol=1e-15)
    assert controller.integrators[0] == pytest.approx(4 * T * error, rel=1e-12)
    assert np.all(commands[:, 1] == point.u[1])  # throttle held at trim in pitch mode


def test_zero_gain_integrators_of_the_paper_law_hold(point):
    controller = make(point, paper_gains(PAPER_LAW))  # Ki_h = Ki_V = 0 (and no other loop)
    controller.set_reference('h', point.altitude + 1.0)
    controller.set_reference('V', point.speed + 1.0)
    hold_at_trim(controller, point, 10)
    assert controller.integrators[1:] == (0.0, 0.0)
    assert controller.last_update.held == ('h', 'V')


# -- limits --------------------------------------------------------------------------------


def test_limits_reject_nonsense():
    for kwargs in (
        {'delta_e': (0.1, -0.1)},
        {'delta_e': (-0.1, math.nan)},
        {'beta_c': (1.0, 1.0)},
        {'delta_e_rate': 0.0},
        {'delta_e_rate': -1.0},
        {'delta_e_rate': math.inf},
    ):
        with pytest.raises(ValueError):
            ActuatorLimits(**kwargs)


def test_limits_apply_range_then_rate():
    limits = ActuatorLimits(delta_e=(-0.2, 0.2), delta_e_rate=1.0, beta_c=(0.0, 1.0))
    applied, active = limits.apply([0.5, 1.5], [0.195, 0.5], 0.01)
    assert applied.tolist() == pytest.approx([0.2, 1.0])
    assert active == ('delta_e', 'beta_c')
    applied, active = limits.apply([0.5, 0.5], [0.0, 0.5], 0.01)
    assert applied[0] == pytest.approx(0.01) and active == ('delta_e', 'delta_e_rate')
    applied, active = limits.apply([-0.005, 0.5], [0.0, 0.5], 0.01)
    assert applied.tolist() == [-0.005, 0.5] and active == ()


def test_trim_outside_limits_is_rejected(point):
    with pytest.raises(ValueError, match='outside the actuator limits'):
        make(point, limits=ActuatorLimits(beta_c=(0.5, 1.0)))


def test_elevator_ramps_at_its_rate_limit_after_a_step(point):
    limits = ActuatorLimits()
    controller = make(point, mode='pitch', limits=limits)
    step = math.radians(2.0)
    controller.set_reference('theta', point.theta + step)
    commands = hold_at_trim(controller, point, 30)
    per_sample = limits.delta_e_rate * T
    jumps = np.diff(np.concatenate([[point.u[0]], commands[:, 0]]))
    assert np.max(np.abs(jumps)) <= per_sample * (1 + 1e-12)
    # The unsaturated jump Kp_theta * step needs ceil(jump / per_sample) samples at the limit.
    needed = math.ceil(PAPER_GAINS['kp_theta'] * step / per_sample)
    assert np.allclose(jumps[: needed - 1], per_sample, rtol=1e-9)


# -- anti-windup ---------------------------------------------------------------------------


def test_saturated_pitch_integrator_holds(point):
    controller = make(point, mode='pitch')
    # 10 deg of pitch error asks Kp_theta * 10 deg = 39 deg of elevator: saturated throughout.
    controller.set_reference('theta', point.theta + math.radians(10.0))
    commands = hold_at_trim(controller, point, 200)
    assert commands[-1, 0] == pytest.approx(controller.limits.delta_e[1])
    assert controller.integrators[0] == 0.0  # without anti-windup: 200 T e = 0.35 rad s
    # Back to trim: the elevator leaves the limit at once (no wound-up integral to unwind).
    controller.set_reference('theta', point.theta)
    after = hold_at_trim(controller, point, 200)
    assert after[-1, 0] == pytest.approx(point.u[0], abs=1e-12)


def test_saturated_integrator_of_the_paper_law_still_unwinds(point):
    """Anti-windup holds only the push into the limit; an integrand that pulls out runs."""
    controller = make(point, paper_gains(PAPER_LAW), mode='pitch')
    # A large stored integral saturates the elevator high although the error is negative.
    wound = controller.limits.delta_e[1] / PAPER_GAINS['ki_theta'] * 2.0
    controller.restore(dataclasses.replace(controller.state, integrators=(wound, 0.0, 0.0)))
    error = -math.radians(0.5)
    controller.set_reference('theta', point.theta + error)
    hold_at_trim(controller, point, 10)
    assert controller.last_update.limited  # still clipped
    assert controller.integrators[0] == pytest.approx(wound + 10 * T * error, rel=1e-12)


def test_saturated_throttle_holds_velocity_integrator(point):
    controller = make(point, gains=INTEGRAL_GAINS)
    controller.set_reference('V', point.speed + 1000.0)  # asks beta_c = 0.217 + 10
    commands = hold_at_trim(controller, point, 50)
    assert np.all(commands[:, 1] == controller.limits.beta_c[1])
    assert controller.integrators[2] == 0.0
    assert 'V' in controller.last_update.held


def test_frozen_integrators_hold_and_commands_continue(point):
    controller = make(point, gains=INTEGRAL_GAINS)
    controller.set_reference('h', point.altitude + 1.0)
    hold_at_trim(controller, point, 5)
    before = controller.integrators
    controller.freeze_integrators = True
    commands = hold_at_trim(controller, point, 20)
    assert controller.integrators == before
    assert np.all(np.isfinite(commands))
    controller.freeze_integrators = False
    hold_at_trim(controller, point, 1)
    assert controller.integrators != before


# -- bumpless transfer ---------------------------------------------------------------------


def switch_in_flight(point, switch):
    """Fly 5 s after a step, switch (or not), fly one more sample.

    Returns (the law's deviation command at the last measurement before and after the
    switch, the unsaturated command of the next sample).
    """
    controller = make(point, gains=INTEGRAL_GAINS)
    controller.set_reference('h', point.altitude + 50.0)
    controller.set_reference('V', point.speed + 30.0)
    controller.set_reference('theta', point.theta + math.radians(1.0))  # used in pitch mode
    x, u, _ = fly(controller, point, 500)
    last_y = np.array(controller.state.measurement)
    before = controller.law(last_y)
    switch(controller)
    after = controller.law(last_y)
    fly(controller, point, 1, x, u)
    return (
        np.array([before.delta_e, before.beta_c]),
        np.array([after.delta_e, after.beta_c]),
        controller.last_update.unsaturated,
    )


def naive(**changes):
    """The same switch without transfer: restore() takes gains and mode as they are."""
    return lambda c: c.restore(dataclasses.replace(c.state, **changes))


NEW_GAINS = INTEGRAL_GAINS.replace(kp_theta=5.0, ki_theta=10.0, kp_h=0.002, kp_v=0.02, ki_v=2e-3)


def test_gain_change_is_bumpless(point):
    before, after, switched = switch_in_flight(point, lambda c: c.set_gains(NEW_GAINS))
    # At the measurement of the switch the new law gives the old command, to round-off.
    assert np.allclose(after, before, rtol=0, atol=1e-13)
    _, _, unchanged = switch_in_flight(point, lambda c: None)
    _, jumped, bumped = switch_in_flight(point, naive(gains=NEW_GAINS))
    assert np.all(np.abs(jumped - before) > 1e-3)  # the truth: without transfer it jumps
    # One sample on, the switched law differs only by the new gains acting on 10 ms of motion.
    assert np.all(np.abs(bumped - unchanged) > 30 * np.abs(switched - unchanged))


def test_mode_change_is_bumpless(point):
    before, after, switched = switch_in_flight(point, lambda c: c.set_mode('pitch'))
    # Pitch mode holds the throttle at trim (the law's definition): only the elevator can
    # be kept continuous.
    assert after[0] == pytest.approx(before[0], abs=1e-13)
    assert after[1] == 0.0
    _, jumped, _ = switch_in_flight(point, naive(mode='pitch'))
    assert abs(jumped[0] - before[0]) > 1e-3
    # Back to altitude mode the throttle continues from the pitch mode's (trim) value.
    before, after, _ = switch_in_flight(
        point, lambda c: (c.set_mode('pitch'), c.set_mode('altitude'))
    )
    assert after[0] == pytest.approx(before[0], abs=1e-13)
    assert after[1] == pytest.approx(0.0, abs=1e-13)
    assert abs(before[1]) > 1e-2


# -- state ---------------------------------------------------------------------------------


def test_state_save_and_restore_reproduces_the_run(point):
    controller = make(point, gains=INTEGRAL_GAINS)
    controller.set_reference('h', point.altitude + 50.0)
    x, u, _ = fly(controller, point, 100)
    saved = controller.state
    _, _, first = fly(controller, point, 50, x, u)
    controller.restore(saved)
    _, _, second = fly(controller, point, 50, x, u)
    assert np.array_equal(first, second)
    fresh = make(point)
    fresh.restore(saved)
    _, _, third = fly(fresh, point, 50, x, u)
    assert np.array_equal(first, third)
    assert fresh.references['h'] == point.altitude + 50.0


def test_restore_rejects_bad_state(point):
    controller = make(point)
    with pytest.raises(ValueError):
        controller.restore(dataclasses.replace(controller.state, integrators=(0.0, math.nan, 0)))
    with pytest.raises(ValueError):
        controller.restore(dataclasses.replace(controller.state, mode='cruise'))


# -- input checks --------------------------------------------------------------------------


def test_bad_inputs_are_rejected(point):
    values = trim_values(point)
    with pytest.raises(ValueError, match='lack'):
        Controller({k: v for k, v in values.items() if k != 'beta_c'}, PAPER_GAINS)
    with pytest.raises(ValueError, match='period'):
        Controller(values, PAPER_GAINS, period=0.0)
    with pytest.raises(ValueError, match='mode'):
        Controller(values, PAPER_GAINS, mode='cruise')
    controller = Controller(values, PAPER_GAINS)
    with pytest.raises(ValueError, match='loop'):
        controller.set_reference('q', 0.0)
    with pytest.raises(ValueError, match='finite'):
        controller.set_reference('h', math.inf)
    bad = np.array(point.x, dtype=float)
    bad[3] = math.nan
    with pytest.raises(ValueError, match='finite'):
        controller.update(bad, np.zeros(7))
    with pytest.raises(ValueError, match='elements'):
        controller.update(point.x[:5], np.zeros(7))
    with pytest.raises(ValueError, match='mode'):
        controller.set_mode('cruise')
