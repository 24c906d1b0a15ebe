"""Nonlinear longitudinal dynamics of the winged cone, x' = f(x, u) (docs/model.md).

State x = [V, alpha, q, h, theta, beta, beta_dot] (m/s, rad, rad/s, m, rad, -, 1/s);
input u = [delta_e, beta_c] (rad, -); gamma = theta - alpha.

    V'     = (T cos(alpha) - D) / m - g sin(gamma)
    alpha' = q - [(L + T sin(alpha)) / (m V) - g cos(gamma) / V (+ V cos(gamma) / r)]
    q'     = M / Iyy
    h'     = V sin(gamma)
    theta' = q
    beta'' = -2 zeta wn beta' - wn^2 beta + wn^2 beta_c

The term in parentheses is the centrifugal term of the full Wang-Stengel model, off by default.
The functions accept complex states so that the linearization can use the complex step, and
states whose entries are arrays of N samples (with multipliers that are arrays of N values,
:meth:`hsv_sim.vehicle.Uncertainty.stacked`): the batch simulator's compiled plant is this
same code, traced on symbols that take that path (:mod:`hsv_sim.compiled`).
"""

import cmath
import dataclasses
import functools
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from hsv_sim import atmosphere
from hsv_sim.atmosphere import Value
from hsv_sim.vehicle import ModelOptions, Uncertainty, VehicleData

STATE_NAMES = ('V', 'alpha', 'q', 'h', 'theta', 'beta', 'beta_dot')
INPUT_NAMES = ('delta_e', 'beta_c')
V, ALPHA, Q, H, THETA, BETA, BETA_DOT = range(7)
DELTA_E, BETA_C = range(2)


