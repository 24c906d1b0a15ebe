"""What the Foxglove bridge costs the lockstep loop: real-time factor of the same run
without the bridge, with the bridge and no client, and with one client subscribed to every
channel (reading all it receives), as ratios measured in one run of this script.

    ROS_DOMAIN_ID=155 ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST python benchmarks/bench_foxglove.py

Each case runs the real nodes (plant, controller, tuner; the bridge where asked) through the
launcher, uncapped lockstep, ``--duration`` simulated seconds; the cases are interleaved and
repeated, and the median real-time factor of each is reported with its range.
"""

import argparse
import os
import pathlib
import socket
import statistics
import sys
import threading
import time

from hsv_bringup.ros import session

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / 'tests'))
from foxglove_client import FoxgloveClient  # noqa: E402 (the tests' protocol client)

CASES = ('no bridge', 'bridge, no client', 'bridge, 1 client on every channel')


def free_port():
    with socket.socket() as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


class Viewer(threading.Thread):
    """Connects as soon as the bridge listens and subscribes to every channel it advertises
    (the run starts paused, so it is subscribed before the first step)."""

    def __init__(self, url):
        super().__init__(daemon=True)
        self.url = url
        self.client = None
        self.subscribed = set()
        self._done = threading.Event()

    def run(self):
        while not self._done.is_set() and self.client is None:
            try:
                self.client = FoxgloveClient(self.url)
            except OSError:
                time.sleep(0.02)
        while not self._done.is_set():
            fresh = [
                c['id'] for c in self.client.channels().values() if c['id'] not in self.subscribed
            ]
            if fresh:
                self.client.subscribe(fresh)
                self.subscribed.update(fresh)
            time.sleep(0.05)

    def received(self):
        return sum(len(m) for m in self.client.messages.values()) if self.client else 0

    def close(self):
        self._done.set()
        self.join(5.0)
        if self.client is not None:
            self.client.close()


def run_case(case, duration):
    """(real-time factor, messages the viewer received or None)."""
    port = free_port()
    config = session.RunConfig(
        duration=duration,
        collect=False,
        quiet=True,
        with_tuner=True,  # the same nodes in every case: hsv up --foxglove starts the tuner
        foxglove=case != CASES[0],
        foxglove_port=port,
    )
    viewer = Viewer(f'ws://127.0.0.1:{port}') if case == CASES[2] else None
    if viewer:
        viewer.start()
    try:
        outcome = session.run_graph(config)
    finally:
        if viewer:
            viewer.close()
    if not outcome.completed:
        raise SystemExit(f'{case}: the run did not complete: {outcome.reason}')
    return duration / outcome.run_seconds, (viewer.received() if viewer else None)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=60.0, help='simulated s per run')
    parser.add_argument('--repeats', type=int, default=3, help='runs of each case')
    args = parser.parse_args()
    if os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') != 'LOCALHOST':
        print('set ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a ROS_DOMAIN_ID of your own')
        return 2
    results = {case: [] for case in CASES}
    received = []
    for repeat in range(args.repeats):
        for case in CASES:
            rtf, count = run_case(case, args.duration)
            results[case].append(rtf)
            if count is not None:
                received.append(count)
            print(f'  run {repeat + 1}: {case:34s} RTF {rtf:6.1f}', flush=True)
    base = statistics.median(results[CASES[0]])
    print(f'\nlockstep, {args.duration:g} s simulated, {args.repeats} runs each (median, range)')
    for case in CASES:
        values = results[case]
        median = statistics.median(values)
        print(
            f'{case:34s} RTF {median:6.1f} ({min(values):.1f}-{max(values):.1f})'
            f'   ratio {median / base:5.2f}'
        )
    per_run = 3 * 100 * args.duration  # /clock, /hsv/state, /hsv/actuators at 100 Hz
    print(
        f'the client received {statistics.median(received):.0f} messages a run '
        f'(the run publishes about {per_run:.0f} on its three streams)'
    )
    return 0


if __name__ == '__main__':
    sys.exit(main())
