"""``hsv envelope``: the trim map of the (V, h) envelope and the guarded domain of fixed gains.

Writes ``envelope.json`` and ``envelope.png`` to ``--out``: the trim and 7-state open-loop
poles at every grid point, the points without trim and why, and (unless ``--no-guard``) the
guarded domain of the nominal design (the tuner's cascade at 4500 m/s, 33.5 km) along every
grid line of constant h and of constant V (docs/scheduling.md).
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import math
import pathlib
import sys
from collections.abc import Callable, Iterator, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from hsv_controller.controller import ActuatorLimits
from hsv_controller.gains import Gains
from hsv_sim.trim_map import NoTrimError, TrimMap, check_grid, grid_axis, serial_map, trim_map

from hsv_bringup.cli import CliError, common, paths

if TYPE_CHECKING:
    from gm_tuner.presets import Preset

# The grid of docs/scheduling.md: 3000 m/s of speed and 14 km of altitude around the
# paper's flight condition, wide enough to show where the vehicle has no trim.
DEFAULT_SPEEDS = (2500.0, 7000.0, 250.0)
DEFAULT_ALTITUDES = (26000.0, 44000.0, 1000.0)
NOMINAL = (4500.0, 33500.0)


def add_grid_arguments(
    parser: argparse.ArgumentParser,
    speeds: Sequence[float] = DEFAULT_SPEEDS,
    altitudes: Sequence[float] = DEFAULT_ALTITUDES,
) -> None:
    for option, default, unit in (('--speeds', speeds, 'm/s'), ('--altitudes', altitudes, 'm')):
        parser.add_argument(
            option,
            nargs=3,
            type=common.finite_float,
            metavar=('LOW', 'HIGH', 'STEP'),
            default=list(default),
            help=f'{option[2:-1]} grid, {unit} (default %(default)s)',
        )
    parser.add_argument(
        '--preset',
        default='cascade',
        help='tuner preset whose regions guard the loops and that designs the gains '
        '(default %(default)s)',
    )
    parser.add_argument(
        '--out',
        default='envelope',
        type=paths.output_directory,
        help='output directory (default %(default)s)',
    )


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        'envelope',
        help='trim map of the (V, h) envelope and guarded domain of the nominal gains',
        description='Trim and open-loop poles over a (V, h) grid within the actuator ranges, '
        'and the guarded domain of the nominal design (guardian maps along every grid line).',
    )
    add_grid_arguments(parser)
    parser.add_argument(
        '--no-guard', action='store_true', help='only the trim map (no guarded domain)'
    )
    add_engine_arguments(parser)
    parser.add_argument(
        '--gains',
        help='also map the closed-loop stability of these fixed gains (largest real part of the '
        'poles, all loops closed): paper, tuned, tuned-integral or a gains file',
    )
    common.add_gains_namespace_argument(parser)
    parser.set_defaults(func=run)


def add_engine_arguments(parser: argparse.ArgumentParser) -> None:
    """--workers / --scheduler: where the rows and lines run (gm_tuner.robust.engine)."""
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        '--workers', type=common.bounded('workers'), help='start a local Dask cluster of N workers'
    )
    where.add_argument('--scheduler', metavar='ADDRESS', help='a running Dask scheduler')


@contextlib.contextmanager
def engine_mapper(args: argparse.Namespace) -> Iterator[Callable[..., list[Any]]]:
    """The mapper of ``args``'s engine (one cluster for every phase); EngineError -> CliError."""
    from gm_tuner.robust import engine

    try:
        with engine.cluster(args.workers or 0, args.scheduler) as address:
            yield functools.partial(engine.map_ordered, scheduler=address)
    except engine.EngineError as exc:
        raise CliError(str(exc)) from None


def progress(message: str) -> None:
    print(f'hsv: {message}', file=sys.stderr, flush=True)


def envelope_from_args(
    args: argparse.Namespace, mapper: Callable[..., list[Any]] = serial_map
) -> TrimMap:
    """The trim map of the grid in ``args`` (CliError for a bad grid or no trim at all)."""
    try:
        speeds = grid_axis(*args.speeds, name='--speeds', unit='m/s', quantity='speed')
        altitudes = grid_axis(*args.altitudes, name='--altitudes', unit='m', quantity='altitude')
        speeds, altitudes = check_grid(speeds, altitudes, ('--speeds', '--altitudes'))
        return trim_map(speeds, altitudes, ActuatorLimits().delta_e, mapper=mapper)
    except (ValueError, NoTrimError) as exc:
        raise CliError(str(exc)) from None


def preset_from_args(args: argparse.Namespace) -> Preset:
    from gm_tuner.presets import preset

    try:
        return preset(args.preset)
    except ValueError as exc:
        raise CliError(str(exc)) from None


def nominal_design(chosen_preset: Preset) -> Gains:
    """Gains of the preset's cascade at the nominal flight condition."""
    from gm_tuner.cascade import run_cascade
    from hsv_sim.linearize import linearize
    from hsv_sim.trim import trim

    return run_cascade(chosen_preset, linearize(trim(*NOMINAL))).gains


