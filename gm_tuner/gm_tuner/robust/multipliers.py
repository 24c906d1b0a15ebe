"""The model's uncertainty multipliers and the closed-loop matrix as a function of them.

The nine multipliers of :class:`hsv_sim.vehicle.Uncertainty` are named on the command line
and in reports with a ``_scale`` suffix (``cl_scale`` multiplies CL, ...; 1 = nominal).

Two linearizations of the closed loop (altitude mode, 7-state plant with the engine, the
continuous-time law of :mod:`hsv_controller.closed_loop`) are offered:

- ``nominal-trim``: the Jacobians of the perturbed model at the *nominal* trim state and
  command (what the controller is designed about; the perturbed vehicle is not in
  equilibrium there). Every multiplier enters f linearly (CL, CD, CT, the three CM terms,
  density) or through its reciprocal (mass, pitch inertia), and so does every Jacobian
  entry, and the law closes the loop without an algebraic loop in the 7-state model, so
  A(t) = A0 + t A1 exactly, with t = k or t = 1 / k (:data:`RECIPROCAL`);
- ``retrimmed``: the Jacobians of the perturbed model at its *own* level trim at the same
  V and h (the equilibrium the integral law returns to). Smooth in k, not polynomial.

The law's integrators are those that act in the altitude mode
(:func:`hsv_controller.closed_loop.acting_integrators`: the theta integrator always, the h and
V integrators with Ki_h, Ki_V): an integrator with zero gain is an uncontrollable pole at 0
that no multiplier moves, and is left out as in the tuner's outer stage.
"""

import dataclasses
import functools
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt
from hsv_controller.closed_loop import acting_integrators, closed_loop
from hsv_controller.gains import Gains
from hsv_sim.dynamics import Model
from hsv_sim.linearize import complex_step_jacobians, linear_models
from hsv_sim.trim import TrimPoint, trim
from hsv_sim.vehicle import UNCERTAINTY_PARAMETERS, Uncertainty

from hsv_sim import paper_values, ranges

# CLI / report name -> Uncertainty field.
MULTIPLIERS = UNCERTAINTY_PARAMETERS
MULTIPLIER_NAMES = tuple(MULTIPLIERS)
# Multipliers that enter the equations through 1 / k (divisors).
RECIPROCAL = ('mass_scale', 'pitch_inertia_scale')
LINEARIZATIONS = ('nominal-trim', 'retrimmed')
# Relative mismatch above which A(t) is declared not affine in t (a modelling change that
# breaks the exact method must fail loudly, not give a wrong interval).
AFFINE_TOL = 1e-9


class MultiplierError(ValueError):
    """An unknown multiplier name or a bad range or value."""


def check_multiplier(name: str) -> str:
    """``name`` if it is one of MULTIPLIER_NAMES, else MultiplierError naming the choices."""
    if name not in MULTIPLIERS:
        raise MultiplierError(
            f'unknown multiplier {name!r}; choose one of {", ".join(MULTIPLIER_NAMES)}'
        )
    return name


def check_range(name: str, low: float, high: float) -> tuple[float, float]:
    """(low, high) as floats: finite, 0 < low < 1 < high.

    Every multiplier is physical only for k > 0 (k <= 0 would reverse a lift curve, a
    moment derivative or a mass), so every certificate is over k > 0.
    """
    check_multiplier(name)
    try:
        low, high = float(low), float(high)
    except (TypeError, ValueError):
        raise MultiplierError(f'{name} range must be two numbers, not {low!r} {high!r}') from None
    if not (math.isfinite(low) and math.isfinite(high)):
        raise MultiplierError(f'{name} range must be finite, not [{low}, {high}]')
    if not low < high:
        raise MultiplierError(f'{name} range [{low:g}, {high:g}] is empty or inverted')
    if not low < 1.0 < high:
        raise MultiplierError(
            f'{name} range [{low:g}, {high:g}] must contain the nominal value 1 inside it'
        )
    if low <= 0.0:
        raise MultiplierError(f'{name} must stay > 0; the range starts at {low:g}')
    allowed = ranges.RANGES['multiplier_search']
    if not (allowed.contains(low) and allowed.contains(high)):
        raise MultiplierError(
            f'{name} range [{low:g}, {high:g}] must lie within {allowed.describe()} ({allowed.why})'
        )
    return low, high


def uncertainty(values: Mapping[str, float], base: Uncertainty | None = None) -> Uncertainty:
    """Uncertainty with the multipliers in ``values`` ({name: k}) set, others from ``base``."""
    base = base or Uncertainty()
    changes = {MULTIPLIERS[check_multiplier(name)]: float(k) for name, k in values.items()}
    try:
        return dataclasses.replace(base, **changes)
    except ValueError as exc:
        raise MultiplierError(str(exc)) from None


