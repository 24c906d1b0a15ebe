"""``hsv up``: start the nodes as separate processes, show their health, stop them cleanly."""

import argparse
import dataclasses
from typing import TYPE_CHECKING

from hsv_controller.scenarios import SCENARIOS

from hsv_bringup.cli import CliError, common, paths
from hsv_bringup.ros import domains, stopping

if TYPE_CHECKING:
    from hsv_bringup.ros import session

# The run's session (hsv_bringup.ros.session) imports rclpy: imported by the functions that
# start a run, so that building the parser (every `hsv --help`) does not load it.

EXIT_STOPPED = 3


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        'up',
        help='run the plant, controller (and tuner, recorder) nodes',
        description='Start hsv_plant, hsv_controller and optionally gm_tuner and hsv_recorder '
        'as separate processes over DDS; print their health; stop them all on Ctrl-C or at '
        'the end of the scenario. Set ROS_DOMAIN_ID to keep runs apart.',
    )
    timing = parser.add_mutually_exclusive_group()
    timing.add_argument(
        '--lockstep',
        dest='time_mode',
        action='store_const',
        const='lockstep',
        help='the plant waits for each command (default; as fast as the machine allows)',
    )
    timing.add_argument(
        '--realtime',
        dest='time_mode',
        action='store_const',
        const='realtime',
        help='the plant advances on a wall-clock timer, holding the last command',
    )
    parser.set_defaults(time_mode='lockstep')
    parser.add_argument(
        '--rtf', type=common.bounded('real_time_factor'), default=1.0, help='real-time factor'
    )
    parser.add_argument(
        '--max-rtf',
        type=common.bounded('max_real_time_factor'),
        default=None,
        help='lockstep: never faster than this many times real time (default 0: no limit; '
        'a recorded run too is recorded whole at full speed)',
    )
    parser.add_argument('--tune', action='store_true', help='tune with /gm_tuner/tune first')
    parser.add_argument(
        '--scenario',
        type=common.scenario_name,
        metavar='NAME|FILE',
        help=f'setpoint scenario: one of {", ".join(sorted(SCENARIOS))}, or a maneuver file '
        '(YAML, docs/scenarios.md)',
    )
    parser.add_argument(
        '--duration',
        type=common.bounded('run_duration'),
        default=0.0,
        help='simulated seconds (default: the scenario, else until Ctrl-C)',
    )
    parser.add_argument(
        '--gains',
        metavar='FILE',
        default='',
        help='controller gains: a ROS 2 parameter file (node hsv_controller, /**, ...)',
    )
    parser.add_argument(
        '--schedule',
        metavar='NAME|FILE|none',
        default='',
        help="gain schedule: 'default' (the default envelope's, shipped), a parameter file "
        "of hsv schedule (docs/scheduling.md), or 'none' (default: the fixed gains)",
    )
    parser.add_argument(
        '--record', metavar='DIR', type=paths.new_bag_directory, help='record a bag into DIR'
    )
    parser.add_argument(
        '--csv', metavar='FILE', type=paths.output_file, help='write the received trajectory (CSV)'
    )
    parser.add_argument(
        '--foxglove',
        action='store_true',
        help='also start hsv_foxglove: the run live in Foxglove at ws://ADDRESS:PORT',
    )
    parser.add_argument(
        '--foxglove-port',
        type=common.bounded('port'),
        default=8765,
        help='port of the Foxglove WebSocket',
    )
    parser.add_argument(
        '--foxglove-address',
        default='127.0.0.1',
        help='interface of the Foxglove WebSocket (default this machine only; 0.0.0.0 serves '
        'every network the machine is on: anyone there can step and retune the vehicle)',
    )
    parser.add_argument('--json', action='store_true', help='print the metrics as JSON')
    parser.add_argument(
        '--log-dir', type=paths.output_directory, help='node logs (default: a temporary dir)'
    )
    common.add_namespace_argument(parser, 'the vehicle (its nodes, topics and services)')
    common.add_domain_argument(parser)
    common.add_flight_condition_arguments(parser)
    common.add_uncertainty_arguments(parser)
    parser.set_defaults(func=run)


def config_from_args(args: argparse.Namespace) -> 'session.RunConfig':
    from hsv_bringup.ros import session

    common.nominal_model(args)
    common.trim_from_args(args)
    if args.gains:
        # The controller node reads the file itself (--params-file); read it here first, the
        # same way (as the controller of --namespace), so that a bad file is a one-line error
        # before any node starts.
        common.gains_from_file(args.gains, args.namespace or '/')
    return session.RunConfig(
        time_mode=args.time_mode,
        real_time_factor=args.rtf,
        scenario=args.scenario or '',
        duration=args.duration,
        tune=args.tune,
        gains_file=args.gains,
        schedule_file=common.schedule_path(getattr(args, 'schedule', '')),
        record=args.record or '',
        velocity=args.velocity,
        altitude=args.altitude,
        variant=args.variant,
        uncertainty=common.uncertainty_from_args(args),
        log_dir=args.log_dir or '',
        max_real_time_factor=args.max_rtf,
        with_tuner=args.foxglove,  # Foxglove users call the tuner's service
        foxglove=args.foxglove,
        foxglove_address=args.foxglove_address,
        foxglove_port=args.foxglove_port,
        namespace=args.namespace,
        # The launcher keeps the trajectory only where it is used: metrics or the CSV file.
        collect=bool(args.scenario or getattr(args, 'csv', None)),
    )


def run(args: argparse.Namespace) -> int:
    config = config_from_args(args)
    if config.schedule_file:
        common.load_schedule_file(config.schedule_file, config.namespace or '/')
    claim = common.claim_domain(args, 'hsv up')
    outcome = run_and_report(config, args, claim)
    return exit_code(outcome)


def exit_code(outcome: 'session.RunOutcome') -> int:
    """0: the run completed; 128 + N: stopped by signal N (the nodes stopped with it);
    EXIT_STOPPED: it ended early for another reason (said on the last line)."""
    if outcome.completed:
        return 0
    signalled = stopping.received()
    return signalled.exit_code if signalled else EXIT_STOPPED


def run_and_report(
    config: 'session.RunConfig', args: argparse.Namespace, claim: domains.DomainClaim
) -> 'session.RunOutcome':
    """Run the graph in the domain of ``claim`` (released at the end); print the step metrics
    of a scenario run; write the CSV if asked."""
    from hsv_bringup.ros import session

    try:
        outcome = session.run_graph(config, claim)
    except session.LaunchError as exc:
        raise CliError(str(exc)) from None
    if getattr(args, 'csv', None):
        try:
            session.write_trajectory_csv(args.csv, outcome)
        except OSError as exc:
            raise CliError(f'cannot write {args.csv}: {exc.strerror}') from None
    if config.scenario and outcome.t.size:
        from hsv_controller.simulation import actuator_summary, run_metrics

        from hsv_bringup.cli import simulate

        result = session.outcome_result(outcome, config.scenario)
        result = dataclasses.replace(result, uncertainty=config.uncertainty)
        metrics = run_metrics(result)
        report_args = dataclasses.make_dataclass('A', ['gains'])(
            'tuned (service)' if config.tune else (config.gains_file or 'node defaults (paper)')
        )
        if getattr(args, 'json', False):
            summary = simulate.summary(report_args, result, metrics, actuator_summary(result))
            summary['tune_report'] = outcome.tune_report
            common.print_json(summary)
        else:
            simulate.print_summary(report_args, result, metrics, actuator_summary(result))
    if not outcome.completed:
        print(f'hsv up: run ended: {outcome.reason}')
    return outcome
