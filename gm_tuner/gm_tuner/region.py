"""Target regions of the complex plane for the closed-loop poles (docs/tuning.md).

A region is the intersection of parts, each behind one small interface
(:class:`RegionPart`): membership, margin, guardian-map factors, and the relaxed part that
the iteration of Fig. 4 aims at while the poles are still outside. The paper's region is
Omega(alpha, xi, omega) = {Re(s) < alpha} n {damping > xi} n {|s| < omega}, each part
optional (absent = unbounded); further parts join through ``Region(extra=(part, ...))``
(docs/extending.md). Eigenvalues are in rad/s. The damping part is the open sector around
the negative real axis of half angle arccos(xi): a pole s = sigma + j w_d lies inside when
-sigma > xi |s|.
"""

import dataclasses
import functools
import math
from typing import Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt
from numpy.typing import ArrayLike

from hsv_sim import ranges

from .guardian import MapFactor, damping_cone_factors, disk_factors, half_plane_factors


@runtime_checkable
class RegionPart(Protocol):
    """One part of a region: an open set of the complex plane with its guardian map.

    name: the part's key in reports and crossings; value: its parameter (reported).
    """

    name: str
    value: float

    def inside(self, eigenvalues: np.ndarray) -> np.ndarray:
        """Which eigenvalues lie strictly inside (bool array, same shape)."""
        ...

    def margin(self, eigenvalues: np.ndarray) -> np.ndarray:
        """Signed distance of the worst eigenvalue over the last axis (> 0 inside); changes
        sign exactly when an eigenvalue crosses the boundary."""
        ...

    def factors(self) -> list[MapFactor]:
        """The determinant factors of its guardian map (gm_tuner.guardian.MapFactor)."""
        ...

    def relaxed(self, poles: np.ndarray, margin: float) -> 'RegionPart | None':
        """The part the iteration aims at for ``poles`` (Omega_U, Eqs. 8-11): itself when they
        satisfy it, else one just beyond the worst pole by ``margin``; None drops it."""
        ...

    def describe(self) -> str: ...


@dataclasses.dataclass(frozen=True)
class HalfPlane:
    """Re(s) < value (rad/s)."""

    value: float
    name: str = 'alpha'

    def inside(self, eigenvalues: ArrayLike) -> npt.NDArray[np.bool_]:
        return np.asarray(eigenvalues).real < self.value

    def margin(self, eigenvalues: ArrayLike) -> npt.NDArray[np.float64]:
        return self.value - np.asarray(eigenvalues).real.max(axis=-1, initial=-np.inf)

    def factors(self) -> list[MapFactor]:
        return half_plane_factors(self.value)

    def relaxed(self, poles: npt.NDArray[np.complex128], margin: float) -> 'HalfPlane':
        worst = float(np.asarray(poles).real.max())
        return self if worst < self.value else HalfPlane(worst + margin)

    def describe(self) -> str:
        return f'Re(s) < {self.value:g}'


@dataclasses.dataclass(frozen=True)
class DampingCone:
    """Damping ratio > value: -Re(s) > value |s|."""

    value: float
    name: str = 'xi'

    def inside(self, eigenvalues: npt.NDArray[np.complex128]) -> npt.NDArray[np.bool_]:
        eigenvalues = np.asarray(eigenvalues)
        return -eigenvalues.real > self.value * np.abs(eigenvalues)

    def margin(self, eigenvalues: npt.NDArray[np.complex128]) -> npt.NDArray[np.float64]:
        eigenvalues = np.asarray(eigenvalues)
        cone = -eigenvalues.real - self.value * np.abs(eigenvalues)
        return cone.min(axis=-1, initial=np.inf)

    def factors(self) -> list[MapFactor]:
        return damping_cone_factors(self.value)

    def relaxed(self, poles: npt.NDArray[np.complex128], margin: float) -> 'DampingCone':
        raise NotImplementedError('the damping cone is relaxed by iteration.iterative_region')

    def describe(self) -> str:
        return f'zeta > {self.value:g}'


