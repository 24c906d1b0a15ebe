"""PNG figure of a guardian map along one gain, with its exact zeros and interval marked.

The curve is drawn on a grid for display only; the zeros, the guarded interval and the
feasible intervals marked on it come from the exact computation (:mod:`gm_tuner.intervals`).
Top panel: the map nu(A0 + r A1) on a signed logarithmic scale; bottom panel: the worst
pole's margin to the region boundary (rad/s, > 0 inside).
"""

import math
import pathlib

import matplotlib

matplotlib.use('Agg')
from collections.abc import Sequence

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import numpy.typing as npt

from .guardian import guardian_map  # noqa: E402
from .intervals import feasible_intervals, guarded_interval, map_zeros  # noqa: E402
from .region import Region  # noqa: E402

GRID_POINTS = 801


def plot_range(interval: Sequence[float], r0: float) -> tuple[float, float]:
    """A gain window showing the interval (or, for an infinite end, the nearby zeros)."""
    lo, hi = interval
    finite = [v for v in (lo, hi) if math.isfinite(v)]
    width = (hi - lo) if len(finite) == 2 else max([abs(v - r0) for v in finite] + [1.0])
    left = (lo if math.isfinite(lo) else r0 - width) - 0.5 * width
    right = (hi if math.isfinite(hi) else r0 + width) + 0.5 * width
    return left, right


def signed_log(values: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """sign(v) log10(1 + |v| / v_ref), v_ref the median |v|: shows zeros and sign changes."""
    values = np.asarray(values, dtype=float)
    reference = np.median(np.abs(values[values != 0])) if np.any(values) else 1.0
    return np.sign(values) * np.log10(1.0 + np.abs(values) / reference)


def plot_map_along_gain(
    A0: npt.NDArray[np.float64],
    A1: npt.NDArray[np.float64],
    r0: float,
    region: 'Region',
    path: str | pathlib.Path,
    gain_name: str = 'r',
    title: str | None = None,
) -> tuple[float, float]:
    """Write a PNG of nu_Omega(A0 + r A1) against r with the guarded interval around r0.

    Parameters
    ----------
    A0, A1 : (n, n) arrays, the affine family A(r) = A0 + r A1.
    r0 : float, the current gain (its eigenvalues must lie inside ``region``).
    region : Region.
    path : str or Path of the PNG to write.
    gain_name : label of the gain axis (units as the gain).
    Returns the guarded interval (r-, r+).
    """
    interval = guarded_interval(A0, A1, r0, region)
    zeros = map_zeros(A0, A1, region)
    left, right = plot_range(interval, r0)
    gains = np.linspace(left, right, GRID_POINTS)
    values = np.array([guardian_map(A0 + r * A1, region) for r in gains])
    margins = np.array([region.margin(np.linalg.eigvals(A0 + r * A1)) for r in gains])

    figure, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    top.plot(gains, signed_log(values), color='tab:blue', lw=1.2)
    top.axhline(0.0, color='black', lw=0.6)
    top.set_ylabel('sign(nu) log10(1 + |nu| / median)')
    bottom.plot(gains, margins, color='tab:green', lw=1.2)
    bottom.axhline(0.0, color='black', lw=0.6)
    bottom.set_ylabel('worst pole margin, rad/s')
    bottom.set_xlabel(gain_name)
    for axis in (top, bottom):
        for lo, hi in feasible_intervals(A0, A1, region):
            axis.axvspan(max(lo, left), min(hi, right), color='tab:green', alpha=0.08)
        axis.axvspan(max(interval[0], left), min(interval[1], right), color='tab:orange', alpha=0.2)
        for zero in zeros.gains:
            if left <= zero <= right:
                axis.axvline(zero, color='tab:red', lw=0.8, ls=':')
        axis.axvline(r0, color='black', lw=1.0, ls='--')
        axis.set_xlim(left, right)
    lo, hi = interval
    top.set_title(
        title or f'{gain_name}: guarded interval ({lo:.6g}, {hi:.6g}) in {region.describe()}'
    )
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return interval
