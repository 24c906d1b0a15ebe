"""The flight envelope inside which the simulation is trusted.

Outside it the aerodynamic polynomials (fitted for small alpha near Mach 15) mean nothing, so
a simulation that leaves it stops and says why instead of publishing garbage.
"""

import dataclasses
import functools
import math
from collections.abc import Sequence

import numpy as np

from hsv_sim.dynamics import STATE_NAMES


@dataclasses.dataclass(frozen=True)
class Envelope:
    """Bounds on the state, SI and radians (state order of :mod:`hsv_sim.dynamics`)."""

    speed: tuple = (1000.0, 8000.0)  # m/s
    alpha: tuple = (math.radians(-10.0), math.radians(20.0))  # rad
    pitch_rate: tuple = (-1.0, 1.0)  # rad/s
    altitude: tuple = (5_000.0, 80_000.0)  # m
    theta: tuple = (math.radians(-60.0), math.radians(60.0))  # rad
    beta: tuple = (-0.5, 3.0)  # -
    beta_dot: tuple = (-50.0, 50.0)  # 1/s

    def bounds(self) -> tuple[tuple, ...]:
        return (
            self.speed,
            self.alpha,
            self.pitch_rate,
            self.altitude,
            self.theta,
            self.beta,
            self.beta_dot,
        )

    @functools.cached_property
    def _limits(self) -> tuple[float, ...]:
        """The bounds flattened, (low_V, high_V, low_alpha, ...), read by every check."""
        return tuple(bound for pair in self.bounds() for bound in pair)

    def violation(self, x: Sequence[float] | np.ndarray) -> str | None:
        """None if x (7 entries) is finite and inside the envelope, else a one-line reason."""
        # Every step of every run asks: one chain of comparisons (NaN fails them all) settles
        # the usual answer, the passes below say why otherwise.
        v, alpha, q, h, theta, beta, beta_dot = x
        lv, hv, la, ha, lq, hq, lh, hh, lt, ht, lb, hb, ld, hd = self._limits
        if (
            lv <= v <= hv
            and la <= alpha <= ha
            and lq <= q <= hq
            and lh <= h <= hh
            and lt <= theta <= ht
            and lb <= beta <= hb
            and ld <= beta_dot <= hd
        ):
            return None
        for name, value in zip(STATE_NAMES, x, strict=True):
            if not math.isfinite(value):
                return f'state {name} is not finite ({value})'
        for name, value, (low, high) in zip(STATE_NAMES, x, self.bounds(), strict=True):
            if not low <= value <= high:
                if name in ('alpha', 'theta'):
                    return (
                        f'{name} = {math.degrees(value):.3f} deg left the envelope '
                        f'[{math.degrees(low):g}, {math.degrees(high):g}] deg'
                    )
                return f'{name} = {value:.6g} left the envelope [{low:g}, {high:g}]'
        return None
