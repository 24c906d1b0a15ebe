"""PNG figures of the robustness analysis (matplotlib, Agg): intervals, domains, Monte Carlo."""

import math
import pathlib

import matplotlib
import numpy as np

matplotlib.use('Agg')
from collections.abc import Sequence
from typing import Any

import matplotlib.pyplot as plt  # noqa: E402  (after choosing the backend)
from gm_tuner.robust.domain import (
    Domain,
    membership_grid,  # noqa: E402
)
from gm_tuner.robust.engine import MonteCarloResult
from gm_tuner.robust.multipliers import ClosedLoopFamily
from matplotlib.figure import Figure

LINEARIZATION_STYLE = {
    'nominal-trim': ('tab:blue', 'nominal trim (exact)'),
    'retrimmed': (
        'tab:orange',
        're-trimmed (Chebyshev)',
    ),
}


def _save(fig: Figure, path: str | pathlib.Path, title: str) -> None:
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_intervals(rows: Sequence[Any], path: str | pathlib.Path, title: str) -> None:
    """Horizontal bars: each multiplier's guarded interval (log axis), nominal 1 marked."""
    names = list(dict.fromkeys(row['multiplier'] for row in rows))
    fig, ax = plt.subplots(figsize=(8, 0.5 * len(names) + 1.5))
    offsets = {'nominal-trim': -0.15, 'retrimmed': 0.15}
    labelled = set()
    for row in rows:
        y = names.index(row['multiplier']) + offsets[row['linearization']]
        low, high = row['interval']
        low = max(low, 1e-2)
        high = min(high, 1e3) if math.isfinite(high) else 1e3
        color, label = LINEARIZATION_STYLE[row['linearization']]
        ax.plot(
            [low, high],
            [y, y],
            color=color,
            linewidth=5,
            solid_capstyle='butt',
            label=None if label in labelled else label,
        )
        labelled.add(label)
    ax.axvline(1.0, color='k', linewidth=0.8)
    ax.axvspan(0.5, 1.5, color='0.9', zorder=0, label='+-50 %')
    ax.set_xscale('log')
    ax.set_yticks(range(len(names)), names)
    ax.set_xlabel('multiplier k (1 = nominal); bars clipped to [0.01, 1000]')
    ax.grid(True, axis='x', linewidth=0.3)
    ax.legend(fontsize='small', loc='lower right')
    _save(fig, path, title)


PLOT_EXTENT = ((0.05, 5.0), (0.05, 5.0))


def plot_domain(
    family: ClosedLoopFamily,
    domains: Domain | list[Domain] | tuple[Domain, ...],
    path: str | pathlib.Path,
    title: str,
) -> None:
    """The zero curves in the plane of two multipliers, one panel per domain (region), the
    region shaded (green inside) and the box drawn. ``domains``: a Domain or a list."""
    domains = domains if isinstance(domains, list | tuple) else [domains]
    fig, axes = plt.subplots(1, len(domains), figsize=(6 * len(domains), 5.6), squeeze=False)
    for ax, domain in zip(axes[0], domains, strict=True):
        names = domain.multipliers
        k1, k2, inside = membership_grid(family, names, domain.region, PLOT_EXTENT)
        ax.contourf(
            k1, k2, inside.astype(float), levels=[-0.5, 0.5, 1.5], colors=['#f4c7c3', '#d9ead3']
        )
        if domain.curves.size:
            ax.plot(domain.curves[:, 0], domain.curves[:, 1], 'k.', markersize=2, label='map zeros')
        (a, b), (c, d) = domain.box
        ax.plot([a, b, b, a, a], [c, c, d, d, c], 'b-', linewidth=1.5, label='box')
        ax.plot([1.0], [1.0], 'k+', markersize=10, label='nominal')
        ax.set_xlabel(names[0])
        ax.set_ylabel(names[1])
        ax.set_xlim(*PLOT_EXTENT[0])
        ax.set_ylim(*PLOT_EXTENT[1])
        verdict = 'certified inside' if domain.box_certified else 'NOT inside'
        ax.set_title(
            f'{domain.region.describe()}\nbox {verdict} (green: poles inside)', fontsize='small'
        )
        ax.legend(fontsize='small', loc='upper right')
    _save(fig, path, title)


FAILING_LABELS = 40  # failing samples labelled with their index in the Monte Carlo figure


def plot_montecarlo(result: MonteCarloResult, path: str | pathlib.Path, title: str) -> None:
    """Samples in the plane of the first two multipliers, coloured by outcome."""
    fig, ax = plt.subplots(figsize=(6.5, 6))
    _draw_samples(ax, result)
    _save(fig, path, title + (' (partial)' if result.partial else ''))


def plot_montecarlo_runs(
    runs: Sequence[tuple[str, MonteCarloResult]], path: str | pathlib.Path, title: str
) -> None:
    """Side by side, one panel per (label, result) of ``runs`` (fixed gains, the schedule):
    the samples coloured by outcome, the failures counted in each panel's title."""
    fig, axes = plt.subplots(1, len(runs), figsize=(6.2 * len(runs), 6), squeeze=False)
    for ax, (label, result) in zip(axes[0], runs, strict=True):
        _draw_samples(ax, result)
        failures = result.summary['any_requirement']
        low, high = failures['ci95']
        ax.set_title(
            f'{label}{" (partial)" if result.partial else ""}: {failures["failures"]} of '
            f'{int(result.finished.sum())} fail\n95 % CI [{low:.3g}, {high:.3g}]',
            fontsize='small',
        )
    _save(fig, path, title)


def _draw_samples(ax, result):
    """The finished samples of ``result`` on ``ax``: meets all, violates, unstable; the
    failing ones labelled with their index (the first FAILING_LABELS, for ``--replay N``)."""
    values = result.values[result.finished]
    outcomes = {k: v[result.finished] for k, v in result.outcomes.items()}
    x = values[:, 0]
    y = values[:, 1] if values.shape[1] > 1 else np.zeros_like(x)
    unstable = outcomes['unstable']
    violation = np.zeros_like(unstable)
    for key, array in outcomes.items():
        if '_violation' in key:
            violation |= array
    good = ~unstable & ~violation
    ax.plot(x[good], y[good], '.', color='tab:green', markersize=3, label='meets all')
    ax.plot(
        x[violation & ~unstable],
        y[violation & ~unstable],
        '.',
        color='tab:orange',
        markersize=3,
        label='violates a requirement',
    )
    ax.plot(x[unstable], y[unstable], 'x', color='tab:red', markersize=4, label='unstable')
    indices = np.nonzero(result.finished)[0]
    for k in np.nonzero(~good)[0][:FAILING_LABELS]:
        ax.annotate(str(indices[k]), (x[k], y[k]), fontsize=6, xytext=(2, 2),
                    textcoords='offset points')  # fmt: skip
    names = result.spec.multipliers
    ax.set_xlabel(names[0])
    ax.set_ylabel(names[1] if len(names) > 1 else '-')
    ax.legend(fontsize='small', loc='upper right')
    ax.grid(True, linewidth=0.3)
