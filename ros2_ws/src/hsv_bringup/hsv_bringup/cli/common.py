"""Arguments and helpers shared by the subcommands of ``hsv``."""

import argparse
import json
import math
import pathlib
import sys
from collections.abc import Callable, Iterable, Sequence

from hsv_controller.gains import PAPER_GAINS, Gains, load_gains
from hsv_controller.schedule import Schedule
from hsv_sim.contract.interface import check_namespace
from hsv_sim.dynamics import Model
from hsv_sim.trim import TrimError, TrimPoint, trim
from hsv_sim.vehicle import VARIANTS, Uncertainty, model_options

from hsv_bringup.cli import CliError
from hsv_bringup.ros import domains
from hsv_bringup.ros.domains import DomainClaim
from hsv_sim import ranges


def finite_float(text: str) -> float:
    """argparse type: a finite float (rejects nan and inf with a clear message)."""
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f'{text!r} is not a number') from None
    if not math.isfinite(value):
        raise ValueError(f'{text!r} is not a finite number')
    return value


finite_float.__name__ = 'finite number'


def bounded(quantity: str) -> Callable[[str], float]:
    """argparse type: a number within the range of ``quantity`` (hsv_sim.ranges.RANGES)."""
    allowed = ranges.RANGES[quantity]

    def parse(text: str) -> float:
        try:
            value = int(text) if allowed.integer else finite_float(text)
        except ValueError:
            kind = 'a whole number' if allowed.integer else 'a finite number'
            raise argparse.ArgumentTypeError(f'{text!r} is not {kind}') from None
        if not allowed.contains(value):
            why = f' ({allowed.why})' if allowed.why else ''
            raise argparse.ArgumentTypeError(f'must be in {allowed.describe()}, not {text}{why}')
        return value

    parse.__name__ = quantity
    return parse