def describe(trim_map: TrimMap) -> list[str]:
    counts = trim_map.counts()
    total = trim_map.status.size
    lines = [
        f'grid: V {trim_map.speeds[0]:g}..{trim_map.speeds[-1]:g} m/s '
        f'({trim_map.speeds.size} points), h {trim_map.altitudes[0]:g}..'
        f'{trim_map.altitudes[-1]:g} m ({trim_map.altitudes.size} points): '
        f'{counts["trim"]} of {total} trim within elevator '
        f'[{math.degrees(trim_map.elevator_limits[0]):g}, '
        f'{math.degrees(trim_map.elevator_limits[1]):g}] deg and throttle [0, 2]'
    ]
    for reason, entry in trim_map.no_trim_summary().items():
        lines.append(
            f'  no trim ({reason}): {entry["points"]} points, V {entry["speed_range"][0]:g}..'
            f'{entry["speed_range"][1]:g} m/s, h {entry["altitude_range"][0]:g}..'
            f'{entry["altitude_range"][1]:g} m'
        )
    lines.append(f'  open-loop unstable (a pole in Re s > 0): {int(trim_map.unstable().sum())}')
    return lines


def _stability_layer(args, envelope, report):
    """The closed-loop abscissa of ``--gains`` over the grid: into ``report``, a plot layer."""
    from gm_tuner.guarded_domain import abscissa_map

    from hsv_bringup import envelope_plot, gain_presets

    try:
        gains = gain_presets.resolve_gains(args.gains, args.namespace)
    except gain_presets.GainsError as exc:
        raise CliError(str(exc)) from None
    values = abscissa_map(envelope, gains)
    finite = values[np.isfinite(values)]
    unstable = int((finite >= 0.0).sum())
    print(
        f'closed loop of the gains {args.gains}: unstable at {unstable} of {finite.size} trimmed '
        f'points; max Re s from {finite.min():.4g} to {finite.max():.4g} rad/s'
    )
    report['fixed_gains'] = {
        'gains': args.gains,
        'values': gains.as_dict(),
        'max_real_part': [[None if np.isnan(v) else float(v) for v in row] for row in values],
        'unstable_points': unstable,
    }
    return lambda ax: envelope_plot.draw_abscissa(
        ax, envelope.speeds, envelope.altitudes, values, f'gains {args.gains}'
    )


def run(args: argparse.Namespace) -> int:
    from gm_tuner.robust.engine import EngineError, Interrupted

    out = pathlib.Path(args.out)
    chosen = preset_from_args(args)
    kept: dict[str, Any] = {
        'phase': 'trim-map rows (one per speed)',
        'base': {'preset': chosen.name},
    }
    with engine_mapper(args) as mapper:
        try:
            return _run(args, out, chosen, mapper, kept)
        except Interrupted as stop:
            out.mkdir(parents=True, exist_ok=True)
            (out / 'envelope.json').write_text(json.dumps(_partial_report(kept, stop), indent=1))
            print(
                f'hsv: stopped: kept {len(stop.results)} of {stop.total} {kept["phase"]} '
                f'in {out / "envelope.json"} (partial)',
                file=sys.stderr,
            )
            return stop.exit_code
        except EngineError as exc:
            raise CliError(str(exc)) from None


def _partial_report(kept, stop):
    """What an interrupted run keeps: the phase that was running and what it had finished."""
    finished = {str(index): _finished_item(item) for index, item in stop.results.items()}
    return {**kept['base'], 'partial': True, 'phase': kept['phase'], 'finished': finished}


def _finished_item(item):
    if hasattr(item, 'as_dict'):
        return item.as_dict()  # a guarded line
    status, alpha, delta_e, beta, _ = item  # a trim-map row over the altitudes
    return {
        'status': status.tolist(),
        'alpha': [None if math.isnan(a) else float(a) for a in alpha],
        'delta_e': [None if math.isnan(d) else float(d) for d in delta_e],
        'beta': [None if math.isnan(b) else float(b) for b in beta],
    }


def _run(
    args: argparse.Namespace,
    out: pathlib.Path,
    chosen: Preset,
    mapper: Callable[..., list[Any]],
    kept: dict[str, Any],
) -> int:
    from hsv_bringup import envelope_plot

    envelope = envelope_from_args(args, mapper)
    out.mkdir(parents=True, exist_ok=True)
    for line in describe(envelope):
        print(line)
    report = {'envelope': envelope.as_dict(), 'preset': chosen.name, 'nominal': list(NOMINAL)}
    layers = []
    if not args.no_guard:
        from gm_tuner.guarded_domain import guarded_domain

        gains = nominal_design(chosen)
        kept.update(phase='guarded-domain lines', base=report)
        try:
            domain = guarded_domain(envelope, gains, chosen, progress=progress, mapper=mapper)
        except RuntimeError as exc:
            raise CliError(f'guarded domain not resolved: {exc}') from None
        report['guarded_domain'] = domain.as_dict()
        print(
            f'guarded domain of the nominal design: {int(domain.inside.sum())} of '
            f'{int(domain.trimmed.sum())} trimmed points ({domain.fraction:.1%}); '
            f'lines agree at every point: {domain.disagreements == 0}'
        )
        layers.append(lambda ax: envelope_plot.draw_guarded(ax, domain))
        layers.append(
            lambda ax: envelope_plot.draw_design_points(ax, [NOMINAL[0]], [NOMINAL[1]], 'nominal')
        )
    if args.gains is not None:
        layers.append(_stability_layer(args, envelope, report))
    (out / 'envelope.json').write_text(json.dumps(report, indent=1))
    title = 'Trim map (grey: trim throttle)' + (
        '' if args.no_guard else f', guarded domain of the nominal {chosen.name} design (green)'
    )
    if args.gains is not None:
        title += f',\nclosed-loop stability of the gains {args.gains} (dots)'
    envelope_plot.save_envelope_figure(out / 'envelope.png', envelope, title, layers)
    print(f'wrote {out / "envelope.json"} and {out / "envelope.png"}')
    return 0
