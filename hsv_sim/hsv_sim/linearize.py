"""Linearization about a trim point (docs/model.md; paper Eqs. 22-23).

The Jacobians are computed by the complex step, df/dx_j = Im f(x + i h e_j) / h, which has no
subtractive cancellation and so is exact to round-off; :func:`central_difference_jacobians`
is the independent second method the tests compare it with.

Two linear models are returned:

- 7-state: X = [V, alpha, q, h, theta, beta, beta_dot], U = [delta_e, beta_c] (with engine);
- 5-state: X = [V, alpha, q, h, theta], U = [beta, delta_e], the engine state beta treated as
  an input, in the paper's order Delta U = [Delta Phi, Delta delta_e].

The 5-state A has a structural zero eigenvalue (the level-flight equilibria at constant
dynamic pressure); the 7-state model adds the engine poles -3.5 +/- 3.57j.
"""

import dataclasses
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from hsv_sim.dynamics import BETA, DELTA_E, Model

if TYPE_CHECKING:
    from hsv_sim.trim import TrimPoint

FIVE_STATES = slice(0, 5)
COMPLEX_STEP = 1e-30


@dataclasses.dataclass(frozen=True)
class LinearModel:
    """x' = A x + B u about a trim, for deviations from it. Units SI and radians."""

    A7: np.ndarray
    B7: np.ndarray
    A5: np.ndarray
    B5: np.ndarray

    @property
    def eigenvalues7(self) -> np.ndarray:
        return np.linalg.eigvals(self.A7)

    @property
    def eigenvalues5(self) -> np.ndarray:
        return np.linalg.eigvals(self.A5)


def complex_step_jacobians(
    model: Model, x: ArrayLike, u: ArrayLike, step: float = COMPLEX_STEP
) -> tuple[np.ndarray, np.ndarray]:
    """(df/dx, df/du) of ``model.derivatives`` at (x, u) by the complex step."""
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)

    def column(vector: np.ndarray, index: int, other: np.ndarray, state_first: bool) -> np.ndarray:
        probe = vector.astype(complex)
        probe[index] += 1j * step
        args = (probe, other) if state_first else (other, probe)
        return np.imag(model.derivatives(*args)) / step

    jx = np.column_stack([column(x, j, u, True) for j in range(x.size)])
    ju = np.column_stack([column(u, j, x, False) for j in range(u.size)])
    return jx, ju


def central_difference_jacobians(
    model: Model, x: ArrayLike, u: ArrayLike, relative_step: float = 1e-6
) -> tuple[np.ndarray, np.ndarray]:
    """(df/dx, df/du) by central differences, a second method to check the complex step."""
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)

    def jacobian(vector: np.ndarray, evaluate: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
        columns = []
        for j in range(vector.size):
            step = relative_step * max(1.0, abs(vector[j]))
            plus, minus = vector.copy(), vector.copy()
            plus[j] += step
            minus[j] -= step
            columns.append((evaluate(plus) - evaluate(minus)) / (2.0 * step))
        return np.column_stack(columns)

    jx = jacobian(x, lambda probe: model.derivatives(probe, u))
    ju = jacobian(u, lambda probe: model.derivatives(x, probe))
    return jx, ju


def linear_models(jx: np.ndarray, ju: np.ndarray) -> LinearModel:
    """Assemble the 7- and 5-state models from the full Jacobians of f (docs/model.md)."""
    a7, b7 = np.array(jx, dtype=float), np.array(ju, dtype=float)
    a5 = a7[FIVE_STATES, FIVE_STATES].copy()
    b5 = np.column_stack([a7[FIVE_STATES, BETA], b7[FIVE_STATES, DELTA_E]])
    return LinearModel(A7=a7, B7=b7, A5=a5, B5=b5)


def linearize(trim_point: 'TrimPoint', model: Model | None = None) -> LinearModel:
    """Linear models about ``trim_point`` (of its own model unless ``model`` is given)."""
    model = model or trim_point.model
    return linear_models(*complex_step_jacobians(model, trim_point.x, trim_point.u))


def modal_properties(eigenvalues: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Damping ratio (-) and natural frequency (rad/s) of each eigenvalue."""
    eigenvalues = np.asarray(eigenvalues, dtype=complex)
    natural_frequency = np.abs(eigenvalues)
    with np.errstate(invalid='ignore', divide='ignore'):
        damping = np.where(natural_frequency > 0.0, -eigenvalues.real / natural_frequency, 1.0)
    return damping, natural_frequency
