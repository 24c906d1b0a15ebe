"""The scheduled controller: bumpless gain changes every sample, edge gains outside."""

import dataclasses

import numpy as np
import pytest
from hsv_controller.controller import Controller, trim_values
from hsv_controller.gains import PAPER_GAINS
from hsv_controller.loops import LAW
from hsv_controller.scenarios import scenario
from hsv_controller.schedule import Schedule
from hsv_controller.simulation import paper_trim, simulate

# The paper's gains with integral action in every loop, so that bumpless transfer can keep
# every output continuous (an output whose integrator has a zero gain cannot be).
BASE = PAPER_GAINS.replace(ki_h=2e-4, ki_v=0.02)


def _schedule(scale_at_high_speed=1.3):
    """BASE gains at 4400 m/s, scaled gains at 4700 m/s (two altitudes, same values)."""
    tables = {}
    for name in LAW.gain_names:
        value = BASE[name]
        tables[name] = [value, value, value * scale_at_high_speed, value * scale_at_high_speed]
    return Schedule([4400.0, 4700.0], [33000.0, 34000.0], tables)


def test_a_constant_schedule_flies_exactly_as_its_fixed_gains():
    plan = scenario('altitude-velocity').with_duration(10.0)
    constant = _schedule(scale_at_high_speed=1.0)
    fixed = simulate(plan, BASE)
    scheduled = simulate(plan, BASE, schedule=constant)
    # Interpolating equal values may differ from them in the last bit, nothing more.
    assert np.allclose(fixed.x, scheduled.x, rtol=1e-12, atol=1e-12)
    assert np.allclose(fixed.u, scheduled.u, rtol=1e-12, atol=1e-12)
    # A schedule that does vary moves the run.
    varying = simulate(plan, BASE, schedule=_schedule())
    assert not np.allclose(fixed.u, varying.u, atol=1e-6)


def test_gains_follow_the_measured_speed_without_a_bump():
    point = paper_trim()
    schedule = _schedule()
    controller = Controller(trim_values(point), BASE, 'altitude', schedule=schedule)
    controller.set_reference('h', point.altitude + 50.0)
    controller.set_reference('V', point.speed + 30.0)
    controller.freeze_integrators = True  # so that only the gain change can move the command
    x = np.array(point.x, dtype=float)
    x[1] += 0.01  # off trim: every loop's error is nonzero
    x_dot = np.zeros(7)
    x_dot[3] = 2.0
    first = controller.update(x, x_dot)
    unsaturated = controller.last_update.unsaturated.copy()
    # At 4500 m/s: one third of the way from 4400 to 4700 m/s.
    assert controller.gains == schedule.gains(4500.0, point.altitude)[0]
    assert controller.gains['kp_h'] == pytest.approx(BASE['kp_h'] * 1.1)
    assert controller.gains != BASE
    # Same measurement, another schedule: new gains, and the same unsaturated command.
    controller.schedule = _schedule(scale_at_high_speed=2.0)
    again = controller.update(x, x_dot)
    assert controller.gains['kp_h'] == pytest.approx(BASE['kp_h'] * (1 + 1 / 3))
    assert np.allclose(controller.last_update.unsaturated, unsaturated, rtol=0, atol=1e-12)
    assert again[1] == pytest.approx(first[1], abs=1e-12)  # (the elevator is rate limited)
    # Without the transfer (gains swapped in place) the command would have jumped.
    swapped = Controller(trim_values(point), controller.gains, 'altitude')
    zero = (0.0,) * len(controller.law_definition.loops)
    swapped.restore(dataclasses.replace(controller.state, integrators=zero))
    assert not np.allclose(
        swapped.law(swapped.measurement(x, x_dot)).delta_e, unsaturated[0] - point.u[0], atol=1e-6
    )


def test_outside_the_schedule_the_edge_gains_hold_and_say_so():
    point = paper_trim()
    schedule = _schedule()
    controller = Controller(trim_values(point), BASE, 'altitude', schedule=schedule)
    x = np.array(point.x, dtype=float)
    x[0] = 5200.0
    controller.update(x, np.zeros(7))
    assert controller.gains == schedule.node_gains(1, 0)
    assert controller.last_update.clamped == ('V',)
