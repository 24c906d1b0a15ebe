"""``hsv replay BAG``: republish a recorded bag (see :mod:`hsv_sim.ros.replay_node`).

    hsv replay BAG [--rate R] [--start S] [--loop] [--topics T ...] [--setpoints-only]

Runs the ``hsv_replay`` node in this process until the bag has been played (or Ctrl-C).
"""

from __future__ import annotations

import argparse
import pathlib
import threading
from typing import TYPE_CHECKING

from hsv_bringup.cli import CliError, common
from hsv_bringup.cli.bag import open_bag
from hsv_bringup.cli.common import add_namespace_argument, bounded
from hsv_bringup.ros import stopping
from hsv_controller import loops

if TYPE_CHECKING:
    from hsv_bag.reader import BagReader
    from rclpy.parameter import Parameter


def run_replay(args: argparse.Namespace) -> int:
    if args.setpoints_only and (args.rate != 1.0 or args.loop):
        raise CliError('--setpoints-only follows the live /clock: --rate and --loop do not apply')
    # A bad bag is an error before anything starts; the node itself warns of what is lost.
    reader = open_bag(args.bag, warn_incomplete=False)
    from rclpy.parameter import Parameter

    overrides = [
        Parameter('bag', value=str(args.bag)),
        Parameter('rate', value=float(args.rate)),
        Parameter('start', value=float(args.start)),
        Parameter('loop', value=bool(args.loop)),
        Parameter('topics', value=list(args.topics or [''])),
        Parameter('setpoints_only', value=bool(args.setpoints_only)),
        Parameter('setpoints', value=list(loops.LAW.setpoint_names)),  # the law's topics
        Parameter('wait_for_subscribers', value=int(args.wait_for_subscribers)),
    ]
    # Another replay of this vehicle, or (replaying states) its live plant: a clash.
    clashes = ('hsv_replay',) if args.setpoints_only else ('hsv_replay', 'hsv_plant')
    claim = common.claim_domain(args, 'hsv replay', clashes, vehicle=False)
    try:
        return _replay(args, reader, overrides)
    finally:
        claim.release()


def _replay(args: argparse.Namespace, reader: BagReader, overrides: list[Parameter]) -> int:
    import rclpy
    from hsv_bag.errors import BagError
    from hsv_sim.ros.replay_node import Replay, play, wait_ready

    stopping.rclpy_init()
    stop = threading.Event()
    # A stop signal ends the playback where it is; what was published is said, exit 0.
    with stopping.handled_by(stop.set):
        try:
            try:
                node = Replay(
                    reader, parameter_overrides=overrides, namespace=args.namespace or None
                )
            except BagError as exc:
                raise CliError(str(exc)) from None
            print(
                f'replaying {len(node.messages)} messages of {len(node.topics)} topics '
                f'from {args.bag} at rate {args.rate}',
                flush=True,
            )
            if not wait_ready(node, stop) and not stop.is_set():
                raise CliError(f'no subscribers within {node.wait_timeout} s')
            if not stop.is_set():
                print('started', flush=True)
                play(node, stop)
            print(f'published {node.index} messages', flush=True)
            node.destroy_node()
            return 0
        finally:
            rclpy.try_shutdown()


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser('replay', help='republish a recorded bag with its timing')
    parser.add_argument('bag', type=pathlib.Path, help='bag directory or .mcap file')
    parser.add_argument(
        '--rate', type=bounded('replay_rate'), default=1.0, help='playback speed factor (default 1)'
    )
    parser.add_argument(
        '--start',
        type=bounded('replay_start'),
        default=0.0,
        help='skip the first S s of simulation time',
    )
    parser.add_argument('--loop', action='store_true', help='start over at the end')
    common.add_domain_argument(parser)
    add_namespace_argument(
        parser, "the vehicle replayed onto (the bag's vehicle topics move there)"
    )
    parser.add_argument('--topics', nargs='+', metavar='TOPIC', help='only these topics')
    parser.add_argument(
        '--setpoints-only',
        action='store_true',
        help='replay only /hsv/cmd/*, each when the live /clock reaches its recorded time',
    )
    parser.add_argument(
        '--wait-for-subscribers',
        type=bounded('subscriber_count'),
        default=0,
        metavar='N',
        help='wait until every topic has N subscribers before starting (default 0)',
    )
    parser.set_defaults(func=run_replay)
