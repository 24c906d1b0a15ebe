"""The implemented controller, linearized with the plant, has the poles of closed_loop().

The truth here is the code path the simulation and the ROS node run: Controller.update on
the nonlinear model. Its closed loop [x' = f(x, u(x, z)); z' = integrator rates] is
differentiated numerically (central differences through update) and its eigenvalues are
compared with those of hsv_controller.closed_loop on the complex-step linear model, the
matrices the guardian-map tuner tunes. Agreement to 1e-6 shows the two describe one law.
"""

import dataclasses

import numpy as np
import pytest
from hsv_controller.closed_loop import Plant, closed_loop
from hsv_controller.control_law import law_matrices
from hsv_controller.controller import Controller, trim_values
from hsv_controller.gains import paper_gains
from hsv_controller.loops import PAPER_LAW
from hsv_controller.simulation import paper_trim
from hsv_sim.integrate import propagate
from hsv_sim.linearize import linearize
from scipy.optimize import linear_sum_assignment

# Perturbation scale per coordinate of [x (7); z (3)]: a small fraction of each state's
# typical excursion keeps the central difference in the linear range and above round-off.
SCALES = np.array([1e-4, 1e-7, 1e-7, 1e-4, 1e-7, 1e-7, 1e-7, 1e-4, 1e-4, 1e-4])
# The paper's law, pinned: the controller is linearized with its three integrators.
PAPER_GAINS = paper_gains(PAPER_LAW)
INTEGRAL_GAINS = PAPER_GAINS.replace(ki_h=2e-5, ki_v=1e-3)


@pytest.fixture(scope='module')
def point():
    return paper_trim()


def matched_distance(a, b):
    """Largest |a_i - b_pi(i)| over the best one-to-one matching of two eigenvalue sets."""
    cost = np.abs(np.asarray(a)[:, None] - np.asarray(b)[None, :])
    rows, cols = linear_sum_assignment(cost)
    return float(cost[rows, cols].max())


def update_at(controller, base, point, x, z):
    """Controller.update at plant state x with integrators z (the rest of ``base`` kept)."""
    controller.restore(
        dataclasses.replace(base, integrators=tuple(z), command=tuple(point.u), measurement=None)
    )
    return controller.update(x, point.model.derivatives(x, point.u))


def controller_closed_loop(point, controller):
    """(x, z) -> [f(x, u); z rate] with u and the integrator step from Controller.update."""
    base = controller.state

    def rates(x, z):
        u = update_at(controller, base, point, x, z)
        z_rate = (np.array(controller.integrators) - z) / controller.period
        return np.concatenate([point.model.derivatives(x, u), z_rate])

    return rates


def numerical_jacobian(rates, x0, z0):
    origin = np.concatenate([x0, z0])
    columns = []
    for j, scale in enumerate(SCALES):
        plus, minus = origin.copy(), origin.copy()
        plus[j] += scale
        minus[j] -= scale
        difference = rates(plus[:7], plus[7:]) - rates(minus[:7], minus[7:])
        columns.append(difference / (2.0 * scale))
    return np.column_stack(columns)


@pytest.mark.parametrize('gains', [PAPER_GAINS, INTEGRAL_GAINS], ids=['paper', 'integral'])
@pytest.mark.parametrize('mode', ['pitch', 'altitude'])
def test_linearized_paper_law_has_the_closed_loop_poles(point, gains, mode):
    controller = Controller(trim_values(point), gains, mode)
    jacobian = numerical_jacobian(controller_closed_loop(point, controller), point.x, np.zeros(3))
    integrators = (0,) if mode == 'pitch' else (0, 1, 2)
    keep = list(range(7)) + [7 + i for i in integrators]
    ours = np.linalg.eigvals(jacobian[np.ix_(keep, keep)])
    linear = linearize(point)
    theirs = closed_loop(linear.A7, linear.B7, gains, mode).poles
    assert matched_distance(ours, theirs) < 1e-6
    # In pitch mode the h and V integrators must not move at all.
    if mode == 'pitch':
        assert np.all(jacobian[8:] == 0.0)


def test_a_wrong_paper_law_would_be_detected(point):
    """The comparison has teeth: a 10 % error in one gain moves the poles far beyond 1e-6."""
    controller = Controller(trim_values(point), PAPER_GAINS.replace(kp_theta=3.9245 * 1.1))
    jacobian = numerical_jacobian(controller_closed_loop(point, controller), point.x, np.zeros(3))
    linear = linearize(point)
    theirs = closed_loop(linear.A7, linear.B7, PAPER_GAINS, 'altitude').poles
    assert matched_distance(np.linalg.eigvals(jacobian), theirs) > 1e-3


def test_sampled_paper_law_approaches_the_continuous_poles(point):
    """One 10 ms sample of plant + controller: eigenvalues mu with log(mu)/T near the poles.

    The zero-order hold and the forward-Euler integrators make the sampled loop differ from
    the continuous one by O(T |s|^2); at T = 0.01 s the fastest poles (|s| ~ 5 rad/s) move
    by a few percent, the slow ones (which set the step responses) by far less.
    """
    controller = Controller(trim_values(point), INTEGRAL_GAINS, 'altitude')
    base = controller.state
    period = controller.period

    def sample(x, z):
        u = update_at(controller, base, point, x, z)
        x_next = propagate(point.model, x, u, period, period)
        return np.concatenate([x_next, controller.integrators])

    discrete = np.linalg.eigvals(numerical_jacobian(sample, point.x, np.zeros(3)))
    equivalent = np.log(discrete.astype(complex)) / period
    linear = linearize(point)
    continuous = closed_loop(linear.A7, linear.B7, INTEGRAL_GAINS, 'altitude').poles
    cost = np.abs(equivalent[:, None] - continuous[None, :]) / np.abs(continuous[None, :])
    rows, cols = linear_sum_assignment(cost)
    relative = cost[rows, cols]
    assert relative.max() < 0.05
    slow = np.abs(continuous[cols]) < 1.0
    assert relative[slow].max() < 0.005


def test_law_matrices_are_shared_and_read_only():
    # Computed once per (gains, mode) and handed to every closed loop: a caller writing into
    # them would change every later closed loop of those gains.
    law = law_matrices(PAPER_GAINS, 'altitude')
    assert law_matrices(PAPER_GAINS.replace(), 'altitude') is law
    assert law_matrices(PAPER_GAINS, 'pitch') is not law
    for field in dataclasses.fields(law):
        with pytest.raises(ValueError, match='read-only'):
            getattr(law, field.name)[0, 0] = 1.0


def test_a_plant_closes_every_loop_as_a_fresh_one(point):
    # One Plant serves many gains and modes: no closed loop may leave a trace in it.
    model = linearize(point)
    plant = Plant(model.A7, model.B7, PAPER_LAW)
    first = plant.closed_loop(PAPER_GAINS, 'altitude')
    plant.closed_loop(INTEGRAL_GAINS, 'pitch', integrators=('theta',))
    again = plant.closed_loop(PAPER_GAINS, 'altitude')
    fresh = closed_loop(model.A7, model.B7, PAPER_GAINS, 'altitude')
    for loop in (first, again):
        assert np.array_equal(loop.A, fresh.A) and np.array_equal(loop.B, fresh.B)
        assert np.array_equal(loop.B_rate, fresh.B_rate) and loop.states == fresh.states
    other = dataclasses.replace(PAPER_LAW, augmentation=())
    with pytest.raises(ValueError, match='another law'):
        Plant(model.A7, model.B7, other).closed_loop(PAPER_GAINS, 'altitude')
