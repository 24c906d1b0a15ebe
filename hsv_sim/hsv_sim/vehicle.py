"""Vehicle data and model options of the Wang-Stengel winged cone (docs/model.md).

The source data are imperial (Wang & Stengel 2000); they are converted here exactly, once,
with ft = 0.3048 m and slug = 14.5939029372 kg. Everything downstream is SI and radians.
"""

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

FOOT = 0.3048  # m
SLUG = 14.5939029372  # kg


@dataclasses.dataclass(frozen=True)
class VehicleData:
    """Mass, geometry and planet of the winged cone, SI.

    Source values (imperial): m = 9375 slug, Iyy = 7e6 slug ft^2, S = 3603 ft^2, c = 80 ft,
    Re = 20 903 500 ft, mu = 1.39e16 ft^3/s^2, rho0 = 0.00238 slug/ft^3, scale height 24 000 ft.
    """

    mass: float = 9375.0 * SLUG  # kg
    pitch_inertia: float = 7.0e6 * SLUG * FOOT**2  # kg m^2
    reference_area: float = 3603.0 * FOOT**2  # m^2
    mean_chord: float = 80.0 * FOOT  # m
    earth_radius: float = 20_903_500.0 * FOOT  # m
    gravitational_parameter: float = 1.39e16 * FOOT**3  # m^3/s^2
    sea_level_density: float = 0.00238 * SLUG / FOOT**3  # kg/m^3
    density_scale_height: float = 24_000.0 * FOOT  # m
    engine_damping: float = 0.7  # -
    engine_natural_frequency: float = 5.0  # rad/s

    @property
    def surface_gravity(self) -> float:
        """g = mu / Re^2, m/s^2 (= 9.696 m/s^2)."""
        return self.gravitational_parameter / self.earth_radius**2


GRAVITY_MODELS = ('constant', 'inverse-square')
THRUST_LAWS = ('paper', 'wang-stengel', 'linear')
ATMOSPHERES = ('exponential', 'us1976')


@dataclasses.dataclass(frozen=True)
class ModelOptions:
    """Which physics the model includes. The defaults are the paper's model (docs/model.md).

    gravity: 'constant' (g = mu/Re^2) or 'inverse-square' (g = mu/(Re + h)^2).
    centrifugal: include the V cos(gamma)/r term of the flight-path equation.
    thrust: 'paper' (CT = 0.02576 [1 - 164 (alpha - alpha_trim)^2] beta), 'wang-stengel'
        (CT = 0.02576 beta for beta < 1, else 0.0224 + 0.00336 beta) or 'linear'
        (CT = 0.02576 beta for every beta: the paper's law with alpha_trim the local trim's,
        to first order about every trim; docs/model.md).
    atmosphere: 'exponential' (rho0 exp(-h/H)) or 'us1976' (1976 standard atmosphere).
    """

    gravity: str = 'constant'
    centrifugal: bool = False
    thrust: str = 'paper'
    atmosphere: str = 'exponential'

    def __post_init__(self) -> None:
        for field, allowed in (
            ('gravity', GRAVITY_MODELS),
            ('thrust', THRUST_LAWS),
            ('atmosphere', ATMOSPHERES),
        ):
            value = getattr(self, field)
            if value not in allowed:
                raise ValueError(f'unknown {field} model {value!r}; choose one of {allowed}')
        if not isinstance(self.centrifugal, bool):
            raise ValueError(f'centrifugal must be true or false, not {self.centrifugal!r}')


VARIANTS = {
    'paper': ModelOptions(),
    'wang-stengel': ModelOptions(
        gravity='inverse-square', centrifugal=True, thrust='wang-stengel', atmosphere='us1976'
    ),
}


def model_options(variant: str = 'paper') -> ModelOptions:
    """The named model variant ('paper' or 'wang-stengel'), or ValueError naming the choices."""
    try:
        return VARIANTS[variant]
    except KeyError:
        raise ValueError(
            f'unknown model variant {variant!r}; choose one of {sorted(VARIANTS)}'
        ) from None


def plant_options(variant: str = 'paper', thrust: str = '') -> ModelOptions:
    """The model variant's options with its thrust law replaced by ``thrust`` ('' keeps the
    variant's), or ValueError naming the choices."""
    options = model_options(variant)
    if not thrust:
        return options
    if thrust not in THRUST_LAWS:
        raise ValueError(f'unknown thrust law {thrust!r}; choose one of {list(THRUST_LAWS)}')
    return dataclasses.replace(options, thrust=thrust)


@dataclasses.dataclass(frozen=True)
class Uncertainty:
    """Multipliers on the aerodynamic, propulsive and mass data (1.0 = nominal).

    The paper's robustness case is cl = cd = 0.5 or 1.5 (docs/model.md, docs/scenarios.md).
    cm_alpha scales the static pitching moment in alpha, cm_delta_e the elevator effectiveness,
    cm_q the pitch damping.
    """

    cl: float = 1.0
    cd: float = 1.0
    ct: float = 1.0
    cm_alpha: float = 1.0
    cm_delta_e: float = 1.0
    cm_q: float = 1.0
    mass: float = 1.0
    pitch_inertia: float = 1.0
    density: float = 1.0

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if isinstance(value, np.ndarray):  # a batch of samples (see stacked)
                finite, positive = bool(np.all(np.isfinite(value))), bool(np.all(value > 0.0))
            elif isinstance(value, int | float) and not isinstance(value, bool):
                finite, positive = math.isfinite(value), value > 0.0
            else:
                finite = positive = False
            if not finite:
                raise ValueError(
                    f'uncertainty multiplier {field.name} must be finite, not {value!r}'
                )
            if field.name in ('mass', 'pitch_inertia', 'density') and not positive:
                raise ValueError(f'uncertainty multiplier {field.name} must be > 0, not {value}')

    @classmethod
    def stacked(cls, samples: Sequence['Uncertainty']) -> 'Uncertainty':
        """One Uncertainty whose multipliers are float arrays, one entry per sample.

        ``samples`` is a sequence of Uncertainty; the model evaluated with the result gives
        every sample's equations at once (the batch simulator).
        """
        names = [field.name for field in dataclasses.fields(cls)]
        arrays: dict[str, Any] = {
            n: np.array([float(getattr(s, n)) for s in samples]) for n in names
        }
        return cls(**arrays)

    def sample(self, index: int) -> 'Uncertainty':
        """The scalar Uncertainty of sample ``index`` of a stacked one."""
        return Uncertainty(
            **{
                field.name: float(np.asarray(getattr(self, field.name))[index])
                for field in dataclasses.fields(self)
            }
        )

    def select(self, indices: Sequence[int] | np.ndarray) -> 'Uncertainty':
        """The stacked Uncertainty of the samples ``indices`` of a stacked one."""
        # The fields are declared float; a stacked Uncertainty holds arrays in them.
        arrays: dict[str, Any] = {
            field.name: np.asarray(getattr(self, field.name))[indices]
            for field in dataclasses.fields(self)
        }
        return Uncertainty(**arrays)


# Parameter / command-line name of each multiplier ('cl_scale', ...) -> its Uncertainty field.
UNCERTAINTY_PARAMETERS = {
    f'{field.name}_scale': field.name for field in dataclasses.fields(Uncertainty)
}
