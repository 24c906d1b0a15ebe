"""``hsv maneuver``: a maneuver across the envelope with fixed gains and with a schedule.

Flies ``--scenario`` (a shipped maneuver, default ``envelope-transit``, or a maneuver file;
docs/scenarios.md) offline with fixed gains (``--fixed``: the nominal cascade design of
``--preset``, the paper's gains, or a gains file) and, with ``--schedule`` (a file of
``hsv schedule``), with the schedule; each with and without reference shaping. With ``--ros``
also through the lockstep ROS nodes, each run recorded to a bag, and compares them with the
offline runs. Every run flies the maneuver's plant (its ``thrust`` law), or ``--thrust``'s.
The schedule's frozen-time poles are held to the regions its cells achieved (the regions file
``hsv schedule`` writes beside the schedule), the fixed gains' to ``--preset``'s. Writes
``maneuver.json`` and PNG figures to ``--out``.
"""

import argparse
import math
import pathlib
import sys

import numpy as np
from hsv_sim.vehicle import THRUST_LAWS

from hsv_bringup.cli import CliError, common, paths
from hsv_bringup.cli.envelope import nominal_design, preset_from_args


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        'maneuver',
        help='fly a maneuver across the envelope with fixed gains and with a schedule',
        description='A maneuver (default envelope-transit: V +1000 m/s, then h +3 km) offline '
        'and, with --ros, through the lockstep nodes (recorded), with fixed gains and the '
        'schedule, each with and without reference shaping; tracking errors, time at the '
        'actuator limits, throttle swing, frozen-time poles against the regions.',
    )
    parser.add_argument(
        '--scenario',
        default='envelope-transit',
        type=common.scenario_name,
        metavar='NAME|FILE',
        help='a shipped maneuver (envelope-transit, envelope-corner, envelope-tour) or a '
        'maneuver file (YAML, docs/scenarios.md) (default %(default)s)',
    )
    parser.add_argument(
        '--fixed',
        default='nominal',
        metavar='nominal|paper|tuned|tuned-integral|FILE',
        help='the fixed gains: the nominal cascade design of --preset, a gain set of hsv '
        'simulate --gains, or a gains file (default %(default)s)',
    )
    parser.add_argument(
        '--schedule',
        default='default',
        metavar='NAME|FILE|none',
        help="schedule: 'default' (shipped, docs/scheduling.md), a file, or 'none' (fixed gains "
        'only) (default %(default)s)',
    )
    parser.add_argument(
        '--thrust',
        choices=THRUST_LAWS,
        default='',
        help="the plant's thrust law (docs/model.md), replacing the maneuver's (default: the "
        "maneuver's thrust, else paper)",
    )
    parser.add_argument('--preset', default='cascade', help='tuner preset (default %(default)s)')
    parser.add_argument('--ros', action='store_true', help='also fly through the ROS nodes')
    parser.add_argument(
        '--duration',
        type=common.bounded('offline_duration'),
        default=None,
        help='shorten the maneuver, s',
    )
    parser.add_argument(
        '--out',
        default='maneuver',
        type=paths.output_directory,
        help='output directory (default %(default)s)',
    )
    parser.set_defaults(func=run)


def progress(message: str) -> None:
    print(f'hsv maneuver: {message}', file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    from hsv_controller.controller import ActuatorLimits
    from hsv_controller.scenarios import scenario as named_scenario
    from hsv_sim.trim_map import trim_map

    from hsv_bringup import gain_presets, maneuver

    if args.thrust:  # the maneuver on another plant: its target path in that plant's envelope
        try:
            named_scenario(args.scenario, args.thrust)
        except ValueError as exc:
            raise CliError(str(exc)) from None
    args.schedule = common.schedule_path(args.schedule)
    schedule = common.load_schedule_file(args.schedule) if args.schedule else None
    regions = common.schedule_regions(args.schedule) if args.schedule else None
    if regions is not None:
        try:
            maneuver.regions_preset(regions, preset_from_args(args))
        except ValueError as exc:
            raise CliError(f'{args.schedule}: {exc}') from None
    if args.ros:
        bags = [f'{args.out}/bag_{label}' for label in maneuver.labels(schedule is not None)]
        existing = [p for p in bags if pathlib.Path(p).exists()]
        if existing:
            raise CliError(f'bag directory {existing[0]} exists; choose another --out')
    chosen = preset_from_args(args)
    if args.fixed == 'nominal':
        nominal = nominal_design(chosen)
    else:
        try:
            nominal = gain_presets.resolve_gains(args.fixed, '/')
        except gain_presets.GainsError as exc:
            raise CliError(str(exc)) from None
    grid = trim_map(
        np.arange(2500.0, 7001.0, 500.0),
        np.arange(26000.0, 44001.0, 2000.0),
        ActuatorLimits().delta_e,
    )
    # The ROS runs come last: another run in the domain is refused before the offline work
    # (each run then holds the vehicle itself).
    claim = common.claim_domain(args, 'hsv maneuver', vehicle=False) if args.ros else None
    try:
        report = maneuver.run_maneuver(
            schedule,
            nominal,
            chosen,
            args.out,
            schedule_file=args.schedule,
            ros=args.ros,
            progress=progress,
            trim_map=grid,
            duration=args.duration or None,
            scenario=args.scenario,
            thrust=args.thrust,
            regions=regions,
        )
    finally:
        if claim is not None:
            claim.release()
    print(f'{report["scenario"]}: {report["description"]}')
    print(
        f'plant: {report["thrust"]} thrust law; frozen-time regions: fixed gains {chosen.name}, '
        f'schedule {report["schedule_regions"]}'
    )
    for label, metrics in report['offline'].items():
        frozen = metrics['frozen_time']
        stop = metrics['stop']
        print(
            f'{label:16s} offline: completed {metrics["completed"]}'
            + (f' (stopped at {stop["time"]:g} s: {stop["reason"]})' if stop else '')
            + f'; max |e_h| {metrics["tracking"]["h"]["max_abs_error"]:.3g} m, max |e_V| '
            f'{metrics["tracking"]["V"]["max_abs_error"]:.3g} m/s (from the target '
            f'{metrics["tracking"]["h"]["max_abs_target_error"]:.3g} m, '
            f'{metrics["tracking"]["V"]["max_abs_target_error"]:.3g} m/s); elevator rate limit '
            f'{metrics["time_at_limits_s"]["delta_e_rate"]:g} s; throttle '
            f'{metrics["throttle"]["range"][0]:.3g}..{metrics["throttle"]["range"][1]:.3g}, '
            f'swing within 1 s {metrics["throttle"]["max_swing_per_window"]:.3g}; frozen-time '
            f'poles outside their regions {frozen["time_outside_s"]:g} s (first at '
            f'{frozen["first_outside_s"]}, stages {frozen["stages_outside"]}), max Re '
            f'{frozen.get("max_real_part", math.nan):.3g} rad/s, unstable '
            f'{frozen.get("time_unstable_s", 0.0):g} s (first at '
            f'{frozen.get("first_unstable_s")}); at limits {metrics["time_at_limits_s"]}'
        )
    for label, ros in report.get('ros', {}).items():
        print(
            f'{label:16s} ROS lockstep: completed {ros["completed"]}, samples {ros["samples"]}, '
            f'max state difference to offline {ros["max_state_difference"]:.3g}, command '
            f'{ros["max_command_difference"]:.3g}; bag {ros["bag"]}'
        )
    print(f'wrote {args.out}/maneuver.json and {", ".join(report["figures"])}')
    return 0
