"""The process around a bag node: clean stop on SIGINT/SIGTERM, one-line start-up errors."""

import signal
import sys
import threading

from hsv_sim.bag.errors import BagError


def run_node(name, create, body, args=None):
    """Run one node in this process and return its exit code.

    rclpy's own signal handlers are off: SIGINT and SIGTERM set the ``stop`` event instead, so
    that ``body(node, stop)`` can finish its work (drain, close the bag) before returning its
    exit code. ``create()`` builds the node; a BagError from it is printed as one line
    (``name: error: ...``) and gives exit code 1.
    """
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    try:
        try:
            node = create()
        except BagError as exc:
            print(f'{name}: error: {exc}', file=sys.stderr)
            return 1
        try:
            return body(node, stop)
        except BagError as exc:
            print(f'{name}: error: {exc}', file=sys.stderr)
            return 1
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown()
