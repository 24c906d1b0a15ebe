"""The paper's control law (``PAPER_LAW``) written out by hand from docs/control_law.md, against
the controller.

Nothing here reads the law from hsv_controller (no ``evaluate``, no ``law_matrices``, no
``closed_loop``): each loop's command is the docs' equation in plain arithmetic, and the
closed-loop poles of the sampled controller are built row by row from the same equations.
The controller is only driven through its public interface (``restore``, ``set_reference``,
``update``). Gains, deviations, rates, integrators and references all take distinct values, so
that every term of every loop contributes a different amount and a wrong sign, a wrong gain
or a wrong signal in any one term moves the command by more than the tolerance.
"""

import dataclasses

import numpy as np
import pytest
import scipy.linalg
from hsv_controller.controller import ActuatorLimits, Controller, trim_values
from hsv_controller.gains import Gains, paper_gains
from hsv_controller.loops import PAPER_LAW
from hsv_controller.simulation import paper_trim
from hsv_sim.integrate import propagate
from hsv_sim.linearize import linearize
from scipy.optimize import linear_sum_assignment

T = 0.01
# An arbitrary trim (the controller takes any finite trim inside its limits).
TRIM = {
    'V': 4500.0,
    'alpha': 0.05,
    'q': 0.0,
    'h': 33500.0,
    'theta': 0.05,
    'beta': 0.2,
    'delta_e': -0.01,
    'beta_c': 0.2,
}
# The paper's law, pinned: its three loops, three integrators and ten gains are written out.
PAPER_GAINS = paper_gains(PAPER_LAW)
GAINS = Gains(
    PAPER_LAW,
    k_a_alpha=4.1,
    k_a_q=2.3,
    kp_theta=3.7,
    ki_theta=11.0,
    kp_h=0.0013,
    kd_h=0.0047,
    ki_h=0.00021,
    kp_v=0.017,
    kd_v=0.0061,
    ki_v=0.00093,
)
# Far enough that no limit acts: the command is the law itself.
OPEN_LIMITS = ActuatorLimits(delta_e=(-10.0, 10.0), delta_e_rate=1e6, beta_c=(-100.0, 100.0))
# Deviations from trim of [V, alpha, q, h, theta], and the measured rates h', V'.
DEVIATION = {'V': 3.1, 'alpha': 0.0042, 'q': -0.0063, 'h': -17.0, 'theta': 0.0031}
H_DOT, V_DOT = 2.9, -0.37
INTEGRATORS = {'theta': 0.0023, 'h': -41.0, 'V': 7.5}  # rad s, m s, m
REFERENCE = {'theta': 0.011, 'h': 50.0, 'V': 30.0}  # setpoint - trim: rad, m, m/s


def plant_state():
    x = np.array([TRIM[k] + DEVIATION.get(k, 0.0) for k in ('V', 'alpha', 'q', 'h', 'theta')])
    x = np.concatenate([x, [TRIM['beta'] + 0.013, -0.021]])
    x_dot = np.array([V_DOT, 0.0031, -0.0007, H_DOT, -0.0063, -0.021, 0.4])
    return x, x_dot


def hand_law(g, mode, d=DEVIATION, h_dot=H_DOT, v_dot=V_DOT, z=INTEGRATORS, r=REFERENCE):
    """docs/control_law.md, loop by loop: (d_de, d_beta_c, (e_theta, e_h, e_V))."""
    if mode == 'altitude':
        e_h = r['h'] - d['h']
        theta_d = g['kp_h'] * e_h - g['kd_h'] * h_dot + g['ki_h'] * z['h']
        e_v = r['V'] - d['V']
        d_beta_c = g['kp_v'] * e_v - g['kd_v'] * v_dot + g['ki_v'] * z['V']
    else:
        e_h = e_v = 0.0
        theta_d = r['theta']
        d_beta_c = 0.0
    e_theta = theta_d - d['theta']
    d_de = (
        -g['k_a_alpha'] * d['alpha']
        - g['k_a_q'] * d['q']
        + g['kp_theta'] * e_theta
        + g['ki_theta'] * z['theta']
    )
    return d_de, d_beta_c, (e_theta, e_h, e_v)


def hand_terms(g):
    """Every term of the altitude-mode law, by name (the value it adds to its output)."""
    d, z, r = DEVIATION, INTEGRATORS, REFERENCE
    theta_d = g['kp_h'] * (r['h'] - d['h']) - g['kd_h'] * H_DOT + g['ki_h'] * z['h']
    return {
        'k_a_alpha': -g['k_a_alpha'] * d['alpha'],
        'k_a_q': -g['k_a_q'] * d['q'],
        'kp_theta': g['kp_theta'] * (theta_d - d['theta']),
        'ki_theta': g['ki_theta'] * z['theta'],
        'kp_h': g['kp_theta'] * g['kp_h'] * (r['h'] - d['h']),
        'kd_h': -g['kp_theta'] * g['kd_h'] * H_DOT,
        'ki_h': g['kp_theta'] * g['ki_h'] * z['h'],
        'kp_v': g['kp_v'] * (r['V'] - d['V']),
        'kd_v': -g['kd_v'] * V_DOT,
        'ki_v': g['ki_v'] * z['V'],
    }


