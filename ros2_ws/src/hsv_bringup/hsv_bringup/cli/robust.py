"""``hsv robust``: robustness of the closed loop over the model's uncertainty multipliers.

- ``interval``: per multiplier, the guarded interval around 1 (exact pencil zeros on the
  nominal-trim linearization; Chebyshev with checked error on the re-trimmed one), the pole
  that leaves first at each end, and the check by a dense eigenvalue scan;
- ``domain``: the zero curves of the guardian map in the plane of two multipliers, the
  distance to the boundary along rays, and the verdict on a box (default the paper's +-50 %);
- ``montecarlo``: the nonlinear closed loop of a scenario (default altitude-velocity; a
  maneuver with ``--scenario``, flown with fixed gains and, with ``--schedule``, with the
  schedule side by side) for sampled multipliers, in this process, on a local Dask cluster
  (``--workers N``) or on a running scheduler (``--scheduler ADDRESS``); Ctrl-C keeps what
  finished, marked partial.

Regions: ``stability`` (Re s < 0), ``performance`` (the tuner's outer region) or a text
such as 'alpha=-0.01, xi=0.4, omega=6' (rad/s, damping ratio).
"""

import argparse
import json
import math
import pathlib
import sys
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np
from gm_tuner.defaults import (
    DEFAULT_BATCH,
    DEFAULT_RANGE,
    DEFAULT_THRESHOLDS,
    DISTRIBUTIONS,
    MANEUVER_THRESHOLDS,
)
from gm_tuner.presets import OUTER_REGION
from gm_tuner.region import Region, parse_region
from gm_tuner.robust.multipliers import (
    LINEARIZATIONS,
    MULTIPLIER_NAMES,
    ClosedLoopFamily,
    MultiplierError,
    check_multiplier,
)

from hsv_bringup import gain_presets
from hsv_bringup.cli import CliError, common, paths

if TYPE_CHECKING:
    from gm_tuner.robust.engine import MonteCarloResult

# The analyses (gm_tuner.robust's certificate, domain, engine, montecarlo and samples) import
# SciPy: each run_* function imports its own, so that building the parser (every `hsv --help`)
# loads none of them; the parser's defaults are gm_tuner.defaults'.

