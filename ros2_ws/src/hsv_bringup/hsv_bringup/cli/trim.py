"""``hsv trim``: the trim point, the linear models and the open-loop roots beside the paper's."""

import argparse
import math

import numpy as np
from hsv_sim.dynamics import INPUT_NAMES, STATE_NAMES
from hsv_sim.linearize import LinearModel, linearize, modal_properties
from hsv_sim.trim import TrimPoint

from hsv_bringup.cli import common
from hsv_bringup.root_matching import match_roots, relative_difference
from hsv_sim import paper_values


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        'trim',
        help='trim and linearize the vehicle at a flight condition',
        description='Level trim, 5- and 7-state linear models and open-loop roots (docs/model.md), '
        'with the published values of Liu, Liu, Sun 2014 beside ours.',
    )
    common.add_flight_condition_arguments(parser)
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    point = common.trim_from_args(args)
    linear = linearize(point)
    eig5 = np.linalg.eigvals(linear.A5)
    eig7 = np.linalg.eigvals(linear.A7)
    at_paper_condition = (
        args.velocity == paper_values.FLIGHT_CONDITION['speed']
        and args.altitude == paper_values.FLIGHT_CONDITION['altitude']
        and args.variant == 'paper'
    )
    if args.json:
        common.print_json(
            {
                'velocity': point.speed,
                'altitude': point.altitude,
                'variant': args.variant,
                'alpha': point.alpha,
                'delta_e': point.delta_e,
                'beta_c': point.beta,
                'theta': point.theta,
                'residual': point.residual().tolist(),
                'A5': linear.A5.tolist(),
                'B5': linear.B5.tolist(),
                'A7': linear.A7.tolist(),
                'B7': linear.B7.tolist(),
                'eigenvalues5': common.complex_pairs(eig5),
                'eigenvalues7': common.complex_pairs(eig7),
                'states5': list(STATE_NAMES[:5]),
                'inputs5': ['beta', 'delta_e'],
                'states7': list(STATE_NAMES),
                'inputs7': list(INPUT_NAMES),
                'paper': {
                    **paper_values.TRIM,
                    'eigenvalues5': common.complex_pairs(paper_values.OPEN_LOOP_ROOTS),
                }
                if at_paper_condition
                else None,
            }
        )
        return 0
    print_report(args, point, linear, eig5, eig7, at_paper_condition)
    return 0


def print_report(
    args: argparse.Namespace,
    point: TrimPoint,
    linear: LinearModel,
    eig5: np.ndarray,
    eig7: np.ndarray,
    at_paper_condition: bool,
) -> None:
    np.set_printoptions(precision=6, linewidth=120, suppress=False)
    print(f'Trim at V0 = {point.speed:g} m/s, h0 = {point.altitude:g} m, model {args.variant!r}')
    print(f'{"":10s} {"ours (deg)":>12s} {"ours (rad)":>14s} {"paper (deg)":>12s} {"diff":>10s}')
    for name, ours in (('alpha', point.alpha), ('delta_e', point.delta_e)):
        theirs = paper_values.TRIM[name] if at_paper_condition else None
        print(
            f'{name:10s} {math.degrees(ours):12.5f} {ours:14.8f}'
            + (
                f' {math.degrees(theirs):12.3f} {math.degrees(ours - theirs):+10.5f}'
                if theirs is not None
                else ''
            )
        )
    theirs = paper_values.TRIM['beta_c'] if at_paper_condition else None
    print(
        f'{"beta_c":10s} {"":12s} {point.beta:14.8f}'
        + (f' {theirs:12.3f} {point.beta - theirs:+10.5f}' if theirs is not None else '')
    )
    print(f"trim residual |x'| max = {np.max(np.abs(point.residual())):.3e}")
    print('\n5-state model X = [V, alpha, q, h, theta], U = [beta, delta_e] (SI, rad)')
    print('A5 =')
    print(linear.A5)
    print('B5 =')
    print(linear.B5)
    print('\n7-state model X = [V, alpha, q, h, theta, beta, beta_dot], U = [delta_e, beta_c]')
    print('A7 =')
    print(linear.A7)
    print('B7 =')
    print(linear.B7)
    print_roots('Open-loop roots, 5-state', eig5, at_paper_condition)
    print_roots('Open-loop roots, 7-state (with engine)', eig7, at_paper_condition)


def print_roots(title: str, eigenvalues: np.ndarray, at_paper_condition: bool) -> None:
    print(f'\n{title}')
    print(f'{"root":>28s} {"damping":>9s} {"wn (rad/s)":>11s} {"paper":>28s} {"rel. diff":>9s}')
    published = paper_values.OPEN_LOOP_ROOTS if at_paper_condition else ()
    pairs = sorted(
        match_roots(eigenvalues, published), key=lambda pair: (pair[0].real, pair[0].imag)
    )
    damping, frequency = modal_properties([ours for ours, _ in pairs])
    for (ours, theirs), zeta, wn in zip(pairs, damping, frequency, strict=True):
        line = f'{format_complex(ours):>28s} {zeta:9.4f} {wn:11.6f}'
        if theirs is not None:
            line += f' {format_complex(theirs):>28s} {relative_difference(ours, theirs):9.2%}'
        elif abs(ours) < 1e-9:
            line += f' {"(structural zero)":>28s}'
        print(line)


def format_complex(value: complex) -> str:
    value = complex(value)
    if abs(value.imag) < 1e-12:
        return f'{value.real:.6g}'
    return f'{value.real:.6g} {"+" if value.imag >= 0 else "-"} {abs(value.imag):.6g}j'
