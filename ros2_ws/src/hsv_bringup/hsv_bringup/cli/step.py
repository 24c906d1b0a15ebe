"""``hsv step``: publish a setpoint, relative to the current one or absolute."""

import argparse
import math
import re

from hsv_sim.contract.interface import qualified

from hsv_bringup.cli import CliError, common
from hsv_controller import loops


def loop_table(law: loops.LawDefinition = loops.LAW) -> dict[str, loops.Loop]:
    """The loops of ``law`` by display name ('pitch', 'altitude', 'velocity' for the paper's)."""
    return {loop.label: loop for loop in law.loops}


_VALUE = re.compile(
    r'^(?P<sign>[+-]?)(?P<number>\d+(\.\d*)?|\.\d+)(e[+-]?\d+)?(?P<unit>[a-zA-Z/]+)?$'
)


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        'step',
        help='send a step command (pitch 2deg | altitude +50 | velocity +30)',
        description='Publish a setpoint on [/NAME]/hsv/cmd/<loop>. The value is a step relative to '
        'the current setpoint (read from the controller, else the trim); with --absolute, or '
        'written "=VALUE", it is the absolute setpoint. Pitch values are degrees unless '
        'suffixed rad; altitude m, velocity m/s.',
    )
    parser.add_argument('loop', choices=sorted(loop_table()))
    parser.add_argument('value', help='e.g. 2deg, +50, -30, =33600')
    parser.add_argument('--absolute', action='store_true', help='the value is absolute')
    parser.add_argument(
        '--timeout', type=common.bounded('wait'), default=10.0, help='s to wait for the graph'
    )
    parser.add_argument(
        '--wait-for',
        action='append',
        default=[],
        metavar='NODE',
        help='also wait until NODE (e.g. hsv_recorder) subscribes to the topic and is matched, '
        'so that it gets the one message; repeatable',
    )
    common.add_namespace_argument(parser, 'the vehicle to command')
    parser.set_defaults(func=run)


def parse_value(
    loop: str, text: str, absolute: bool, law: loops.LawDefinition = loops.LAW
) -> tuple[float, bool]:
    """(value in SI/rad, is_relative) from the user's text; CliError if malformed."""
    text = text.strip().replace(' ', '')
    if text.startswith('='):
        absolute, text = True, text[1:]
    match = _VALUE.match(text)
    if not match:
        raise CliError(f'cannot read {text!r} as a {loop} value (examples: 2deg, +50, =33600)')
    definition = loop_table(law)[loop]
    number = float(text[: len(text) - len(match.group('unit') or '')])
    if not math.isfinite(number):
        raise CliError(f'{loop} value must be finite, not {text!r}')
    suffix = match.group('unit')
    if suffix == definition.unit:  # SI
        factor = 1.0
    elif suffix in (None, definition.display_unit):
        factor = definition.display_factor
    else:
        units = sorted({definition.display_unit, definition.unit})
        raise CliError(f'{loop} values are in {" or ".join(units)}, not {suffix}')
    return number * factor, not absolute


def run(args: argparse.Namespace) -> int:
    value, relative = parse_value(args.loop, args.value, args.absolute)
    definition = loop_table()[args.loop]
    topic, unit, factor = definition.topic, definition.display_unit, definition.display_factor
    from hsv_bringup.ros import live

    try:
        sent, base = live.publish_setpoint(
            definition.name,
            topic,
            value,
            relative,
            args.timeout,
            args.wait_for,
            args.namespace,
        )
    except live.LiveError as exc:
        raise CliError(str(exc)) from None
    shown = sent / factor if factor != 1.0 else sent
    how = (
        f'{base / factor if factor != 1.0 else base:.6g} {unit} + step' if relative else 'absolute'
    )
    print(f'sent {qualified(topic, args.namespace)} data={sent!r} ({shown:.6g} {unit}; {how})')
    return 0