REGIONS = {'stability': Region(alpha=0.0), 'performance': OUTER_REGION}
EXIT_INTERRUPTED = 130


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        'robust',
        help='robustness over the uncertain multipliers: intervals, domains, Monte Carlo',
        description=__doc__.split('\n\n')[1] if __doc__ else None,
    )
    commands = parser.add_subparsers(dest='robust_command', metavar='ANALYSIS')
    commands.required = True
    interval = commands.add_parser('interval', help='guarded interval of each multiplier')
    _common(interval)
    interval.add_argument(
        '--multiplier',
        action='append',
        metavar='NAME',
        help=f'one of {", ".join(MULTIPLIER_NAMES)} (repeatable; default all nine)',
    )
    interval.add_argument(
        '--linearization',
        choices=(*LINEARIZATIONS, 'both'),
        default='both',
        help='nominal-trim (exact, pencils), retrimmed (Chebyshev) or both (default both)',
    )
    interval.add_argument(
        '--range',
        nargs=2,
        type=common.bounded('multiplier_search'),
        default=DEFAULT_RANGE,
        metavar=('LOW', 'HIGH'),
        help='search and scan range of each multiplier, must contain 1 (default %(default)s)',
    )
    interval.add_argument(
        '--scan',
        type=common.bounded('scan_points'),
        default=10_000,
        metavar='POINTS',
        help='eigenvalue scan points for the nominal-trim check (default %(default)s; 0 off)',
    )
    interval.set_defaults(func=run_interval)

    domain = commands.add_parser('domain', help='two-multiplier domain and the +-50 %% box')
    _common(domain)
    domain.add_argument(
        '--pair',
        nargs=2,
        default=('cl_scale', 'cd_scale'),
        metavar=('FIRST', 'SECOND'),
        help='the two multipliers (default cl_scale cd_scale)',
    )
    domain.add_argument(
        '--box',
        nargs=4,
        type=common.bounded('multiplier_search'),
        default=(0.5, 1.5, 0.5, 1.5),
        metavar=('LO1', 'HI1', 'LO2', 'HI2'),
        help="the box to certify (default the paper's +-50 %%: 0.5 1.5 0.5 1.5)",
    )
    domain.set_defaults(func=run_domain)

    monte = commands.add_parser('montecarlo', help='Monte Carlo of the nonlinear closed loop')
    monte.add_argument('--gains', '--fixed', dest='gains', default='paper', help=_GAINS_HELP)
    monte.add_argument(
        '--scenario',
        default='altitude-velocity',
        type=common.scenario_name,
        metavar='NAME|FILE',
        help='a scenario or a maneuver (envelope-transit, envelope-corner, envelope-tour) or '
        'a maneuver file (default %(default)s)',
    )
    monte.add_argument(
        '--schedule',
        default='none',
        metavar='NAME|FILE|none',
        help="also fly the gain schedule ('default': the shipped one, or a file), side by side "
        'with the fixed gains (default %(default)s)',
    )
    monte.add_argument(
        '--shaping',
        choices=('auto', 'recommended', 'none'),
        default='auto',
        help='reference shaping: the recommended limits (docs/control_law.md), none, or auto: '
        'recommended for a maneuver, none for steps (default %(default)s)',
    )
    common.add_gains_namespace_argument(monte)
    monte.add_argument(
        '--multipliers',
        default='cl_scale,cd_scale',
        help="comma-separated names, or 'all' (default %(default)s)",
    )
    monte.add_argument('--distribution', choices=DISTRIBUTIONS, default='uniform')
    monte.add_argument(
        '--spread',
        type=common.finite_float,
        default=0.5,
        help='uniform half width or normal standard deviation (default %(default)s)',
    )
    monte.add_argument(
        '--samples', type=common.bounded('samples'), default=3000, help='(default %(default)s)'
    )
    monte.add_argument(
        '--seed', type=common.bounded('seed'), default=0, help='(default %(default)s)'
    )
    monte.add_argument(
        '--batch-size',
        type=common.bounded('batch_size'),
        default=DEFAULT_BATCH,
        help='samples per task',
    )
    where = monte.add_mutually_exclusive_group()
    where.add_argument(
        '--workers', type=common.bounded('workers'), help='start a local Dask cluster of N workers'
    )
    where.add_argument('--scheduler', metavar='ADDRESS', help='a running Dask scheduler')
    monte.add_argument(
        '--threshold',
        action='append',
        default=[],
        metavar='NAME=VALUE',
        help='requirement thresholds (SI): '
        + ', '.join(f'{k}={v:g}' for k, v in DEFAULT_THRESHOLDS.items())
        + '; of a maneuver: '
        + ', '.join(f'{k}={v:g}' for k, v in MANEUVER_THRESHOLDS.items()),
    )
    monte.add_argument('--json', action='store_true', help='print one JSON object')
    monte.add_argument(
        '--out', metavar='FILE.json', type=paths.output_file, help='also write the JSON here'
    )
    monte.add_argument(
        '--plot', metavar='FILE.png', type=paths.output_file, help='figure of the outcomes'
    )
    monte.add_argument(
        '--samples-file',
        metavar='FILE.parquet',
        help='every finished sample (multipliers, outcome) is written here; default beside '
        '--out (FILE.parquet); with --schedule FILE-fixed.parquet and FILE-scheduled.parquet; '
        '--replay reads it',
    )
    monte.add_argument(
        '--replay',
        type=int,
        metavar='N',
        help='re-fly sample N of --samples-file (or of --out; with --schedule its scheduled '
        'run) with the scalar simulation and compare with its stored outcome (--plot: its '
        'time histories)',
    )
    monte.set_defaults(func=run_montecarlo_command)


_GAINS_HELP = (
    f'{", ".join(gain_presets.PRESETS)} or a gains file (ROS 2 parameter YAML) (default paper)'
)


def _common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--gains', default='paper', help=_GAINS_HELP)
    common.add_gains_namespace_argument(parser)
    parser.add_argument(
        '--region',
        default='stability',
        help="stability, performance or 'alpha=.., xi=.., omega=..' (default %(default)s)",
    )
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    parser.add_argument('--plot', metavar='FILE.png', type=paths.output_file, help='write a figure')


def region_from_text(text: str) -> Region:
    if text in REGIONS:
        return REGIONS[text]
    try:
        return parse_region(text, where='--region')
    except ValueError as exc:
        raise CliError(str(exc)) from None


