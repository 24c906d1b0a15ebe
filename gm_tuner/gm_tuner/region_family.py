"""Families of regions between a stage's target and a floor (docs/scheduling.md).

Where the cascade cannot meet a stage's target region Omega(alpha_t, xi_t, omega) at a
flight condition, the schedule designs that condition in the tightest member of the family

    Omega(alpha, xi, omega),  alpha_t <= alpha <= alpha_f,  xi_f <= xi <= xi_t

(the disk is kept) that the tuner meets. The member is found by continuation on (alpha, xi)
with the tuner itself: when the iteration settles with a pole outside the target
(:class:`gm_tuner.iteration.InfeasibleRegionError` carries those poles), the next member is
the tightest one that holds the settled poles with a relative margin ``BACKOFF``
(:meth:`RegionFamily.member`), and the stage is tuned again in it (exact guardian maps, as
always). The iteration settles where the binding pole (the pitch loop's slow mode at low and at
high dynamic pressure) is hardly moved by the stage's gains, but a region that binds it moves
it a little further: the design then bisects (:func:`between`) between that member and the
tightest one not met, and keeps the tightest one met (gm_tuner.scheduling.design_point).

The floor ``FLOORS`` is the loosest region any design may be made in: a decay rate of
0.002 rad/s (a time constant of 500 s, longer than any maneuver flown: a mode slower than that
is drift, not control) and, for the pitch loop, damping 0.05 (an oscillation that loses a
factor e in amplitude every 3.2 periods); the outer loops keep at least damping 0.2.
A condition whose settled poles lie beyond the floor has no design, and the reason names the
pole and the floor.
"""

import dataclasses
import math
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from .region import Region

BACKOFF = 0.05  # relative margin of the member around the settled poles
FLOORS = {
    'pitch': Region(alpha=-0.002, xi=0.05),
    'outer': Region(alpha=-0.002, xi=0.2),
}


class BeyondFloorError(ValueError):
    """The settled poles need a region looser than the family's floor."""


@dataclasses.dataclass(frozen=True)
class RegionFamily:
    """Regions from ``target`` (tightest) to ``floor`` (loosest) in alpha and xi.

    Attributes
    ----------
    target : Region
        The preset's region of the stage (alpha, xi and omega as tuned at the nominal point).
    floor : Region
        The loosest alpha (rad/s) and xi; parts the target lacks are not loosened.
    """

    target: Region
    floor: Region

    def member(self, poles: np.ndarray) -> Region:
        """The tightest member holding ``poles`` (rad/s) with the margin BACKOFF.

        alpha = max(alpha_t, (1 - BACKOFF) max Re(p)), xi = min(xi_t, (1 - BACKOFF) min
        zeta(p)). Raises BeyondFloorError (with the numbers) when that is looser than the
        floor, or when the poles leave the target's disk (not part of the family).
        """
        poles = np.asarray(poles, dtype=complex)
        target, floor = self.target, self.floor
        worst = float(poles.real.max())
        alpha, xi = target.alpha, target.xi
        if alpha is not None and worst >= alpha:
            alpha = (1.0 - BACKOFF) * worst if worst < 0.0 else math.inf
            if floor.alpha is not None and alpha > floor.alpha:
                raise BeyondFloorError(
                    f'a pole at Re s = {worst:.4g} rad/s needs a region looser than the '
                    f'floor Re s < {floor.alpha:g} ({worst - floor.alpha:.2g} rad/s beyond it)'
                )
        if xi is not None:
            damping = float((-poles.real / np.abs(poles)).min())
            # mutants: equivalent LtE -> Lt (differs only at a damping exactly equal to xi)
            if damping <= xi:
                xi = (1.0 - BACKOFF) * damping
                if floor.xi is not None and xi < floor.xi:
                    raise BeyondFloorError(
                        f'a pole of damping {damping:.4g} needs a region looser than the '
                        f'floor zeta > {floor.xi:g} ({floor.xi - damping:.2g} below it)'
                    )
        if target.omega is not None and np.abs(poles).max() >= target.omega:
            raise BeyondFloorError(
                f'a pole of |s| = {np.abs(poles).max():.4g} rad/s lies beyond the disk '
                f'|s| < {target.omega:g}, which the family keeps'
            )
        return Region(alpha=alpha, xi=xi, omega=target.omega)

    def describe(self) -> str:
        return f'from {self.target.describe()} to the floor {self.floor.describe()}'


def family_for(stage: str, target: Region | None) -> RegionFamily | None:
    """The family of ``stage`` around its target region (None: the stage is not loosened)."""
    floor = FLOORS.get(stage)
    if floor is None or target is None:
        return None
    return RegionFamily(target, floor)


def between(tight: Region, loose: Region) -> Region:
    """The member halfway from ``loose`` to ``tight`` in alpha and xi (the disk of ``loose``)."""

    def middle(name):
        a, b = getattr(tight, name), getattr(loose, name)
        return None if a is None or b is None else 0.5 * (a + b)

    return Region(alpha=middle('alpha'), xi=middle('xi'), omega=loose.omega)


Combine = Callable[[list[float]], Any]  # the value of a part from the regions' values


def _combined(regions: Iterable[Region], alpha: Combine, xi: Combine, omega: Combine) -> Region:
    """The region whose parts are ``alpha``, ``xi`` and ``omega`` (functions of a list of
    values) of the regions' parts; a part absent from one is absent."""
    regions = list(regions)

    def pick(name, choose):
        values = [getattr(region, name) for region in regions]
        return None if any(v is None for v in values) else float(choose(values))

    return Region(alpha=pick('alpha', alpha), xi=pick('xi', xi), omega=pick('omega', omega))


def loosest(regions: Iterable[Region]) -> Region:
    """The smallest region of the family's form holding every one of ``regions`` (a cell's
    regions: largest alpha and omega, smallest xi; a part absent from one is absent)."""
    return _combined(regions, max, min, max)


def halfway(regions: Iterable[Region]) -> Region:
    """The member halfway between ``regions`` (the two ends of an edge a mesh node bisects):
    the mean of their alpha and of their xi, the largest omega; a part absent from one is
    absent. Where the ends were designed in different members, the node is designed in the
    member between them rather than in the looser one (docs/scheduling.md)."""
    return _combined(regions, np.mean, np.mean, max)