def scenario_name(text: str) -> str:
    """argparse type: a scenario name or a maneuver file (checked whole: a bad file is a
    one-line error before anything flies); a file is returned as its absolute path."""
    import pathlib

    from hsv_controller.scenarios import is_file, scenario

    try:
        scenario(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return str(pathlib.Path(text).resolve()) if is_file(text) else text


scenario_name.__name__ = 'scenario'


def ros_namespace(text: str) -> str:
    """argparse type: a ROS namespace (``a``, ``/fleet/b``), returned as ``/a``."""
    try:
        return check_namespace(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


ros_namespace.__name__ = 'ROS namespace'


def add_namespace_argument(parser: argparse.ArgumentParser, what: str = 'the run') -> None:
    parser.add_argument(
        '--namespace',
        type=ros_namespace,
        default='',
        metavar='NAME',
        help=f'ROS namespace of {what} (topics /NAME/hsv/..., services /NAME/hsv_plant/...; '
        'default: none)',
    )


def domain_argument(text: str) -> int | str:
    """argparse type: a ROS domain id or ``auto`` (hsv_bringup.ros.domains)."""
    try:
        return domains.parse_domain(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


domain_argument.__name__ = 'ROS domain'


def add_domain_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        '--domain',
        type=domain_argument,
        default=None,
        metavar='ID|auto',
        help='ROS domain of the run (default: ROS_DOMAIN_ID); the launch refuses (exit code '
        f'{domains.EXIT_IN_USE}) if another run is seen there in its namespace; auto: a free '
        'domain, ROS_DOMAIN_ID if it is free',
    )


def claim_domain(
    args: argparse.Namespace,
    command: str,
    names: Sequence[str] = domains.RUN_NODES,
    vehicle: bool = True,
) -> DomainClaim:
    """The domain of a launching command (``args.domain``, ``args.namespace``), checked and
    held (hsv_bringup.ros.domains.claim, ``names`` and ``vehicle`` as there); a CliError with exit
    code EXIT_IN_USE if another run uses it. Says first where the launch moved, if it did."""
    try:
        claim = domains.claim(
            getattr(args, 'domain', None),
            getattr(args, 'namespace', None) or '',
            names,
            vehicle=vehicle,
        )
    except domains.DomainInUse as exc:
        raise CliError(str(exc), exit_code=domains.EXIT_IN_USE) from None
    moved = claim.line(command)
    if moved:
        print(moved, file=sys.stderr, flush=True)
    return claim


def add_flight_condition_arguments(
    parser: argparse.ArgumentParser, speed: float = 4500.0, altitude: float = 33500.0
) -> None:
    parser.add_argument(
        '--velocity',
        type=bounded('speed'),
        default=speed,
        help='trim speed V0, m/s (default %(default)s)',
    )
    parser.add_argument(
        '--altitude',
        type=bounded('altitude'),
        default=altitude,
        help='trim altitude h0, m (default %(default)s)',
    )
    parser.add_argument(
        '--variant',
        default='paper',
        help=f'model variant: {", ".join(sorted(VARIANTS))} (default %(default)s)',
    )


def add_uncertainty_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        '--cl-scale', type=bounded('multiplier'), default=1.0, help='multiplier on CL (default 1)'
    )
    parser.add_argument(
        '--cd-scale', type=bounded('multiplier'), default=1.0, help='multiplier on CD (default 1)'
    )


def nominal_model(args: argparse.Namespace) -> Model:
    """The nominal model of the chosen variant, or CliError."""
    try:
        return Model(options=model_options(args.variant))
    except ValueError as exc:
        raise CliError(str(exc)) from None


def uncertainty_from_args(args: argparse.Namespace) -> Uncertainty:
    try:
        return Uncertainty(cl=args.cl_scale, cd=args.cd_scale)
    except ValueError as exc:
        raise CliError(str(exc)) from None


def trim_from_args(args: argparse.Namespace) -> TrimPoint:
    """Trim of the nominal model at the flight condition of ``args``, or CliError."""
    try:
        return trim(args.velocity, args.altitude, nominal_model(args))
    except TrimError as exc:
        raise CliError(str(exc)) from None


def add_gains_namespace_argument(parser: argparse.ArgumentParser) -> None:
    """``--namespace`` of an offline command that reads a gains file: the file is read as the
    controller node in that namespace reads it (hsv_sim.contract.params_file)."""
    parser.add_argument(
        '--namespace',
        default='/',
        help='read the gains file as the controller node in this namespace does (entries '
        'such as /NS/hsv_controller; default the root)',
    )


def gains_from_file(path: str, namespace: str = '/') -> Gains:
    """The gains that the controller node in ``namespace`` takes from the parameter file
    ``path`` (those it omits at the paper's values), or CliError saying why not."""
    try:
        return load_gains(path, base=PAPER_GAINS, namespace=namespace)
    except ValueError as exc:
        raise CliError(str(exc)) from None


def complex_pairs(values: Iterable[complex]) -> list[list[float]]:
    """[[re, im], ...] for JSON."""
    return [[float(complex(v).real), float(complex(v).imag)] for v in values]


def print_json(obj: object) -> None:
    print(json.dumps(obj, indent=2, sort_keys=True))


def schedule_path(text: str) -> str:
    """The schedule file of ``--schedule``: a shipped schedule's name (``default``) or a path;
    '' for ``none`` (no schedule: the fixed gains)."""
    from hsv_bringup.ros import config_files

    if text == 'none':
        return ''
    if text and text in config_files.schedule_names():
        return str(config_files.schedule_file(text))
    return text


def schedule_regions(path: str | pathlib.Path) -> dict | None:
    """The regions the schedule of file ``path`` achieved: the document ``hsv schedule``
    writes beside it (``<stem>_regions.json``: schedule.yaml's schedule_regions.json, the
    shipped schedule_default.yaml's schedule_default_regions.json), None if there is none;
    CliError if it is unreadable."""
    path = pathlib.Path(path)
    regions = path.with_name(f'{path.stem}_regions.json')
    if not regions.is_file():
        return None
    try:
        document = json.loads(regions.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CliError(f'cannot read the schedule regions {regions}: {exc}') from None
    if not isinstance(document, dict) or not {'speeds', 'altitudes', 'regions'} <= set(document):
        raise CliError(f'{regions}: not a schedule regions document (speeds, altitudes, regions)')
    return document


def load_schedule_file(path: str | pathlib.Path, namespace: str = '/') -> Schedule:
    """The gain schedule of a parameter file (docs/scheduling.md) as the controller node in
    ``namespace`` reads it, or CliError with the reason."""
    from hsv_controller.schedule import ScheduleError, load_schedule

    try:
        return load_schedule(path, namespace)
    except ScheduleError as exc:
        raise CliError(str(exc)) from None
