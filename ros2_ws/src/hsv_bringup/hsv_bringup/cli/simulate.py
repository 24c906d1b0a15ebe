"""``hsv simulate``: one offline closed-loop scenario (no ROS) and its step metrics."""

import argparse
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from hsv_controller.gains import Gains
from hsv_controller.scenarios import SCENARIOS, Scenario, scenario
from hsv_controller.simulation import (
    SimulationResult,
    StepMetrics,
    actuator_summary,
    run_metrics,
    simulate,
)

from hsv_bringup import gain_presets
from hsv_bringup.cli import CliError, common, paths

# How each output is shown to the user: (unit, scale from SI).
DISPLAY = {'theta': ('deg', math.degrees), 'h': ('m', float), 'V': ('m/s', float)}
EXIT_STOPPED = 1  # the run left the flight envelope (a result, not a usage error)


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        'simulate',
        help='run a scenario of the paper in closed loop (offline, no ROS)',
        description='Closed-loop simulation of the nonlinear model with the discrete cascaded '
        'controller (100 Hz, actuator limits, anti-windup). Trim on the nominal model, run on '
        'the model with the CL/CD multipliers. Prints overshoot, 2 %% settling time and final '
        'error per commanded output, command and alpha ranges. Exit code 1 if the run left '
        'the flight envelope.',
    )
    parser.add_argument(
        '--scenario',
        default='altitude-velocity',
        help=f'one of {", ".join(sorted(SCENARIOS))} (default %(default)s)',
    )
    common.add_uncertainty_arguments(parser)
    parser.add_argument(
        '--gains',
        default='paper',
        help=f'{", ".join(gain_presets.PRESETS)} or a gains file (ROS 2 parameter YAML; '
        'gains it omits keep the paper values) (default %(default)s)',
    )
    common.add_gains_namespace_argument(parser)
    parser.add_argument(
        '--duration',
        type=common.bounded('offline_duration'),
        help='run length, s (default: the scenario length)',
    )
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    parser.add_argument(
        '--plot', metavar='FILE.png', type=paths.output_file, help='write a figure of the run'
    )
    parser.add_argument(
        '--csv', metavar='FILE', type=paths.output_file, help='write the time histories (SI, rad)'
    )
    parser.set_defaults(func=run)


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    try:
        chosen = scenario(args.scenario)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    if args.duration is not None:
        chosen = chosen.with_duration(args.duration)
    return chosen


def gains_from_args(args: argparse.Namespace) -> Gains:
    try:
        return gain_presets.resolve_gains(args.gains, args.namespace)
    except gain_presets.GainsError as exc:
        raise CliError(str(exc)) from None


def run(args: argparse.Namespace) -> int:
    chosen = scenario_from_args(args)
    uncertainty = common.uncertainty_from_args(args)
    gains = gains_from_args(args)
    result = simulate(chosen, gains=gains, uncertainty=uncertainty)
    metrics = run_metrics(result)
    actuators = actuator_summary(result)
    if args.csv:
        write_csv(args.csv, result)
    if args.plot:
        from hsv_bringup import figures  # matplotlib only when asked for

        figures.plot_run(result, args.plot)
    if args.json:
        common.print_json(summary(args, result, metrics, actuators))
    else:
        print_summary(args, result, metrics, actuators)
    return 0 if result.completed else EXIT_STOPPED


def summary(
    args: argparse.Namespace,
    result: SimulationResult,
    metrics: Mapping[str, StepMetrics],
    actuators: Mapping[str, Any],
) -> dict[str, Any]:
    """The JSON object: metrics keyed by output, SI and radians throughout."""
    final = {name: float(result.state(name)[-1]) for name in DISPLAY} if result.t.size else {}
    return {
        'scenario': result.scenario.name,
        'mode': result.scenario.mode,
        'duration': result.scenario.duration,
        'gains_source': args.gains,
        'gains': result.gains.as_dict(),
        'uncertainty': {'cl': result.uncertainty.cl, 'cd': result.uncertainty.cd},
        'completed': result.completed,
        'stopped': None
        if result.stop is None
        else {'time': result.stop.time, 'reason': result.stop.reason},
        'end_time': float(result.t[-1]) if result.t.size else None,
        'final': final,
        'metrics': {loop: m.as_dict() for loop, m in metrics.items()},
        'actuators': actuators,
    }


def print_summary(
    args: argparse.Namespace,
    result: SimulationResult,
    metrics: Mapping[str, StepMetrics],
    actuators: Mapping[str, Any],
) -> None:
    u = result.uncertainty
    print(
        f'{result.scenario.name}: {result.scenario.description}; gains {args.gains}; '
        f'CL x{u.cl:g}, CD x{u.cd:g}'
    )
    print(f'{"output":12s} {"step":>10s} {"overshoot":>10s} {"settling":>10s} {"final error":>12s}')
    for loop, m in metrics.items():
        unit, scale = DISPLAY[loop]
        settling = '-' if m.settling_s is None else f'{m.settling_s:.2f} s'
        print(
            f'{loop + " (" + unit + ")":12s} {scale(m.step_size):10.4g} '
            f'{m.overshoot_pct:9.2f}% {settling:>10s} {scale(m.final_error):12.4g}'
        )
    de, bc, alpha = (actuators[k] for k in ('delta_e_range', 'beta_c_range', 'alpha_range'))
    print(
        f'delta_e in [{math.degrees(de[0]):.3f}, {math.degrees(de[1]):.3f}] deg '
        f'(peak change {math.degrees(actuators["delta_e_peak_deviation"]):.3f} deg); '
        f'beta_c in [{bc[0]:.4f}, {bc[1]:.4f}]; '
        f'alpha in [{math.degrees(alpha[0]):.3f}, {math.degrees(alpha[1]):.3f}] deg'
    )
    limited = ', '.join(f'{name} {count}' for name, count in actuators['limited_samples'].items())
    print(f'samples clipped by a limit: {limited} (of {result.t.size})')
    if result.stop is not None:  # not completed
        print(f'STOPPED at t = {result.stop.time:.2f} s: {result.stop.reason}')


def write_csv(path: str, result: SimulationResult) -> None:
    names, values = result.table()
    try:
        np.savetxt(path, values, delimiter=',', header=','.join(names), comments='', fmt='%.12g')
    except OSError as exc:
        raise CliError(f'cannot write {path}: {exc.strerror}') from None
