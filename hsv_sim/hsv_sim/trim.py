"""Level-flight trim (docs/model.md).

At speed V0 and altitude h0 with gamma = 0, q = 0, theta = alpha, beta_c = beta, beta' = 0,
solve V' = alpha' = q' = 0 for alpha, delta_e and beta. With gamma = 0 the equations separate:

    T cos(alpha) = D,    L + T sin(alpha) = m g (- m V^2 / r with the centrifugal term),
    CM(alpha, delta_e, q = 0) = 0,

so alpha is the root of qbar S (CL + CD tan(alpha)) = m g_eff (one bracketed scalar root),
beta follows from the thrust law and delta_e from the moment. A Newton polish on the full
residual brings |x'| to round-off.
"""

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from hsv_sim.dynamics import BETA_C, DELTA_E, Model
from hsv_sim.roots import brentq

# Range of alpha (rad) over which the aerodynamic polynomials are trusted for a trim.
ALPHA_TRIM_RANGE = (math.radians(-5.0), math.radians(20.0))
# Range of the fuel-air ratio beta (-) the engine can deliver.
BETA_RANGE = (0.0, 2.0)


class TrimError(ValueError):
    """No level trim at the requested flight condition."""


@dataclasses.dataclass(frozen=True)
class TrimPoint:
    """A level-flight equilibrium. x (7 states, SI/rad), u = [delta_e, beta_c]."""

    speed: float  # m/s
    altitude: float  # m
    alpha: float  # rad
    delta_e: float  # rad
    beta: float  # -
    x: np.ndarray
    u: np.ndarray
    model: Model  # the model with alpha_trim set to this trim's alpha

    @property
    def theta(self) -> float:
        return self.alpha

    def residual(self) -> np.ndarray:
        """x' at the trim point; zero to round-off."""
        return self.model.derivatives(self.x, self.u)


def _check_flight_condition(speed: float, altitude: float) -> None:
    for name, value, unit in (('speed', speed, 'm/s'), ('altitude', altitude, 'm')):
        if not isinstance(value, int | float) or not math.isfinite(value):
            raise TrimError(f'{name} must be a finite number, not {value!r}')
        if value <= 0.0:
            raise TrimError(f'{name} must be positive, not {value} {unit}')


def _state(speed: float, altitude: float, alpha: float, beta: float) -> np.ndarray:
    return np.array([speed, alpha, 0.0, altitude, alpha, beta, 0.0])


def _beta_for_thrust(model: Model, thrust_coefficient: float) -> float:
    """Invert the thrust law for beta at alpha = alpha_trim (where the paper's law is linear)."""
    nominal = thrust_coefficient / model.uncertainty.ct
    if model.options.thrust == 'wang-stengel' and nominal >= 0.02576:
        return (nominal - 0.0224) / 0.00336
    return nominal / 0.02576


def trim(speed: float, altitude: float, model: Model | None = None) -> TrimPoint:
    """Level trim at speed (m/s) and altitude (m) of ``model`` (default: the paper's model).

    Returns a :class:`TrimPoint` whose ``model`` has ``alpha_trim`` set; raises
    :class:`TrimError` when no trim exists with alpha in ALPHA_TRIM_RANGE and beta in BETA_RANGE.
    """
    _check_flight_condition(speed, altitude)
    flown = model or Model()
    data = flown.data
    mass = data.mass * flown.uncertainty.mass
    dynamic_pressure = 0.5 * flown.density(altitude) * speed**2
    weight = mass * flown.gravity(altitude)
    if flown.options.centrifugal:
        weight -= mass * speed**2 / (data.earth_radius + altitude)

    def lift_deficit(alpha: float) -> float:
        cl, cd, _ = flown.coefficients(alpha, 0.0, 0.0)
        return dynamic_pressure * data.reference_area * (cl + cd * math.tan(alpha)) - weight

    low, high = ALPHA_TRIM_RANGE
    if lift_deficit(low) * lift_deficit(high) > 0.0:
        raise TrimError(
            f'no level trim at V = {speed:g} m/s, h = {altitude:g} m: lift cannot balance weight '
            f'for alpha in [{math.degrees(low):g}, {math.degrees(high):g}] deg'
        )
    alpha = brentq(lift_deficit, low, high, xtol=1e-15, rtol=4 * np.finfo(float).eps)
    flown = flown.with_alpha_trim(alpha)
    _, cd, cm_without_elevator = flown.coefficients(alpha, alpha, 0.0)
    beta = _beta_for_thrust(flown, cd / math.cos(alpha))
    if not BETA_RANGE[0] <= beta <= BETA_RANGE[1]:
        raise TrimError(
            f'no level trim at V = {speed:g} m/s, h = {altitude:g} m: it needs fuel-air ratio '
            f'beta = {beta:.3g}, outside the engine range {list(BETA_RANGE)}'
        )
    # CM is affine in delta_e: CM(alpha, alpha) + 0.0292 k (delta_e - alpha) = 0.
    delta_e = alpha - cm_without_elevator / (0.0292 * flown.uncertainty.cm_delta_e)

    unknowns = _polish(flown, speed, altitude, np.array([alpha, delta_e, beta]))
    alpha, delta_e, beta = (float(v) for v in unknowns)
    flown = flown.with_alpha_trim(alpha)
    return TrimPoint(
        speed=float(speed),
        altitude=float(altitude),
        alpha=alpha,
        delta_e=delta_e,
        beta=beta,
        x=_state(speed, altitude, alpha, beta),
        u=np.array([delta_e, beta]),
        model=flown,
    )


def _polish(
    model: Model, speed: float, altitude: float, unknowns: np.ndarray, iterations: int = 3
) -> np.ndarray:
    """Newton steps on (V', alpha', q') in (alpha, delta_e, beta), alpha_trim kept = alpha."""

    def residual(values: Sequence[float] | np.ndarray) -> np.ndarray:
        alpha, delta_e, beta = values
        local = model.with_alpha_trim(alpha)
        u = np.zeros(2)
        u[DELTA_E], u[BETA_C] = delta_e, beta
        return local.derivatives(_state(speed, altitude, alpha, beta), u)[:3]

    for _ in range(iterations):
        r = residual(unknowns)
        jacobian = np.empty((3, 3))
        for column in range(3):
            step = 1e-7 * max(1.0, abs(unknowns[column]))
            probe = unknowns.copy()
            probe[column] += step
            jacobian[:, column] = (residual(probe) - r) / step
        unknowns = unknowns - np.linalg.solve(jacobian, r)
    return unknowns
