"""Frozen-time closed-loop poles along a trajectory, against the tuner's regions.

At a sample of a flight (V(t), h(t)) the *frozen-time* closed loop is the tuner's closed loops
(:func:`gm_tuner.guarded_domain.condition_loops`: every stage with a region) of the linear
model at the level trim of (V(t), h(t)), with the gains in force at t. Its margin to the
regions (rad/s, > 0: every pole strictly inside) says whether the design's pole placement still
holds there; it is the classical frozen-time reading of a slowly varying flight.
"""

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
from hsv_controller.gains import Gains
from hsv_sim.dynamics import Model

from .guarded_domain import condition_loops
from .presets import Preset


@dataclasses.dataclass(frozen=True)
class FrozenTime:
    """Per sample: t (s), V (m/s), h (m), stage margins {stage: array} (rad/s; NaN: no trim)."""

    t: np.ndarray
    speed: np.ndarray
    altitude: np.ndarray
    margins: dict

    @property
    def worst(self) -> npt.NDArray[np.float64]:
        """Smallest stage margin per sample (rad/s)."""
        return np.min(np.vstack(list(self.margins.values())), axis=0)

    @property
    def inside(self) -> npt.NDArray[np.bool_]:
        return self.worst > 0.0

    def summary(self, period: float) -> dict[str, Any]:
        """Time outside (s, samples x ``period``), first time outside, worst margin per stage."""
        outside = ~self.inside
        first = float(self.t[np.argmax(outside)]) if outside.any() else None
        return {
            'samples': int(self.t.size),
            'time_outside_s': float(outside.sum() * period),
            'fraction_outside': float(outside.mean()) if outside.size else 0.0,
            'first_outside_s': first,
            'worst_margin': {name: float(np.nanmin(m)) for name, m in self.margins.items()},
            'stages_outside': sorted(name for name, m in self.margins.items() if np.any(m <= 0.0)),
        }


def frozen_time(
    t: Sequence[float] | np.ndarray,
    speed: Sequence[float] | np.ndarray,
    altitude: Sequence[float] | np.ndarray,
    gains_at: Callable[[int], Gains],
    preset: Preset | Callable[[int], Preset],
    model: Model | None = None,
) -> FrozenTime:
    """:class:`FrozenTime` at the samples (t, V, h); ``gains_at(k)`` gives the gains at sample
    k, ``preset`` the regions they are held to: one preset, or ``preset(k)`` the preset at
    sample k (a schedule's gains against the regions its cell achieved,
    :func:`gm_tuner.scheduling.achieved_preset`). ``model``: the plant (default the paper's)."""
    model = model or Model()
    margins: dict[str, np.ndarray] = {}
    for k, (v, h) in enumerate(zip(speed, altitude, strict=True)):
        at = preset(k) if callable(preset) else preset
        loops = condition_loops(float(v), float(h), at, model)
        gains = gains_at(k)
        for name, stage, region in loops.loops if loops else ():
            margins.setdefault(name, np.full(len(t), np.nan))[k] = region.margin(stage.poles(gains))
    return FrozenTime(
        np.asarray(t, float), np.asarray(speed, float), np.asarray(altitude, float), margins
    )
