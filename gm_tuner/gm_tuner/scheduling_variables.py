"""Scheduling variables: the coordinates a gain schedule's table is laid out on.

A schedule interpolates its nodes' gains bilinearly in two variables of the flight condition.
Three pairs are compared (docs/scheduling.md, ``benchmarks/bench_schedule_variables.py``):

- ``V-h``: speed V (m/s) and altitude h (m), the envelope's own axes;
- ``V-qbar``: speed and dynamic pressure qbar = rho(h) V^2 / 2 (Pa), rho the model's density;
- ``Mach-qbar``: Mach number M = V / a(h), a the speed of sound of the 1976 standard
  atmosphere (the air-data convention: the plant's aerodynamics do not depend on M), and qbar.

Each pair maps (V, h) to (x, y) (:meth:`Variables.forward`) and back
(:meth:`Variables.inverse`: h from qbar by Brent's method on the monotonic rho(h) V^2 / 2 or
rho(h) (M a(h))^2 / 2, both decreasing in h on 0-86 km).
"""

import dataclasses
import math
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, cast

from hsv_sim.atmosphere import us1976_speed_of_sound
from hsv_sim.dynamics import Model
from scipy.optimize import brentq

if TYPE_CHECKING:
    from .scheduling import Design, Designer

ALTITUDE_BRACKET = (0.0, 86_000.0)  # m: where the standard atmosphere is defined
ALTITUDE_XTOL = 1e-6  # m, to which an altitude is solved from a dynamic pressure


@dataclasses.dataclass(frozen=True)
class Variables:
    """A pair of scheduling variables: names, units, and (V, h) <-> (x, y)."""

    name: str
    labels: tuple  # (x label, y label), with units
    forward: Callable  # (V m/s, h m) -> (x, y)
    inverse: Callable  # (x, y) -> (V m/s, h m)


def dynamic_pressure(speed: float, altitude: float, model: Model | None = None) -> float:
    """qbar = rho(h) V^2 / 2, Pa (V m/s, h m; rho the model's density, kg/m^3)."""
    density = cast(float, (model or Model()).density(altitude))  # a float for a float altitude
    return 0.5 * density * speed**2


def mach(speed: float, altitude: float) -> float:
    """M = V / a(h) (V m/s, h m; a of the 1976 standard atmosphere)."""
    return speed / us1976_speed_of_sound(altitude)


def _altitude_of(qbar, speed_at):
    """h (m) where rho(h) speed_at(h)^2 / 2 = qbar (Pa), speed_at(h) m/s."""

    def excess(altitude):
        return dynamic_pressure(speed_at(altitude), altitude) - qbar

    low, high = ALTITUDE_BRACKET
    if not excess(low) > 0.0 > excess(high):
        raise ValueError(f'no altitude in 0-86 km has the dynamic pressure {qbar:g} Pa')
    return brentq(excess, low, high, xtol=ALTITUDE_XTOL)


def _speed_dynamic_pressure(model):
    def forward(speed, altitude):
        return float(speed), float(dynamic_pressure(speed, altitude, model))

    def inverse(speed, qbar):
        return float(speed), float(_altitude_of(qbar, lambda _: speed))

    return Variables('V-qbar', ('V (m/s)', 'qbar (Pa)'), forward, inverse)


def _mach_dynamic_pressure(model):
    def forward(speed, altitude):
        return float(mach(speed, altitude)), float(dynamic_pressure(speed, altitude, model))

    def inverse(number, qbar):
        altitude = _altitude_of(qbar, lambda h: number * us1976_speed_of_sound(h))
        return float(number * us1976_speed_of_sound(altitude)), float(altitude)

    return Variables('Mach-qbar', ('Mach', 'qbar (Pa)'), forward, inverse)


def _speed_altitude(_model):
    def identity(speed, altitude):
        return float(speed), float(altitude)

    return Variables('V-h', ('V (m/s)', 'h (m)'), identity, identity)


PAIRS = {
    'V-h': _speed_altitude,
    'V-qbar': _speed_dynamic_pressure,
    'Mach-qbar': _mach_dynamic_pressure,
}


def variables(name: str, model: Model | None = None) -> Variables:
    """The :class:`Variables` called ``name`` (a key of :data:`PAIRS`) for ``model``."""
    try:
        return PAIRS[name](model or Model())
    except KeyError:
        raise ValueError(
            f'unknown scheduling variables {name!r}; choose from {list(PAIRS)}'
        ) from None


class VariableDesigner:
    """A :class:`gm_tuner.scheduling.Designer` addressed in scheduling variables (x, y): the
    node (x, y) is designed at the flight condition ``pair.inverse(x, y)``."""

    def __init__(self, designer: 'Designer', pair: Variables) -> None:
        self.designer, self.pair = designer, pair

    def _condition(self, x, y):
        try:
            return self.pair.inverse(x, y)
        except ValueError:
            return (math.nan, math.nan)  # no flight condition: the design fails (no trim)

    def map_designs(self, keys: Iterable[tuple[float, float]]) -> None:
        self.designer.map_designs([self._condition(x, y) for x, y in keys])

    def __call__(self, x: float, y: float) -> 'Design':
        return self.designer(*self._condition(x, y))
