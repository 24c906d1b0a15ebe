"""PNG figures of closed-loop runs (matplotlib, Agg backend): the paper's Figs. 6-9 and more.

Signals are drawn in the user's units: degrees for angles (labelled), m, m/s, - for beta_c.
Every figure function takes :class:`hsv_controller.simulation.SimulationResult` objects.
"""

import math
import pathlib

import matplotlib
from hsv_controller.loops import LawDefinition

from hsv_controller import loops

matplotlib.use('Agg')
from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib.pyplot as plt  # noqa: E402  (after choosing the backend)
from hsv_controller.simulation import SimulationResult
from matplotlib.axes import Axes
from matplotlib.figure import Figure

# (label, unit, function result -> (y, command or None), scale) for the signals that are not
# a loop's; every loop adds its own (its measured quantity and reference, signals()).
OTHER_SIGNALS = {
    'delta_e': ('delta_e', 'deg', lambda r: (r.u[:, 0], None), math.degrees),
    'beta_c': ('beta_c', '-', lambda r: (r.u[:, 1], None), None),
    'alpha': ('alpha', 'deg', lambda r: (r.state('alpha'), None), math.degrees),
}
# The paper's figure layouts; a mode not listed shows its loops, then the commands and alpha.
MODE_SIGNALS = {
    'pitch': ('theta', 'delta_e', 'alpha', 'V', 'h'),
    'altitude': ('h', 'V', 'delta_e', 'beta_c', 'alpha'),
}


def _loop_signal(loop):
    factor = loop.display_factor

    def extract(result):
        return result.measured(loop.name), result.reference(loop.name)

    return loop.name, loop.display_unit, extract, (None if factor == 1.0 else lambda v: v / factor)


def signals(law: LawDefinition = loops.LAW) -> dict[str, Any]:
    """Every signal a panel can show: one per loop of ``law``, then OTHER_SIGNALS."""
    return {**{loop.name: _loop_signal(loop) for loop in law.loops}, **OTHER_SIGNALS}


def mode_signals(mode: str, law: LawDefinition = loops.LAW) -> tuple[str, ...]:
    """The panels of a run in ``mode`` of ``law``."""
    if mode in MODE_SIGNALS:
        return MODE_SIGNALS[mode]
    return (*law.mode(mode).follows, 'delta_e', 'beta_c', 'alpha')


def _scaled(values, scale):
    return values if scale is None else [scale(v) for v in values]


def _draw(
    ax: Axes,
    result: SimulationResult,
    signal: str,
    label: str | None,
    command: bool = True,
    **style: Any,
) -> None:
    name, unit, extract, scale = signals(result.controller.law_definition)[signal]
    y, reference = extract(result)
    ax.plot(result.t, _scaled(y, scale), label=label, **style)
    if command and reference is not None and signal in result.scenario.tracked_loops():
        ax.plot(result.t, _scaled(reference, scale), 'k--', linewidth=0.8, label='command')
    ax.set_ylabel(f'{name} ({unit})')
    ax.grid(True, linewidth=0.3)


def _finish(fig: Figure, axes: Any, path: str | pathlib.Path, title: str) -> None:
    axes[-1].set_xlabel('t (s)')
    axes[0].legend(fontsize='small', loc='best')
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_run(
    result: SimulationResult,
    path: str | pathlib.Path,
    signals: Sequence[str] | None = None,
    title: str | None = None,
) -> None:
    """One run: the scenario's signals (MODE_SIGNALS) against time, commands dashed."""
    shown = signals or mode_signals(result.scenario.mode, result.controller.law_definition)
    fig, axes = plt.subplots(len(shown), 1, figsize=(7, 1.9 * len(shown)), sharex=True)
    axes = list(axes) if len(shown) > 1 else [axes]
    for ax, signal in zip(axes, shown, strict=True):
        _draw(ax, result, signal, 'response')
    if result.stop is not None:
        for ax in axes:
            ax.axvline(result.stop.time, color='r', linewidth=0.8)
        title = f'{title or result.scenario.name} (stopped at {result.stop.time:.2f} s)'
    _finish(fig, axes, path, title or result.scenario.description)


def plot_overlay(
    results: Mapping[str, SimulationResult],
    path: str | pathlib.Path,
    signals: Sequence[str],
    title: str,
) -> None:
    """Several runs, one line each: ``results`` maps a legend label to a result."""
    fig, axes = plt.subplots(len(signals), 1, figsize=(7, 1.9 * len(signals)), sharex=True)
    for index, (label, result) in enumerate(results.items()):
        for ax, signal in zip(axes, signals, strict=True):
            _draw(ax, result, signal, label, command=index == 0, linewidth=1.0)
    _finish(fig, axes, path, title)


def plot_side_by_side(
    columns: Mapping[str, Mapping[str, SimulationResult]],
    path: str | pathlib.Path,
    signals: Sequence[str],
    title: str,
) -> None:
    """Columns of overlays (``columns`` maps a column title to {label: result}), shared y."""
    fig, axes = plt.subplots(
        len(signals),
        len(columns),
        figsize=(5.5 * len(columns), 1.9 * len(signals)),
        sharex=True,
        sharey='row',
        squeeze=False,
    )
    for column, (heading, results) in enumerate(columns.items()):
        for index, (label, result) in enumerate(results.items()):
            for row, signal in enumerate(signals):
                _draw(axes[row][column], result, signal, label, command=index == 0, linewidth=1.0)
        axes[0][column].set_title(heading)
        axes[-1][column].set_xlabel('t (s)')
    axes[0][0].legend(fontsize='small', loc='best')
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