def _gains(args):
    try:
        return gain_presets.resolve_gains(args.gains, args.namespace)
    except gain_presets.GainsError as exc:
        raise CliError(str(exc)) from None


class _Progress:
    """A one-line progress bar on stderr (only when it is a terminal or asked for)."""

    def __init__(self, label: str, stream: TextIO = sys.stderr) -> None:
        self.label, self.stream = label, stream

    def __call__(self, done: int, total: int) -> None:
        width = 30
        filled = int(width * done / total) if total else width
        bar = '#' * filled + '.' * (width - filled)
        end = '\n' if done >= total else ''
        self.stream.write(f'\r{self.label} [{bar}] {done}/{total}{end}')
        self.stream.flush()


# -- interval ----------------------------------------------------------------------------


def run_interval(args: argparse.Namespace) -> int:
    from gm_tuner.robust import certificate as cert

    gains = _gains(args)
    region = region_from_text(args.region)
    try:
        names = [check_multiplier(n) for n in (args.multiplier or MULTIPLIER_NAMES)]
        search = cert.check_range(names[0], *args.range)
        linearizations = LINEARIZATIONS if args.linearization == 'both' else (args.linearization,)
        families = {lin: ClosedLoopFamily(gains, lin) for lin in linearizations}
        rows, progress = [], _Progress('intervals')
        total = len(names) * len(linearizations)
        for name in names:
            for lin in linearizations:
                family = families[lin]
                c = cert.certificate(family, name, region, search)
                row = c.as_dict()
                if lin == 'nominal-trim' and args.scan:
                    grid = cert.scan(family, name, region, search, args.scan)
                    zeros = cert.zeros_in_range(family, name, region, search)
                    row['scan'] = {
                        'points': args.scan,
                        'agrees': cert.agrees_with_scan(c, grid, zeros),
                        'lower_bracket': grid.lower_bracket,
                        'upper_bracket': grid.upper_bracket,
                        'changes': len(grid.changes),
                    }
                rows.append(row)
                progress(len(rows), total)
    except MultiplierError as exc:
        raise CliError(str(exc)) from None
    document = {'gains_source': args.gains, 'gains': gains.as_dict(), 'intervals': rows}
    if args.plot:
        from hsv_bringup import robust_figures as figures

        figures.plot_intervals(rows, args.plot, f'{args.gains} gains, {region.describe()}')
    if args.json:
        common.print_json(document)
    else:
        print_intervals(args, region, rows)
    return 0


def _end_text(end: Mapping[str, Any]) -> str:
    if end['reason'] != 'crossing':
        return f'{end["value"]:.5g} ({end["reason"]})'
    return f'{end["value"]:.5g} {end["part"]} |s|={end["frequency"]:.3g} zeta={end["damping"]:.3g}'


def print_intervals(args: argparse.Namespace, region: Region, rows: Sequence[Any]) -> None:
    print(f'guarded intervals, {args.gains} gains, region {region.describe()}')
    print(f'{"multiplier":20s} {"linearization":13s} {"lower end":38s} {"upper end":38s} scan')
    for row in rows:
        scan = row.get('scan')
        verdict = '-' if scan is None else ('agrees' if scan['agrees'] else 'DISAGREES')
        print(
            f'{row["multiplier"]:20s} {row["linearization"]:13s} '
            f'{_end_text(row["lower"]):38s} {_end_text(row["upper"]):38s} {verdict}'
        )


# -- domain ------------------------------------------------------------------------------