@dataclasses.dataclass(frozen=True)
class Model:
    """The vehicle, the physics options, the uncertainty and the trim alpha used by CT.

    alpha_trim (rad) enters the paper's thrust law CT = 0.02576 [1 - 164 (alpha - alpha_trim)^2]
    beta; :func:`hsv_sim.trim.trim` returns a model with it set to the trimmed alpha.
    """

    data: VehicleData = VehicleData()
    options: ModelOptions = ModelOptions()
    uncertainty: Uncertainty = Uncertainty()
    alpha_trim: float = 0.0

    def with_alpha_trim(self, alpha_trim: float) -> 'Model':
        return dataclasses.replace(self, alpha_trim=float(alpha_trim))

    def with_uncertainty(self, uncertainty: Uncertainty) -> 'Model':
        return dataclasses.replace(self, uncertainty=uncertainty)

    def density(self, altitude: Value) -> Value:
        """Air density, kg/m^3, at geometric altitude h (m)."""
        if self.options.atmosphere == 'us1976':
            rho = atmosphere.us1976_density(altitude)
        else:
            rho = atmosphere.exponential_density(
                altitude, self.data.sea_level_density, self.data.density_scale_height
            )
        return rho * self.uncertainty.density

    def gravity(self, altitude: Value) -> Value:
        """g, m/s^2: mu / Re^2 (constant) or mu / (Re + h)^2 (inverse square)."""
        if self.options.gravity == 'inverse-square':
            return self.data.gravitational_parameter / (self.data.earth_radius + altitude) ** 2
        return self.data.surface_gravity

    def thrust_coefficient(self, alpha: Value, beta: Value) -> Value:
        """CT (-) as a function of alpha (rad) and the fuel-air ratio beta (-)."""
        ct: Value
        if self.options.thrust == 'wang-stengel':
            if isinstance(beta, np.ndarray):
                ct = np.where(beta < 1.0, 0.02576 * beta, 0.0224 + 0.00336 * beta)
            else:
                real_beta = beta.real if isinstance(beta, complex) else beta
                ct = 0.02576 * beta if real_beta < 1.0 else 0.0224 + 0.00336 * beta
        elif self.options.thrust == 'linear':
            ct = 0.02576 * beta
        else:
            ct = 0.02576 * (1.0 - 164.0 * (alpha - self.alpha_trim) ** 2) * beta
        return ct * self.uncertainty.ct

    def coefficients(
        self, alpha: Value, delta_e: Value, q_over_speed: Value
    ) -> tuple[Any, Any, Any]:
        """CL, CD and CM (-) at alpha, delta_e (rad) and q c / (2V) (-) (docs/model.md)."""
        # Each of the inputs' kind, as in :meth:`rates` (typed Any so that floats give floats).
        k = self.uncertainty
        alpha_squared = alpha**2
        cl = 0.6203 * alpha * k.cl
        cd = (0.6450 * alpha_squared + 0.0043378 * alpha + 0.003772) * k.cd
        cm = (
            (-0.035 * alpha_squared + 0.036617 * alpha + 5.3261e-6) * k.cm_alpha
            + 0.0292 * (delta_e - alpha) * k.cm_delta_e
            + q_over_speed * (-6.796 * alpha_squared + 0.3015 * alpha - 0.2289) * k.cm_q
        )
        return cl, cd, cm

    @functools.cached_property
    def _constants(self) -> tuple[Any, ...]:
        """The products of data and multipliers that every evaluation of f uses, made once.

        (mass, pitch inertia, chord, reference area, g or None when it varies with h,
        -2 zeta wn, wn^2): the same values, so the same bits, as computed in :meth:`rates`.
        """
        data, k = self.data, self.uncertainty
        wn = data.engine_natural_frequency
        constant_gravity = None if self.options.gravity == 'inverse-square' else self.gravity(0.0)
        return (
            data.mass * k.mass,
            data.pitch_inertia * k.pitch_inertia,
            data.mean_chord,
            data.reference_area,
            constant_gravity,
            -2.0 * data.engine_damping * wn,
            wn**2,
        )

    def rates(
        self, x: Sequence[Value] | np.ndarray, u: Sequence[Value] | np.ndarray
    ) -> tuple[Any, ...]:
        """The seven state derivatives as a tuple of scalars (real or complex)."""
        # Each entry is of the inputs' kind (float, complex, array of samples or trace symbol):
        # typed Any so that float inputs give floats to the caller.
        # The state order of STATE_NAMES (V, ALPHA, Q, H, THETA, BETA, BETA_DOT).
        speed, alpha, pitch_rate, altitude, theta, beta, beta_dot = x
        delta_e, beta_c = u[0], u[1]
        # A batch holds arrays of samples (the first entry tells); otherwise a sum is complex
        # if any term is (numpy's complex128 is a complex): cheap tests on the hot path.
        trigonometry: tuple[Callable[[Any], Any], Callable[[Any], Any]]
        if isinstance(speed, np.ndarray):
            trigonometry = np.sin, np.cos
        elif isinstance(sum(x) + sum(u), complex):
            trigonometry = cmath.sin, cmath.cos
        else:
            trigonometry = math.sin, math.cos
        sin, cos = trigonometry
        mass, inertia, chord, area, g, engine_damping, wn_squared = self._constants

        gamma = theta - alpha
        dynamic_pressure = 0.5 * self.density(altitude) * speed**2
        cl, cd, cm = self.coefficients(alpha, delta_e, chord * pitch_rate / (2.0 * speed))
        ct = self.thrust_coefficient(alpha, beta)
        force_scale = dynamic_pressure * area
        lift, drag, thrust = force_scale * cl, force_scale * cd, force_scale * ct
        moment = force_scale * chord * cm
        if g is None:
            g = self.gravity(altitude)

        flight_path_rate = (lift + thrust * sin(alpha)) / (mass * speed) - g * cos(gamma) / speed
        if self.options.centrifugal:
            flight_path_rate += speed * cos(gamma) / (self.data.earth_radius + altitude)
        return (
            (thrust * cos(alpha) - drag) / mass - g * sin(gamma),
            pitch_rate - flight_path_rate,
            moment / inertia,
            speed * sin(gamma),
            pitch_rate,
            beta_dot,
            engine_damping * beta_dot - wn_squared * beta + wn_squared * beta_c,
        )

    def derivatives(
        self, x: Sequence[Value] | np.ndarray, u: Sequence[Value] | np.ndarray
    ) -> np.ndarray:
        """x' = f(x, u) as an array (docs/model.md)."""
        rates = self.rates(x, u)
        dtype = complex if isinstance(sum(rates), complex) else float
        return np.array(rates, dtype=dtype)
