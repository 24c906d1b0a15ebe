"""``hsv plot BAG --out DIR``: the paper-style figures of any recorded run.

Writes ``flight.png`` (h, V, theta, alpha, delta_e, beta_c against time, one panel each, and
one per loop of the law that tracks a sum of states) and one PNG per signal. Setpoints from the
law's setpoint topics (``/hsv/cmd/*``) are drawn as dashed steps; the controller's
references (its status reports every change, including the steps of a scenario it runs) as
dotted steps; the trim as a thin line. Angles are shown in degrees,
labelled so; everything else in SI units.
"""

from __future__ import annotations

import argparse
import math
import pathlib
from typing import TYPE_CHECKING, Any

from hsv_bag.errors import BagError

from hsv_bringup.cli import CliError, common, paths
from hsv_bringup.cli.bag import open_bag, warn
from hsv_bringup.flight_log import Flight, Series, flight
from hsv_controller import loops

if TYPE_CHECKING:
    from matplotlib.axes import Axes

# signal -> (axis label, scale from SI/rad to the plotted unit): the states and commands shown
STATE_PANELS = {
    'h': ('h (m)', 1.0),
    'V': ('V (m/s)', 1.0),
    'theta': ('theta (deg)', math.degrees(1.0)),
    'alpha': ('alpha (deg)', math.degrees(1.0)),
    'delta_e': ('delta_e (deg)', math.degrees(1.0)),
    'beta_c': ('beta_c (-)', 1.0),
}


def panels(law: loops.LawDefinition = loops.LAW) -> dict[str, tuple[str, float, str | None]]:
    """signal -> (axis label, scale, setpoint loop or None): the states, each with the setpoint
    of the loop of ``law`` that tracks it, then one panel per loop that tracks a sum of states
    (its measured quantity, e.g. theta - alpha)."""
    tracking = {loop.state: loop.name for loop in law.loops if loop.state}
    shown = {
        signal: (label, scale, tracking.get(signal))
        for signal, (label, scale) in STATE_PANELS.items()
    }
    for loop in law.loops:
        if loop.state is None:
            label = f'{loop.name} ({loop.display_unit})'
            shown[loop.name] = (label, 1.0 / loop.display_factor, loop.name)
    return shown


def _step(ax: Axes, series: Series, scale: float, end: float, **style: Any) -> None:
    """A setpoint held from each sample until the next (and until ``end``)."""
    t = [*series.t, end] if series.t.size and end > series.t[-1] else list(series.t)
    v = [*series.values, series.values[-1]] if len(t) > series.t.size else list(series.values)
    ax.step(t, [value * scale for value in v], where='post', **style)


def draw_panel(
    ax: Axes, data: Flight, signal: str, end: float, law: loops.LawDefinition = loops.LAW
) -> None:
    label, scale, loop = panels(law)[signal]
    series = data.signals.get(signal)
    if series is not None and len(series):
        ax.plot(series.t, series.values * scale, linewidth=1.0, label=signal)
    else:
        ax.text(0.5, 0.5, f'no {signal} in the bag', transform=ax.transAxes, ha='center')
    if signal in data.trim:
        ax.axhline(data.trim[signal] * scale, color='0.6', linewidth=0.6, label='trim')
    if loop in data.setpoints and len(data.setpoints[loop]):
        _step(
            ax,
            data.setpoints[loop],
            scale,
            end,
            color='k',
            linestyle='--',
            linewidth=0.8,
            label='setpoint',
        )
    if loop in data.references and len(data.references[loop]):
        _step(
            ax,
            data.references[loop],
            scale,
            end,
            color='C3',
            linestyle=':',
            linewidth=1.0,
            label='reference (controller status)',
        )
    ax.set_ylabel(label)
    ax.ticklabel_format(axis='y', useOffset=False)
    ax.grid(True, linewidth=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize='x-small', loc='best')


def plot_flight(
    data: Flight, directory: pathlib.Path, title: str, law: loops.LawDefinition = loops.LAW
) -> list[pathlib.Path]:
    """Write flight.png and one PNG per signal (:func:`panels` of ``law``) into ``directory``;
    returns the paths."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    ends = [s.t[-1] for s in data.signals.values() if len(s)]
    end = max(ends, default=0.0)
    paths = []
    shown = panels(law)
    fig, axes = plt.subplots(len(shown), 1, figsize=(7, 1.9 * len(shown)), sharex=True)
    for ax, signal in zip(axes, shown, strict=True):
        draw_panel(ax, data, signal, end, law)
    axes[-1].set_xlabel('t (s)')
    fig.suptitle(title)
    fig.tight_layout()
    paths.append(directory / 'flight.png')
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    for signal in shown:
        fig, ax = plt.subplots(figsize=(7, 3))
        draw_panel(ax, data, signal, end, law)
        ax.set_xlabel('t (s)')
        ax.set_title(f'{title}: {signal}')
        fig.tight_layout()
        paths.append(directory / f'{signal}.png')
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    return paths


def run_plot(args: argparse.Namespace) -> int:
    reader = open_bag(args.bag)
    try:
        data = flight(reader, args.namespace)
    except BagError as exc:
        raise CliError(str(exc)) from None
    except ValueError as exc:
        raise CliError(f'{args.bag}: {exc}') from None
    if not data.signals:
        why = ''.join(f'; {line}' for line in data.warnings)
        raise CliError(f'{args.bag}: no /hsv/state or /hsv/actuators messages to plot{why}')
    for line in data.warnings:
        warn(line)
    out = pathlib.Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        paths = plot_flight(data, out, args.title or pathlib.Path(args.bag).name)
    except OSError as exc:
        raise CliError(f'cannot write figures to {out}: {exc.strerror or exc}') from None
    for path in paths:
        print(path)
    return 0


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser('plot', help='figures of a recorded run (PNG)')
    parser.add_argument('bag', type=pathlib.Path, help='bag directory or .mcap file')
    parser.add_argument(
        '--out', required=True, metavar='DIR', type=paths.output_directory, help='output directory'
    )
    parser.add_argument('--title', default='', help='figure title (default: the bag name)')
    parser.add_argument(
        '--namespace',
        type=common.ros_namespace,
        default=None,
        metavar='NAME',
        help="the vehicle to plot, for a bag of several (default: the bag's one vehicle)",
    )
    parser.set_defaults(func=run_plot)
