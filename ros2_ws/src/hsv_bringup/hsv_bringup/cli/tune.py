"""``hsv tune``: guardian-map tuning of the four loops, offline (docs/tuning.md).

Linearizes the model at the flight condition, runs the preset's cascade (paper Fig. 4),
prints per stage the region, sweeps and poles, and a table of the gains beside the paper's.
Progress goes to stderr. ``--json`` prints one object (``gains`` and per-stage details);
``--out`` writes the gains as the ROS 2 parameter file the controller node loads;
``--plot DIR`` draws the guardian map along every tuned gain; ``--live`` asks the running
``gm_tuner`` node instead (service /gm_tuner/tune).
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import sys
from typing import TYPE_CHECKING

from gm_tuner.presets import PRESETS, Preset, preset
from gm_tuner.region import Region, parse_region
from gm_tuner.stages import NotAffineError, affine_in_gain
from hsv_controller.gains import PAPER_GAINS, save_gains
from hsv_sim.contract.params_file import is_parameter_document, node_parameters
from hsv_sim.contract.yaml_file import read_yaml
from hsv_sim.linearize import linearize

from hsv_bringup.cli import CliError, common, paths
from hsv_controller import loops

if TYPE_CHECKING:
    import numpy as np
    from gm_tuner.cascade import CascadeResult

LIVE_TIMEOUT = 60.0  # s
TUNER_NODE = 'gm_tuner'


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        'tune',
        help='tune the gains with guardian maps (offline, or --live via gm_tuner)',
        description="Guardian-map tuning (Liu, Liu, Sun 2014, Fig. 4): each stage's gains set "
        'to the midpoints of their exact guarded intervals until the poles lie in the target '
        'region. Regions: alpha and omega in rad/s, xi the minimum damping ratio.',
    )
    parser.add_argument(
        '--preset',
        default='paper',
        choices=sorted(PRESETS),
        help='stage regions and readings (default %(default)s)',
    )
    parser.add_argument(
        '--regions',
        metavar='FILE',
        help='YAML file {stage: {alpha: .., xi: .., omega: ..}} overriding preset regions '
        f'(stages: {", ".join(loops.LAW.stage_names)})',
    )
    parser.add_argument(
        '--region',
        nargs=2,
        action='append',
        default=[],
        metavar=('STAGE', 'REGION'),
        help="override one stage's region, e.g. --region pitch 'alpha=-0.02, xi=0.1, omega=5'",
    )
    common.add_flight_condition_arguments(parser)
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    parser.add_argument(
        '--out', metavar='FILE', type=paths.output_file, help='write the gains as a parameter file'
    )
    parser.add_argument(
        '--plot',
        metavar='DIR',
        type=paths.output_directory,
        help='write a PNG of the map along each gain',
    )
    parser.add_argument(
        '--live', action='store_true', help='call /gm_tuner/tune on the running system instead'
    )
    common.add_namespace_argument(parser, 'the running system (with --live)')
    parser.set_defaults(func=run)


def read_regions_file(path: str | pathlib.Path) -> dict[str, Region]:
    """{stage: Region} from a YAML file: a map stage -> region (a top-level ``regions:`` key is
    optional), or a ROS 2 parameter file of the gm_tuner node (its ``region_<stage>``
    parameters, read as the node reads them; '' keeps the preset's region)."""
    path = pathlib.Path(path)
    try:
        document = read_yaml(path, 'regions file')
        if is_parameter_document(document):
            parameters = node_parameters(path, TUNER_NODE, what='regions file')
            document = {
                stage: parameters[f'region_{stage}']
                for stage in loops.LAW.stage_names
                if str(parameters.get(f'region_{stage}', '')).strip()
            }
            if not document:
                raise ValueError(
                    f'regions file {path} sets none of the parameters '
                    f'{[f"region_{stage}" for stage in loops.LAW.stage_names]} of node {TUNER_NODE}'
                )
    except ValueError as exc:
        raise CliError(str(exc)) from None
    if isinstance(document, dict) and 'regions' in document:
        document = document['regions']
    if not isinstance(document, dict):
        raise CliError(f'regions file {path}: expected a map of stage -> region')
    regions = {}
    for number, (stage, spec) in enumerate(document.items(), start=1):
        if stage not in loops.LAW.stage_names:  # named by its place: the file may be any file
            raise CliError(
                f'regions file {path}: entry {number} is not a stage (stages: '
                f'{", ".join(loops.LAW.stage_names)})'
            )
        where = f'regions file {path}, stage {stage}'
        try:
            if isinstance(spec, str):
                regions[stage] = parse_region(spec, where=where)
            else:
                regions[stage] = Region.from_mapping(spec, where=where)
        except ValueError as exc:
            raise CliError(str(exc)) from None
    return regions


def chosen_plan(args: argparse.Namespace) -> Preset:
    """The preset with the regions of --regions and --region applied, or CliError."""
    regions = read_regions_file(args.regions) if args.regions else {}
    for stage, text in args.region:
        try:
            regions[stage] = parse_region(text, where=f'--region {stage}')
        except ValueError as exc:
            raise CliError(str(exc)) from None
    try:
        return preset(args.preset).with_regions(regions)
    except ValueError as exc:
        raise CliError(str(exc)) from None


def progress(message: str) -> None:
    print(f'hsv tune: {message}', file=sys.stderr, flush=True)


def format_interval(interval: tuple[float, float]) -> str:
    lo, hi = (
        f'{v:.6g}' if math.isfinite(v) else ('-inf' if i == 0 else '+inf')
        for i, v in enumerate(interval)
    )
    return f'({lo}, {hi})'


def format_poles(poles: np.ndarray) -> str:
    ordered = sorted(poles, key=lambda p: (p.real, abs(p.imag)))
    shown = []
    for pole in ordered:
        if pole.imag < 0:
            continue
        shown.append(f'{pole.real:.4g}' + (f' +/- {pole.imag:.4g}j' if pole.imag > 0 else ''))
    return ', '.join(shown)


def print_report(result: CascadeResult) -> None:
    print(f'preset {result.preset}: {result.description}')
    print(f'upstream gains while tuning: {result.upstream}; total {result.seconds:.2f} s')
    for report in result.stages:
        stage = report.result
        region = stage.region.describe() if stage.region else 'none (gains held fixed)'
        print(f'\nstage {stage.stage}: {stage.model}')
        print(f'  region   {region}   ({report.note})')
        if stage.region is not None:
            state = 'converged' if stage.converged else 'NOT converged'
            print(
                f'  sweeps   {stage.sweeps} ({state}, {stage.accelerated} accelerated); '
                f'poles inside: {stage.inside}'
            )
            if stage.stopped:
                print(f'  stopped  {stage.stopped}')
        print(f'  poles    {format_poles(stage.poles)}')
        if report.final_inside is not None:
            print(f'  with the final gains: inside {report.final_inside}')
        for name, interval in stage.final_intervals.items():
            value = f'{stage.gains[name]:<12.6g}'
            print(f'  {name:<10} = {value} guarded interval {format_interval(interval)}')
        for label, alternative in report.alternatives.items():
            if 'error' in alternative:
                print(f'  {label}: {alternative["error"]}')
            else:
                values = ', '.join(f'{k} = {v:.6g}' for k, v in alternative['gains'].items())
                print(f'  {label}: {values}')
    print('\ngain         tuned        paper       difference')
    for name in PAPER_GAINS.names:
        ours, theirs = result.gains[name], PAPER_GAINS[name]
        difference = f'{100.0 * (ours - theirs) / theirs:+.2f} %' if theirs else ''
        print(f'{name:<12} {ours:<12.6g} {theirs:<11.6g} {difference}')


def write_plots(result: CascadeResult, directory: pathlib.Path) -> list[pathlib.Path]:
    # matplotlib is imported only when plotting: every `hsv` command imports this module.
    from gm_tuner.plot import plot_map_along_gain

    directory = pathlib.Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CliError(f'cannot create plot directory {directory}: {exc.strerror}') from None
    written = []
    for report in result.stages:
        if report.result.region is None:
            continue
        for name in report.stage.gain_names:
            A0, A1 = affine_in_gain(report.stage, report.tuned_at, name)
            path = directory / f'{report.stage.name}_{name}.png'
            plot_map_along_gain(
                A0, A1, report.tuned_at[name], report.result.region, path, gain_name=name
            )
            written.append(path)
    return written


def run_live(args: argparse.Namespace) -> int:
    from hsv_bringup.ros import live

    try:
        success, message = live.call_tune(LIVE_TIMEOUT, args.namespace)
    except live.LiveError as exc:
        raise CliError(str(exc)) from None
    if not success:
        try:
            reason = json.loads(message).get('error', message)
        except (ValueError, AttributeError):
            reason = message
        raise CliError(f'gm_tuner: {reason}')
    report = json.loads(message)
    # The controller's own run status says which gains it flies now: the tuned ones.
    try:
        flying = live.controller_gains(LIVE_TIMEOUT, args.namespace)
    except live.LiveError as exc:
        raise CliError(str(exc)) from None
    differ = sorted(n for n, v in report.get('gains', {}).items() if flying.get(n) != v)
    if differ:
        raise CliError(f'{live.CONTROLLER} does not fly the tuned gains ({", ".join(differ)})')
    progress(f'gains in force on {live.CONTROLLER} (from its run status)')
    print(message if args.json else json.dumps(report, indent=2))
    return 0


def run(args: argparse.Namespace) -> int:
    if args.live:
        return run_live(args)
    plan = chosen_plan(args)
    # The cascade (and the scipy.linalg of its guardian maps) is imported by the run that needs
    # it, not by `hsv tune --live`, which only calls the tuner node, nor by `hsv --help`.
    from gm_tuner.cascade import run_cascade
    from gm_tuner.iteration import InfeasibleRegionError

    point = common.trim_from_args(args)
    progress(f'trim at V {point.speed:g} m/s, h {point.altitude:g} m ({args.variant} model)')
    try:
        result = run_cascade(plan, linearize(point), progress=progress)
    except (InfeasibleRegionError, NotAffineError) as exc:
        raise CliError(str(exc)) from None
    if args.out:
        try:
            save_gains(args.out, result.gains)
        except OSError as exc:
            raise CliError(f'cannot write gains file {args.out}: {exc.strerror}') from None
        progress(f'gains written to {args.out}')
    if args.plot:
        for path in write_plots(result, args.plot):
            progress(f'plot {path}')
    if args.json:
        common.print_json(result.as_dict())
    else:
        print_report(result)
    return 0