def controller_at(gains, mode, integrators=INTEGRATORS, references=REFERENCE):
    controller = Controller(TRIM, gains, mode, limits=OPEN_LIMITS, period=T)
    state = controller.state
    controller.restore(
        dataclasses.replace(
            state,
            integrators=tuple(integrators[k] for k in ('theta', 'h', 'V')),
            references=tuple(TRIM[k] + references[k] for k in ('theta', 'h', 'V')),
        )
    )
    return controller


def command_of(gains, mode):
    controller = controller_at(gains, mode)
    x, x_dot = plant_state()
    return controller.update(x, x_dot), controller


def test_every_term_has_its_own_value():
    # The premise of the comparisons below: no two terms are equal (or opposite), and none
    # is negligible, so a term swapped, dropped or flipped changes the sum visibly.
    magnitudes = sorted(abs(v) for v in hand_terms(GAINS).values())
    assert magnitudes[0] > 1e-3
    assert min(np.diff(magnitudes)) > 1e-4


@pytest.mark.parametrize('mode', ['altitude', 'pitch'])
def test_command_is_the_documented_law(mode):
    d_de, d_beta_c, _ = hand_law(GAINS, mode)
    command, _ = command_of(GAINS, mode)
    assert command[0] == pytest.approx(TRIM['delta_e'] + d_de, rel=0, abs=1e-14)
    assert command[1] == pytest.approx(TRIM['beta_c'] + d_beta_c, rel=0, abs=1e-14)


@pytest.mark.parametrize('mode', ['altitude', 'pitch'])
def test_integrators_advance_by_forward_euler_of_the_documented_errors(mode):
    _, _, errors = hand_law(GAINS, mode)
    _, controller = command_of(GAINS, mode)
    before = np.array([INTEGRATORS[k] for k in ('theta', 'h', 'V')])
    assert np.allclose(controller.integrators, before + T * np.array(errors), rtol=1e-14, atol=0)


@pytest.mark.parametrize('name', list(hand_terms(GAINS)))
def test_each_gain_enters_through_its_own_term(name):
    """Doubling one gain adds its term once more to its output, and nothing else."""
    doubled = GAINS.replace(**{name: 2.0 * GAINS[name]})
    base, _ = command_of(GAINS, 'altitude')
    changed, _ = command_of(doubled, 'altitude')
    # kp_theta multiplies the whole pitch error (the outer loop's command included).
    extra = hand_terms(doubled)[name] - hand_terms(GAINS)[name]
    on_throttle = name in ('kp_v', 'kd_v', 'ki_v')
    expected = np.array([0.0, extra]) if on_throttle else np.array([extra, 0.0])
    assert np.allclose(changed - base, expected, rtol=1e-12, atol=1e-15)


def test_pitch_mode_ignores_the_outer_loops():
    x, x_dot = plant_state()
    first = controller_at(GAINS, 'pitch').update(x, x_dot)
    other = {'theta': REFERENCE['theta'], 'h': -900.0, 'V': 120.0}
    x_dot_other = x_dot.copy()
    x_dot_other[[0, 3]] = [5.0, -40.0]
    second = controller_at(GAINS, 'pitch', references=other).update(x, x_dot_other)
    assert np.array_equal(first, second)
    assert second[1] == TRIM['beta_c']


def test_the_hand_law_tells_a_flipped_derivative_sign():
    """The comparison has teeth: the law with +Kd_h h' (or +Kd_V V') is far outside 1e-14."""
    command, _ = command_of(GAINS, 'altitude')
    for name, output in (('kd_h', 0), ('kd_v', 1)):
        flipped = hand_law(GAINS.replace(**{name: -GAINS[name]}), 'altitude')
        assert abs(TRIM[('delta_e', 'beta_c')[output]] + flipped[output] - command[output]) > 1e-3


# -- poles of the sampled closed loop -----------------------------------------------------

INTEGRAL_GAINS = PAPER_GAINS.replace(ki_h=2e-5, ki_v=1e-3)
# Perturbation per coordinate of s = [x (7), z (3), u_prev (2)] for central differences.
SCALES = np.array([1e-4, 1e-7, 1e-7, 1e-4, 1e-7, 1e-7, 1e-7, 1e-4, 1e-4, 1e-4, 1e-7, 1e-7])
V, ALPHA, Q, H, THETA = range(5)
Z_THETA, Z_H, Z_V = 7, 8, 9
U_DE, U_BC = 10, 11


