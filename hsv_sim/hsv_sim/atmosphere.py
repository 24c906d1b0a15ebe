"""Air density as a function of geometric altitude (docs/model.md).

Both models accept a real or complex altitude (complex-step linearization); the layer of the
1976 standard atmosphere is chosen from the real part. The exponential model also takes an
array of altitudes (the batch simulator).
"""

import cmath
import math

import numpy as np

# A real altitude, a complex one (complex-step derivatives) or an array of altitudes.
Value = float | complex | np.ndarray

# 1976 U.S. Standard Atmosphere, geopotential layers up to 84.852 km (base height m,
# lapse rate K/m). Constants from NOAA-S/T 76-1562.
_G0 = 9.80665  # m/s^2
_AIR_GAS_CONSTANT = 287.05287  # J/(kg K)
_HEAT_CAPACITY_RATIO = 1.4  # of air
_EFFECTIVE_EARTH_RADIUS = 6_356_766.0  # m, for geometric -> geopotential
_LAYERS = (
    (0.0, -0.0065),
    (11_000.0, 0.0),
    (20_000.0, 0.0010),
    (32_000.0, 0.0028),
    (47_000.0, 0.0),
    (51_000.0, -0.0028),
    (71_000.0, -0.0020),
)
_TOP = 84_852.0  # m geopotential


def _layer_bases() -> tuple[tuple[float, float, float, float], ...]:
    """Base temperature and pressure of each layer, integrated up from sea level."""
    temperature, pressure = 288.15, 101_325.0
    bases = []
    for index, (height, lapse) in enumerate(_LAYERS):
        bases.append((height, lapse, temperature, pressure))
        top = _LAYERS[index + 1][0] if index + 1 < len(_LAYERS) else _TOP
        thickness = top - height
        if lapse == 0.0:
            pressure *= math.exp(-_G0 * thickness / (_AIR_GAS_CONSTANT * temperature))
        else:
            new_temperature = temperature + lapse * thickness
            pressure *= (new_temperature / temperature) ** (-_G0 / (_AIR_GAS_CONSTANT * lapse))
            temperature = new_temperature
    return tuple(bases)


_BASES = _layer_bases()


def _exp(value: Value) -> Value:
    if type(value) is float:  # the simulators' hot path
        return math.exp(value)
    if isinstance(value, complex):
        return cmath.exp(value)
    return np.exp(value) if isinstance(value, np.ndarray) else math.exp(value)


def exponential_density(altitude: Value, sea_level_density: float, scale_height: float) -> Value:
    """rho = rho0 exp(-h / H), kg/m^3, altitude h in m."""
    return sea_level_density * _exp(-altitude / scale_height)


def us1976_density(altitude: Value) -> Value:
    """Density of the 1976 U.S. Standard Atmosphere, kg/m^3, geometric altitude in m.

    Valid from 0 to 86 km geometric; outside, the nearest layer is extrapolated.
    """
    temperature, pressure = _us1976_state(altitude)
    return pressure / (_AIR_GAS_CONSTANT * temperature)


def us1976_speed_of_sound(altitude: float) -> float:
    """Speed of sound of the 1976 U.S. Standard Atmosphere, m/s: a = sqrt(gamma R T(h)),
    gamma = 1.4, at geometric altitude h in m (the air-data convention for a Mach number)."""
    temperature, _ = _us1976_state(float(altitude))
    return math.sqrt(_HEAT_CAPACITY_RATIO * _AIR_GAS_CONSTANT * temperature)


def _us1976_state(altitude):
    """(temperature K, pressure Pa) of the 1976 standard atmosphere at geometric altitude m."""
    geopotential = _EFFECTIVE_EARTH_RADIUS * altitude / (_EFFECTIVE_EARTH_RADIUS + altitude)
    real_height = geopotential.real if isinstance(geopotential, complex) else geopotential
    base = _BASES[0]
    for candidate in _BASES:
        if real_height >= candidate[0]:
            base = candidate
    height, lapse, temperature, pressure = base
    delta = geopotential - height
    layer_temperature: Value
    layer_pressure: Value
    if lapse == 0.0:
        layer_temperature = temperature
        layer_pressure = pressure * _exp(-_G0 * delta / (_AIR_GAS_CONSTANT * temperature))
    else:
        layer_temperature = temperature + lapse * delta
        layer_pressure = pressure * (layer_temperature / temperature) ** (
            -_G0 / (_AIR_GAS_CONSTANT * lapse)
        )
    return layer_temperature, layer_pressure
