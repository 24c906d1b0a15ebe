"""``hsv maneuver``: the envelope-transit maneuver with fixed gains and with a schedule.

Flies scenario ``envelope-transit`` (docs/scenarios.md) offline with the nominal cascade design
held fixed and with the schedule of ``--schedule`` (a file of ``hsv schedule``); with
``--ros`` also through the lockstep ROS nodes, each run recorded to a bag, and compares them
with the offline runs. Writes ``maneuver.json`` and PNG figures to ``--out``.
"""

import pathlib
import sys

import numpy as np

from hsv_bringup.cli import CliError, common, paths
from hsv_bringup.cli.envelope import nominal_design, preset_from_args


def add_parser(subparsers):
    parser = subparsers.add_parser(
        'maneuver',
        help='fly the maneuver across the envelope with fixed gains and with a schedule',
        description='Scenario envelope-transit (V +1000 m/s, then h +3 km) offline and, with '
        '--ros, through the lockstep nodes (recorded); tracking errors, time at the actuator '
        'limits, frozen-time poles against the regions.',
    )
    parser.add_argument(
        '--schedule',
        default='default',
        metavar='NAME|FILE',
        help="schedule: 'default' (shipped, docs/scheduling.md) or a file (default %(default)s)",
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


def progress(message):
    print(f'hsv maneuver: {message}', file=sys.stderr, flush=True)


def run(args):
    from hsv_controller.controller import ActuatorLimits
    from hsv_sim.trim_map import trim_map

    from hsv_bringup import maneuver

    args.schedule = common.schedule_path(args.schedule)
    schedule = common.load_schedule_file(args.schedule)
    if args.ros:
        existing = [
            p
            for p in (f'{args.out}/bag_fixed', f'{args.out}/bag_scheduled')
            if pathlib.Path(p).exists()
        ]
        if existing:
            raise CliError(f'bag directory {existing[0]} exists; choose another --out')
    chosen = preset_from_args(args)
    nominal = nominal_design(chosen)
    grid = trim_map(
        np.arange(4000.0, 6001.0, 250.0),
        np.arange(31000.0, 39001.0, 1000.0),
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
        )
    finally:
        if claim is not None:
            claim.release()
    for label, metrics in report['offline'].items():
        frozen = metrics['frozen_time']
        print(
            f'{label:9s} offline: completed {metrics["completed"]}; max |e_h| '
            f'{metrics["tracking"]["h"]["max_abs_error"]:.3g} m, max |e_V| '
            f'{metrics["tracking"]["V"]["max_abs_error"]:.3g} m/s; frozen-time poles outside '
            f'their regions {frozen["time_outside_s"]:g} s (first at {frozen["first_outside_s"]}, '
            f'stages {frozen["stages_outside"]}); at limits {metrics["time_at_limits_s"]}'
        )
    for label, ros in report.get('ros', {}).items():
        print(
            f'{label:9s} ROS lockstep: completed {ros["completed"]}, samples {ros["samples"]}, '
            f'max state difference to offline {ros["max_state_difference"]:.3g}, command '
            f'{ros["max_command_difference"]:.3g}; bag {ros["bag"]}'
        )
    print(f'wrote {args.out}/maneuver.json and {", ".join(report["figures"])}')
    return 0