def run_domain(args: argparse.Namespace) -> int:
    from gm_tuner.robust.domain import two_parameter_domain

    gains = _gains(args)
    region = region_from_text(args.region)
    lo1, hi1, lo2, hi2 = args.box
    try:
        family = ClosedLoopFamily(gains)
        domain = two_parameter_domain(family, tuple(args.pair), region, ((lo1, hi1), (lo2, hi2)))
    except MultiplierError as exc:
        raise CliError(str(exc)) from None
    if args.plot:
        from hsv_bringup import robust_figures as figures

        figures.plot_domain(family, domain, args.plot, f'{args.gains} gains')
    if args.json:
        common.print_json({'gains_source': args.gains, **domain.as_dict()})
    else:
        (a, b), (c, d) = domain.box
        verdict = 'CERTIFIED inside' if domain.box_certified else 'NOT inside'
        print(f'{args.pair[0]} x {args.pair[1]}, {args.gains} gains, region {region.describe()}')
        print(f'box [{a:g}, {b:g}] x [{c:g}, {d:g}]: {verdict} the domain')
        print(
            f'  exact: {len(domain.box_edge_zeros)} zero(s) on the edges, '
            f'{domain.box_line_zeros} on {domain.lines} lines across; eigenvalue grid: '
            f'{100 * domain.grid_inside_fraction:.1f} % inside'
        )
        nearest = min(domain.rays, key=lambda r: r['distance'])
        print(
            f'  nearest boundary along the rays: {nearest["distance"]:.4g} at '
            f'{nearest["angle_deg"]:.0f} deg ({nearest["part"]})'
        )
    return 0


# -- Monte Carlo -------------------------------------------------------------------------


def _thresholds(items):
    thresholds = {}
    for item in items:
        name, separator, value = item.partition('=')
        if not separator:
            raise CliError(f'--threshold {item!r}: use NAME=VALUE')
        try:
            thresholds[name.strip()] = common.finite_float(value)
        except ValueError as exc:
            raise CliError(f'--threshold {name}: {exc}') from None
    return thresholds


def _samples_path(args, label=None):
    """The samples file of the run ``label`` ('fixed', 'scheduled'; None: the only run)."""
    if args.samples_file:
        path = pathlib.Path(args.samples_file)
    elif args.out:
        path = pathlib.Path(args.out).with_suffix('.parquet')
    else:
        return None
    return path if label is None else path.with_name(f'{path.stem}-{label}{path.suffix}')


def _flown(args):
    """(schedule or None, shaping or None) of the arguments; CliError before anything runs."""
    from gm_tuner.robust.montecarlo import is_maneuver
    from hsv_controller.reference_model import recommended
    from hsv_controller.scenarios import scenario

    path = common.schedule_path(args.schedule)
    schedule = common.load_schedule_file(path) if path else None
    shaped = args.shaping == 'recommended' or (
        args.shaping == 'auto' and is_maneuver(scenario(args.scenario))
    )
    return schedule, recommended() if shaped else None


def run_montecarlo_command(args: argparse.Namespace) -> int:
    from gm_tuner.robust.engine import EngineError, run_montecarlo
    from gm_tuner.robust.montecarlo import SamplingSpec, check_thresholds, default_thresholds
    from gm_tuner.robust.samples import write_samples

    if args.replay is not None:
        return run_replay(args)
    gains = _gains(args)
    schedule, shaping = _flown(args)
    names = MULTIPLIER_NAMES if args.multipliers == 'all' else tuple(args.multipliers.split(','))
    thresholds = _thresholds(args.threshold)
    from hsv_controller.scenarios import scenario

    runs = {'fixed': None} if schedule is None else {'fixed': None, 'scheduled': schedule}
    results = {}
    try:
        spec = SamplingSpec(
            tuple(n.strip() for n in names),
            args.distribution,
            args.spread,
            args.samples,
            args.seed,
        )
        check_thresholds(thresholds, default_thresholds(scenario(args.scenario)))
        for label, flown in runs.items():
            results[label] = run_montecarlo(
                spec,
                gains,
                scenario=args.scenario,
                thresholds=thresholds,
                batch_size=args.batch_size,
                workers=args.workers,
                scheduler=args.scheduler,
                progress=_Progress(f'{label} samples' if schedule is not None else 'samples'),
                schedule=flown,
                shaping=shaping,
            )
            if results[label].partial:
                break
    except (MultiplierError, EngineError) as exc:
        raise CliError(str(exc)) from None
    single = schedule is None
    documents = {}
    for label, result in results.items():
        document = {'gains_source': args.gains, **result.as_dict()}
        if not single:
            document['schedule_source'] = args.schedule if label == 'scheduled' else None
        samples_path = _samples_path(args, None if single else label)
        if samples_path is not None:
            try:
                write_samples(result, samples_path)
            except OSError as exc:
                raise CliError(f'cannot write {samples_path}: {exc.strerror or exc}') from None
            document['samples_file'] = str(samples_path)
        documents[label] = document
    document = documents['fixed'] if single else {'runs': documents}
    if args.out:
        try:
            pathlib.Path(args.out).write_text(json.dumps(document, indent=2, sort_keys=True))
        except OSError as exc:
            raise CliError(f'cannot write {args.out}: {exc.strerror}') from None
    finished = {label: r for label, r in results.items() if r.finished.any()}
    if args.plot and finished:
        from hsv_bringup import robust_figures as figures

        titles = titles_of(args)
        figures.plot_montecarlo_runs(
            [(titles[label], r) for label, r in finished.items()], args.plot, args.scenario
        )
    if args.json:
        common.print_json(document)
    else:
        for label, result in results.items():
            print_montecarlo(args, result, titles_of(args)[label])
    partial = next((r for r in results.values() if r.partial), None)
    if partial is not None or len(results) < len(runs):
        result = partial or list(results.values())[-1]
        print(
            f'hsv: stopped: kept {int(result.finished.sum())} of {spec.samples} samples',
            file=sys.stderr,
        )
        return 128 + result.signum if result.signum else EXIT_INTERRUPTED
    return 0


