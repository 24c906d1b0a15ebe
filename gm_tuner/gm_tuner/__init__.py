"""gm_tuner: guardian-map robust gain tuning (Liu, Liu, Sun 2014; docs/tuning.md).

Pure numerics, no ROS import (the service node lives in :mod:`gm_tuner.ros.tuner_node`).
The public API of the numerics is re-exported here:

- :func:`bialternate` - the bialternate product A (.) B;
- :class:`Region`, :func:`parse_region` - Omega(alpha, xi, omega), any part optional;
- :func:`guardian_map` - nu_Omega(A);
- :func:`map_zeros`, :func:`guarded_interval`, :func:`feasible_intervals` - exact zero sets
  of the map along A0 + r A1 and the gain intervals they bound.

The loop structures (:mod:`gm_tuner.stages`), the Fig. 4 iteration
(:mod:`gm_tuner.iteration`), the presets (:mod:`gm_tuner.presets`), the cascade
(:mod:`gm_tuner.cascade`) and the plot (:mod:`gm_tuner.plot`) are imported from their
modules.
"""

import importlib
from typing import Any

from .bialternate import bialternate
from .guardian import guardian_map
from .region import Region, parse_region

# The interval functions are imported on first use (PEP 562): importing any module of the
# package, the service node above all, runs this file, and gm_tuner.intervals imports
# scipy.linalg (about 0.4 s of CPU), which a node starting up does not need.
_LAZY = ('feasible_intervals', 'guarded_interval', 'map_zeros')

__all__ = [
    'Region',
    'bialternate',
    'feasible_intervals',
    'guarded_interval',
    'guardian_map',
    'map_zeros',
    'parse_region',
]


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
    return getattr(importlib.import_module(f'{__name__}.intervals'), name)