@dataclasses.dataclass(frozen=True)
class Disk:
    """|s| < value (rad/s)."""

    value: float
    name: str = 'omega'

    def inside(self, eigenvalues: ArrayLike) -> npt.NDArray[np.bool_]:
        return np.abs(np.asarray(eigenvalues)) < self.value

    def margin(self, eigenvalues: ArrayLike) -> npt.NDArray[np.float64]:
        return self.value - np.abs(np.asarray(eigenvalues)).max(axis=-1, initial=0.0)

    def factors(self) -> list[MapFactor]:
        return disk_factors(self.value)

    def relaxed(self, poles: npt.NDArray[np.complex128], margin: float) -> 'Disk':
        radius = float(np.abs(np.asarray(poles)).max(initial=0.0))
        return self if radius < self.value else Disk(radius + margin)

    def describe(self) -> str:
        return f'|s| < {self.value:g}'


def _check_finite(name, value):
    if isinstance(value, bool):
        raise ValueError(f'region {name} must be a number, got {value!r}')
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'region {name} must be a number, got {value!r}') from None
    if not math.isfinite(value):
        raise ValueError(f'region {name} must be finite, got {value}')
    return value


@dataclasses.dataclass(frozen=True)
class Region:
    """Omega(alpha, xi, omega): half plane, damping cone and disk, any of them absent.

    Attributes
    ----------
    alpha : float or None
        Half plane Re(s) < alpha, rad/s (negative = a stability margin).
    xi : float or None
        Minimum damping ratio, in (0, 1]; xi = cos(half angle of the cone).
    omega : float or None
        Disk radius |s| < omega, rad/s, > 0.

    extra : tuple of RegionPart
        Further parts (the region is the intersection of all), for example one defined in
        the test suite; their names must differ from the others'.

    Raises ValueError on construction if a value is not a finite number, xi is outside
    (0, 1] or omega <= 0.
    """

    alpha: float | None = None
    xi: float | None = None
    omega: float | None = None
    extra: tuple = ()

    def __post_init__(self) -> None:
        if self.alpha is not None:
            alpha = ranges.check(
                'region_abscissa', _check_finite('alpha', self.alpha), 'region alpha'
            )
            object.__setattr__(self, 'alpha', alpha)
        if self.xi is not None:
            xi = _check_finite('xi', self.xi)
            if not 0.0 < xi <= 1.0:
                raise ValueError(f'region xi (damping ratio) must lie in (0, 1], got {xi}')
            object.__setattr__(self, 'xi', xi)
        if self.omega is not None:
            omega = _check_finite('omega', self.omega)
            omega = ranges.check('region_radius', omega, 'region omega (disk radius)')
            object.__setattr__(self, 'omega', omega)
        object.__setattr__(self, 'extra', tuple(self.extra))
        for part in self.extra:
            if not isinstance(part, RegionPart):
                raise ValueError(f'region part {part!r} lacks the RegionPart interface')
        names = [part.name for part in self.components]
        if len(set(names)) != len(names):
            raise ValueError(f'region parts must have distinct names, not {names}')

    @functools.cached_property
    def components(self) -> tuple[RegionPart, ...]:
        """The parts present (RegionPart objects): alpha, xi, omega, then the extra ones
        (built once: a region is immutable)."""
        built = [
            kind(getattr(self, name))
            for name, kind in (('alpha', HalfPlane), ('xi', DampingCone), ('omega', Disk))
            if getattr(self, name) is not None
        ]
        return (*built, *self.extra)

    @property
    def parts(self) -> tuple[str, ...]:
        """Names of the parts that are present, in the order alpha, xi, omega, extra."""
        return tuple(part.name for part in self.components)

    def factors(self) -> list[MapFactor]:
        """The determinant factors of the region's guardian map, part by part."""
        return [factor for part in self.components for factor in part.factors()]

    def part_membership(self, eigenvalues: np.ndarray) -> dict[str, np.ndarray]:
        """Per part, which eigenvalues lie strictly inside it: dict part -> bool array (..., n)."""
        eigenvalues = np.asarray(eigenvalues, dtype=complex)
        return {part.name: part.inside(eigenvalues) for part in self.components}

    def part_margins(self, eigenvalues: np.ndarray) -> dict[str, np.ndarray]:
        """Signed distance of the worst eigenvalue to each part's boundary (> 0 inside).

        Returns a dict part name -> value: ``alpha - max Re(l)``, ``min(-Re(l) - xi |l|)``
        and ``omega - max |l|`` (rad/s). Each one changes sign exactly when an eigenvalue
        crosses that part's boundary. ``eigenvalues`` may be a stack (..., n): the values
        are then arrays over the leading dimensions (one per matrix).
        """
        eigenvalues = np.asarray(eigenvalues, dtype=complex)
        return {part.name: part.margin(eigenvalues) for part in self.components}

    def margin(self, eigenvalues: np.ndarray) -> float | np.ndarray:
        """Smallest part margin (+inf for the whole plane): > 0 iff all poles inside.

        A float for one set of eigenvalues, an array for a stack (..., n).
        """
        eigenvalues = np.asarray(eigenvalues, dtype=complex)
        margins = [part.margin(eigenvalues) for part in self.components]
        if not margins:
            shape = np.shape(eigenvalues)[:-1]
            return np.full(shape, np.inf) if shape else math.inf
        value: float | np.ndarray
        if len(margins) == 1:
            value = margins[0]
        elif eigenvalues.ndim == 1 and all(getattr(m, 'ndim', 0) == 0 for m in margins):
            # One set of eigenvalues: a minimum of floats (NaN if any is, as numpy's).
            values = [float(m) for m in margins]
            return math.nan if any(v != v for v in values) else min(values)
        else:
            value = np.minimum.reduce(np.broadcast_arrays(*margins))
        return float(value) if np.ndim(value) == 0 else value

    def contains(self, eigenvalues: np.ndarray) -> bool | np.ndarray:
        """True if every eigenvalue lies strictly inside the region (array for a stack)."""
        inside = np.asarray(self.margin(eigenvalues)) > 0.0
        return bool(inside) if inside.ndim == 0 else inside

    def describe(self) -> str:
        """Short human-readable form, e.g. ``Re(s) < -1, zeta > 0.35, |s| < 10``."""
        words = [part.describe() for part in self.components]
        return ', '.join(words) if words else 'whole plane'

    def as_dict(self) -> dict[str, float]:
        """Plain dict for JSON/YAML reports (absent parts omitted)."""
        return {part.name: part.value for part in self.components}

    @classmethod
    def from_mapping(cls, mapping: dict, where: str = 'region') -> 'Region':
        """Build from a mapping with keys among alpha, xi, omega (YAML/JSON input).

        Unknown keys are a ValueError naming ``where`` so that a typo is not ignored.
        """
        if not isinstance(mapping, dict):
            kind = type(mapping).__name__
            raise ValueError(f'{where}: expected a mapping of alpha/xi/omega, not a {kind}')
        unknown = sorted(set(mapping) - {'alpha', 'xi', 'omega'})
        if unknown:
            raise ValueError(f'{where}: unknown key(s) {unknown}; use alpha, xi, omega')
        try:
            return cls(**{k: v for k, v in mapping.items() if v is not None})
        except ValueError as exc:
            raise ValueError(f'{where}: {exc}') from None


def parse_region(text: str, where: str = 'region') -> Region:
    """Region from text such as ``'alpha=-0.02, xi=0.1, omega=5'`` (any non-empty subset).

    Separators ``,`` or ``;``. Raises ValueError naming ``where`` for an empty text, an
    unknown key, a repeated key or a value that is not a valid number.
    """
    items = [item.strip() for item in str(text).replace(';', ',').split(',') if item.strip()]
    if not items:
        raise ValueError(f'{where}: empty region; give alpha=..., xi=..., omega=...')
    parts = {}
    for item in items:
        key, separator, value = (piece.strip() for piece in item.partition('='))
        if not separator or key not in ('alpha', 'xi', 'omega'):
            raise ValueError(f'{where}: cannot read {item!r}; use alpha=..., xi=..., omega=...')
        if key in parts:
            raise ValueError(f'{where}: {key} given twice')
        parts[key] = value
    return Region.from_mapping(parts, where=where)