ANALYSED_MODE = 'altitude'  # the full cascade: every loop of the paper acts


def loop_integrators(gains: Gains) -> tuple[str, ...]:
    """The integrators of the analysed mode's loops that act (see the module doc)."""
    return acting_integrators(gains, ANALYSED_MODE)


@dataclasses.dataclass(frozen=True)
class FlightCondition:
    """Trim speed (m/s) and altitude (m); the paper's by default."""

    speed: float = paper_values.FLIGHT_CONDITION['speed']
    altitude: float = paper_values.FLIGHT_CONDITION['altitude']


@functools.lru_cache(maxsize=8)
def nominal_trim(condition: Any, model: Model) -> TrimPoint:
    """The level trim of the nominal ``model`` at ``condition`` (cached: it is reused)."""
    return trim(condition.speed, condition.altitude, model)


class ClosedLoopFamily:
    """A(values): the closed-loop matrix for fixed gains as a function of the multipliers.

    Parameters
    ----------
    gains : hsv_controller.gains.Gains
    linearization : 'nominal-trim' or 'retrimmed' (module doc)
    condition : FlightCondition
    model : hsv_sim.dynamics.Model, nominal (its uncertainty is the base the values change)
    """

    def __init__(
        self,
        gains: Gains,
        linearization: str = 'nominal-trim',
        condition: FlightCondition | None = None,
        model: Model | None = None,
    ) -> None:
        if linearization not in LINEARIZATIONS:
            raise MultiplierError(
                f'unknown linearization {linearization!r}; choose one of {list(LINEARIZATIONS)}'
            )
        self.gains = gains
        self.linearization = linearization
        self.condition = condition or FlightCondition()
        self.model = model or Model()
        self.trim_point = nominal_trim(self.condition, self.model)
        self.integrators = loop_integrators(gains)

    def describe(self) -> str:
        where = (
            'at the nominal trim state and command'
            if self.linearization == 'nominal-trim'
            else "at the perturbed vehicle's own level trim (same V, h)"
        )
        return (
            f'continuous-time closed loop, altitude mode, 7-state plant with the engine, '
            f'integrators {", ".join(self.integrators)}; Jacobians of the perturbed model {where}'
        )

    def linear_plant(
        self, values: Mapping[str, float]
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """(A7, B7) of the plant with multipliers ``values`` ({name: k})."""
        perturbed = uncertainty(values, self.model.uncertainty)
        if self.linearization == 'nominal-trim':
            model = self.trim_point.model.with_uncertainty(perturbed)
            x, u = self.trim_point.x, self.trim_point.u
        else:
            point = trim(
                self.condition.speed,
                self.condition.altitude,
                self.model.with_uncertainty(perturbed),
            )
            model, x, u = point.model, point.x, point.u
        linear = linear_models(*complex_step_jacobians(model, x, u))
        return linear.A7, linear.B7

    def matrix(self, values: Mapping[str, float]) -> npt.NDArray[np.float64]:
        """Closed-loop state matrix at multipliers ``values`` (rad/s entries; SI)."""
        A, B = self.linear_plant(values)
        return closed_loop(A, B, self.gains, ANALYSED_MODE, integrators=self.integrators).A

    def eigenvalues(self, values: Mapping[str, float]) -> np.ndarray:
        return np.linalg.eigvals(self.matrix(values))

    def affine(self, name: str) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """(A0, A1) with matrix({name: k}) = A0 + t A1, t = k (1 / k for RECIPROCAL).

        Only for the nominal-trim linearization; checked at a third point (t = 1/2).
        Raises MultiplierError if the family is not affine to AFFINE_TOL.
        """
        check_multiplier(name)
        if self.linearization != 'nominal-trim':
            raise MultiplierError('only the nominal-trim linearization is affine')
        at = {t: self.matrix({name: to_multiplier(name, t)}) for t in (1.0, 2.0, 0.5)}
        A1 = at[2.0] - at[1.0]
        A0 = at[1.0] - A1
        mismatch = np.linalg.norm(at[0.5] - (A0 + 0.5 * A1))
        scale = np.linalg.norm(A0) + np.linalg.norm(A1)
        if mismatch > AFFINE_TOL * scale:
            raise MultiplierError(
                f'the closed loop is not affine in {name} (relative mismatch '
                f'{mismatch / scale:.2g}); use the retrimmed method'
            )
        return A0, A1


def to_multiplier(name: str, t: float) -> float:
    """The multiplier k for the affine variable t (k = t, or k = 1 / t for RECIPROCAL)."""
    return 1.0 / t if name in RECIPROCAL else t


def to_variable(name: str, k: float) -> float:
    """The affine variable t for the multiplier k (inverse of :func:`to_multiplier`)."""
    return 1.0 / k if name in RECIPROCAL else k
