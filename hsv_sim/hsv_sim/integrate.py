"""Time integration of x' = f(x, u) with the input held between samples (zero-order hold).

The simulator uses the classical fourth-order Runge-Kutta method with a fixed step,
DEFAULT_STEP = 0.01 s (one 100 Hz control period): the fastest modes of the closed loop
(engine |s| = 5 rad/s, augmented short period |s| ~ 3.6 rad/s) give |s| h <= 0.05, where the
local error of RK4, O((|s| h)^5), is below 1e-6 of the state per step. :func:`reference_solution`
is the hook to scipy's ``solve_ivp`` for reference runs with tight tolerances.
"""

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from hsv_sim.dynamics import Model

# A state or an input: a sequence of floats, or an array (of one sample, or (n, N) for N).
Vector = Sequence[float] | np.ndarray

DEFAULT_STEP = 0.01  # s


def _rk4(model: Model, x: Sequence[Any], u: Sequence[Any], step: float) -> list[Any]:
    """One RK4 step on the 7 state entries (floats, or arrays of samples); a list.

    Written out over the entries, with no intermediate lists: on plain floats this is the
    plant's hot path, and the stages cost about as much as the model. The arithmetic (and
    its order) is that of x + (h/2) k1, x + (h/2) k2, x + h k3, x + (h/6)(k1 + 2 k2 + 2 k3 + k4)
    entry by entry, the same on floats and arrays.
    """
    rates = model.rates
    half = 0.5 * step
    x0, x1, x2, x3, x4, x5, x6 = x
    a0, a1, a2, a3, a4, a5, a6 = rates(x, u)
    b0, b1, b2, b3, b4, b5, b6 = rates(
        (
            x0 + half * a0,
            x1 + half * a1,
            x2 + half * a2,
            x3 + half * a3,
            x4 + half * a4,
            x5 + half * a5,
            x6 + half * a6,
        ),
        u,
    )
    c0, c1, c2, c3, c4, c5, c6 = rates(
        (
            x0 + half * b0,
            x1 + half * b1,
            x2 + half * b2,
            x3 + half * b3,
            x4 + half * b4,
            x5 + half * b5,
            x6 + half * b6,
        ),
        u,
    )
    d0, d1, d2, d3, d4, d5, d6 = rates(
        (
            x0 + step * c0,
            x1 + step * c1,
            x2 + step * c2,
            x3 + step * c3,
            x4 + step * c4,
            x5 + step * c5,
            x6 + step * c6,
        ),
        u,
    )
    sixth = step / 6.0
    return [
        x0 + sixth * (a0 + 2.0 * b0 + 2.0 * c0 + d0),
        x1 + sixth * (a1 + 2.0 * b1 + 2.0 * c1 + d1),
        x2 + sixth * (a2 + 2.0 * b2 + 2.0 * c2 + d2),
        x3 + sixth * (a3 + 2.0 * b3 + 2.0 * c3 + d3),
        x4 + sixth * (a4 + 2.0 * b4 + 2.0 * c4 + d4),
        x5 + sixth * (a5 + 2.0 * b5 + 2.0 * c5 + d5),
        x6 + sixth * (a6 + 2.0 * b6 + 2.0 * c6 + d6),
    ]


def rk4_step(model: Model, x: Vector, u: Vector, step: float) -> np.ndarray:
    """One classical RK4 step of length ``step`` (s) with ``u`` held; returns the new state."""
    return np.array(_rk4(model, [float(v) for v in x], [float(v) for v in u], step))


def substeps(duration: float, step: float) -> tuple[int, float]:
    """(count, substep): ``duration`` (s) split into equal RK4 steps of at most ``step`` (s)."""
    if duration < 0.0 or not math.isfinite(duration):
        raise ValueError(f'duration must be finite and >= 0, not {duration}')
    if step <= 0.0 or not math.isfinite(step):
        raise ValueError(f'integration step must be finite and > 0, not {step}')
    count = max(1, math.ceil(duration / step - 1e-9))
    return count, duration / count


def rk4_floats(
    model: Model, x: Sequence[float], u: Sequence[float], count: int, substep: float
) -> Sequence[float]:
    """``count`` RK4 steps of ``substep`` (s), u held, for one vehicle on plain floats.

    x and u are lists of floats, and so is the result: the scalar core that
    :class:`hsv_sim.plant.Plant` steps, the same operations as :func:`propagate` without an
    array built per step (on a 7-vector the arrays cost more than the model). A plant with
    a fixed period splits it once (:func:`substeps`).
    """
    for _ in range(count):
        x = _rk4(model, x, u, substep)
    return x


def propagate(
    model: Model, x: Vector, u: Vector, duration: float, step: float = DEFAULT_STEP
) -> np.ndarray:
    """Integrate over ``duration`` (s) with ``u`` held, in equal RK4 steps of at most ``step``.

    x (7,) and u (2,).
    """
    count, substep = substeps(duration, step)
    state = np.asarray(x, dtype=float)
    for _ in range(count):
        state = rk4_step(model, state, u, substep)
    return state


def reference_solution(
    model: Model,
    x: ArrayLike,
    u: ArrayLike,
    duration: float,
    method: str = 'DOP853',
    rtol: float = 1e-10,
    atol: float = 1e-10,
) -> np.ndarray:
    """State after ``duration`` (s) with ``u`` held, by ``scipy.integrate.solve_ivp``."""
    # Imported here: scipy.integrate costs a process about 0.7 s of CPU to import, and only
    # reference runs need it (not the plant, which imports this module for RK4).
    from scipy import integrate

    u = np.asarray(u, dtype=float)
    solution = integrate.solve_ivp(
        lambda _t, state: model.derivatives(state, u),
        (0.0, duration),
        np.asarray(x, dtype=float),
        method=method,
        rtol=rtol,
        atol=atol,
    )
    if not solution.success:
        raise RuntimeError(f'solve_ivp failed: {solution.message}')
    return solution.y[:, -1]