@pytest.fixture(scope='module')
def point():
    return paper_trim()


def unit(index, size=12):
    row = np.zeros(size)
    row[index] = 1.0
    return row


def hand_sampled_loop(A, B, g, mode, period):
    """s_(k+1) = M s_k for s = [x, z, u_(k-1)], from the docs' equations and a ZOH plant.

    The controller at sample k measures the state deviations and the rates
    x'_k = A x_k + B u_(k-1) (the command of the period that led to x_k), computes u_k by the
    law, and advances z by T e_k; the plant holds u_k over one period (exact ZOH).
    """
    n = A.shape[0]
    block = scipy.linalg.expm(np.block([[A, B], [np.zeros((2, n + 2))]]) * period)
    Ad, Bd = block[:n, :n], block[:n, n:]
    h_dot = np.concatenate([A[H], np.zeros(3), B[H]])
    v_dot = np.concatenate([A[V], np.zeros(3), B[V]])
    if mode == 'altitude':
        theta_d = -g['kp_h'] * unit(H) - g['kd_h'] * h_dot + g['ki_h'] * unit(Z_H)
        beta_c = -g['kp_v'] * unit(V) - g['kd_v'] * v_dot + g['ki_v'] * unit(Z_V)
        e_h, e_v = -unit(H), -unit(V)
    else:
        theta_d = beta_c = e_h = e_v = np.zeros(12)
    e_theta = theta_d - unit(THETA)
    delta_e = (
        -g['k_a_alpha'] * unit(ALPHA)
        - g['k_a_q'] * unit(Q)
        + g['kp_theta'] * e_theta
        + g['ki_theta'] * unit(Z_THETA)
    )
    u = np.vstack([delta_e, beta_c])
    M = np.zeros((12, 12))
    M[:n, :n] = Ad
    M[:n] += Bd @ u
    # An integrator whose gain is zero holds (docs: anti-windup), which here is the same as
    # integrating: it feeds nothing back. Keep the rows as the equations state them.
    M[Z_THETA:U_DE] = np.eye(3, 12, Z_THETA) + period * np.vstack([e_theta, e_h, e_v])
    M[U_DE:] = u
    return M


def implemented_sampled_loop(point, gains, mode):
    """The Jacobian of one sample of Controller.update + RK4 on the nonlinear model."""
    controller = Controller(trim_values(point), gains, mode)
    base = controller.state

    def sample(s):
        x, z, u_prev = s[:7], s[7:10], s[10:]
        controller.restore(
            dataclasses.replace(base, integrators=tuple(z), command=tuple(u_prev), measurement=None)
        )
        u = controller.update(x, point.model.derivatives(x, u_prev))
        x_next = propagate(point.model, x, u, controller.period, controller.period)
        return np.concatenate([x_next, controller.integrators, u])

    origin = np.concatenate([point.x, np.zeros(3), point.u])
    columns = []
    for j, scale in enumerate(SCALES):
        step = unit(j) * scale
        columns.append((sample(origin + step) - sample(origin - step)) / (2.0 * scale))
    return np.column_stack(columns)


def matched_distance(a, b):
    cost = np.abs(np.asarray(a)[:, None] - np.asarray(b)[None, :])
    rows, cols = linear_sum_assignment(cost)
    return float(cost[rows, cols].max())


@pytest.mark.parametrize('gains', [PAPER_GAINS, INTEGRAL_GAINS], ids=['paper', 'integral'])
@pytest.mark.parametrize('mode', ['pitch', 'altitude'])
def test_sampled_controller_has_the_poles_of_the_documented_law(point, gains, mode):
    linear = linearize(point)
    hand = np.linalg.eigvals(hand_sampled_loop(linear.A7, linear.B7, gains, mode, T))
    implemented = np.linalg.eigvals(implemented_sampled_loop(point, gains, mode))
    assert matched_distance(implemented, hand) < 1e-6
    # Stable: the sampled loop's eigenvalues lie in the unit disk, bar the held integrators
    # and the structural equilibria at 1.
    assert np.all(np.abs(hand) < 1.0 + 1e-9)


@pytest.mark.parametrize('name', ['kd_h', 'kd_v'])
def test_a_flipped_derivative_sign_moves_the_sampled_poles(point, name):
    linear = linearize(point)
    flipped = INTEGRAL_GAINS.replace(**{name: -INTEGRAL_GAINS[name]})
    hand = np.linalg.eigvals(hand_sampled_loop(linear.A7, linear.B7, flipped, 'altitude', T))
    implemented = np.linalg.eigvals(implemented_sampled_loop(point, INTEGRAL_GAINS, 'altitude'))
    assert matched_distance(implemented, hand) > 1e-4