def titles_of(args: argparse.Namespace) -> dict[str, str]:
    return {'fixed': f'{args.gains} gains', 'scheduled': f'schedule {args.schedule}'}


def run_replay(args: argparse.Namespace) -> int:
    from gm_tuner.robust.samples import SampleFileError, read_samples, replay_sample

    explicit = args.samples_file or common.schedule_path(args.schedule) == ''
    path = _samples_path(args, None if explicit else 'scheduled')
    if path is None:
        raise CliError('--replay needs the samples: give --samples-file FILE.parquet or --out')
    try:
        samples = read_samples(path)
        stored = samples.row(args.replay)
        run, replayed = replay_sample(samples, args.replay)
    except (SampleFileError, MultiplierError) as exc:
        raise CliError(f'--replay {args.replay}: {exc}') from None
    keys = [k for k in replayed if k in stored]
    rows = {k: {'stored': _plain(stored[k]), 'replayed': _plain(replayed[k])} for k in keys}
    if args.plot:
        from hsv_bringup import figures

        values = ', '.join(f'{n} {float(stored[n]):.4g}' for n in samples.multipliers)
        figures.plot_run(run, args.plot, title=f'Monte Carlo sample {args.replay}: {values}')
    if args.json:
        common.print_json({'sample': args.replay, 'samples_file': str(path), 'outcome': rows})
        return 0
    values = ', '.join(f'{n} = {float(stored[n]):.6g}' for n in samples.multipliers)
    print(f'sample {args.replay} of {path}: {values}; scalar re-flight')
    print(f'  {"outcome":28s} {"stored (batch)":>16s} {"replayed (scalar)":>18s}')
    for key, row in rows.items():
        print(f'  {key:28s} {_text(row["stored"]):>16s} {_text(row["replayed"]):>18s}')
    return 0


def _plain(value):
    if isinstance(value, bool | np.bool_):
        return bool(value)
    number = float(value)
    return None if math.isnan(number) else number


def _text(value):
    if value is None:
        return '-'
    return str(value) if isinstance(value, bool) else f'{value:.6g}'


def print_montecarlo(args: argparse.Namespace, result: 'MonteCarloResult', title: str) -> None:
    summary = result.summary
    spec = result.spec
    shaped = 'shaped' if result.shaping else 'unshaped'
    print(
        f'Monte Carlo, {title}, {spec.distribution} spread {spec.spread:g} over '
        f'{", ".join(spec.multipliers)}, seed {spec.seed}, {result.scenario} ({shaped}): '
        f'{summary["samples"]} of '
        f'{spec.samples} samples in {result.seconds:.1f} s ({result.engine})'
        + (' PARTIAL (interrupted)' if result.partial else '')
    )
    for key, value in summary.items():
        if isinstance(value, dict) and 'probability' in value:
            low, high = value['ci95']
            print(
                f'  {key:28s} {value["failures"]:6d}  p = {value["probability"]:.4g}  '
                f'95 % CI [{low:.3g}, {high:.3g}]'
            )
    agreement = summary['certificate']
    print(
        f'  linear certificate vs nonlinear outcome: {agreement["agree"]} agree, '
        f'{agreement["predicted_stable_but_unstable"]} predicted stable but unstable, '
        f'{agreement["predicted_unstable_but_stable"]} predicted unstable but stable'
    )
