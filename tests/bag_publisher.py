"""A stand-in for the plant in bag tests: publishes /clock, /hsv/state, /hsv/trim, setpoints
and /diagnostics with known contents, in a process of its own.

Step k is at simulation time k * dt: /clock, then /hsv/state (stamped k * dt, positions
``state_values(k)``); every ``cmd_every`` steps a /hsv/cmd/altitude setpoint ``1000 + k``; a
DiagnosticArray every 50 steps; with ``--extra`` a String on /hsv/extra (a topic outside the
contract, transient-local) every step. The trim is published once, transient-local, at the start.
Waits for ``--subscribers`` matched subscriptions on every topic (and ``--clock-subscribers``
on /clock) first, so nothing is lost to discovery, and prints one JSON line with the counts it
published when it ends.

    python bag_publisher.py --steps 200 --rate 500 --subscribers 1
    (--steps 0 publishes until killed)
"""

import argparse
import json
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String

STATE_NAMES = ['V', 'alpha', 'q', 'h', 'theta', 'beta', 'beta_dot']
DT_NS = 10_000_000  # 100 Hz


def state_values(k):
    """The positions published at step k (exact in binary: multiples of 1/64)."""
    return [4500.0 + k / 64, 0.05 + k / 1024, 0.0, 33500.0 + k / 8, 0.05, 0.2, 0.0]


def stamp(msg_stamp, ns):
    msg_stamp.sec, msg_stamp.nanosec = divmod(ns, 1_000_000_000)


class BagPublisher(Node):
    """Publishes the scripted topics; one step per timer tick."""

    def __init__(self, steps, cmd_every, extra=False):
        super().__init__('bag_test_publisher')
        reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(
            depth=1,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        self.pubs = {
            '/clock': self.create_publisher(Clock, '/clock', reliable),
            '/hsv/state': self.create_publisher(JointState, '/hsv/state', reliable),
            '/hsv/trim': self.create_publisher(JointState, '/hsv/trim', latched),
            '/hsv/cmd/altitude': self.create_publisher(Float64, '/hsv/cmd/altitude', reliable),
            '/diagnostics': self.create_publisher(DiagnosticArray, '/diagnostics', reliable),
        }
        if extra:  # a topic outside the contract, latched: the recorder must discover it
            self.pubs['/hsv/extra'] = self.create_publisher(
                String,
                '/hsv/extra',
                QoSProfile(
                    depth=1000,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.TRANSIENT_LOCAL,
                ),
            )
        self.counts = dict.fromkeys(self.pubs, 0)
        self.steps = steps
        self.cmd_every = cmd_every
        self.k = 0

    def matched(self, subscribers, clock_subscribers):
        if self.pubs['/clock'].get_subscription_count() < clock_subscribers:
            return False
        return all(p.get_subscription_count() >= subscribers for p in self.pubs.values())

    def publish(self, topic, msg):
        self.pubs[topic].publish(msg)
        self.counts[topic] += 1

    def publish_trim(self):
        trim = JointState(name=STATE_NAMES, position=state_values(0))
        self.publish('/hsv/trim', trim)

    def step(self):
        k, ns = self.k, self.k * DT_NS
        clock = Clock()
        stamp(clock.clock, ns)
        self.publish('/clock', clock)
        state = JointState(name=STATE_NAMES, position=state_values(k))
        stamp(state.header.stamp, ns)
        self.publish('/hsv/state', state)
        if '/hsv/extra' in self.pubs:
            self.publish('/hsv/extra', String(data=f'step {k}'))
        if self.cmd_every and k % self.cmd_every == 0:
            self.publish('/hsv/cmd/altitude', Float64(data=1000.0 + k))
        if k % 50 == 0:
            array = DiagnosticArray()
            stamp(array.header.stamp, ns)
            array.status = [DiagnosticStatus(name='bag_test_publisher', message=f'step {k}')]
            self.publish('/diagnostics', array)
        self.k += 1

    def done(self):
        return self.steps and self.k >= self.steps

    def wait_acked(self):
        for publisher in self.pubs.values():
            publisher.wait_for_all_acked(Duration(seconds=5))


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument('--steps', type=int, default=200)
    parser.add_argument('--rate', type=float, default=500.0, help='steps per wall second')
    parser.add_argument('--subscribers', type=int, default=1)
    parser.add_argument('--clock-subscribers', type=int, default=0)
    parser.add_argument('--extra', action='store_true', help='also publish /hsv/extra')
    parser.add_argument('--cmd-every', type=int, default=20, help='0: no setpoints')
    args = parser.parse_args()
    rclpy.init()
    try:
        node = BagPublisher(args.steps, args.cmd_every, args.extra)
        deadline = time.monotonic() + 20
        while not node.matched(args.subscribers, args.clock_subscribers):
            if time.monotonic() > deadline:
                print('bag_publisher: no subscriber matched', file=sys.stderr)
                return 1
            rclpy.spin_once(node, timeout_sec=0.05)
        node.publish_trim()
        print('publishing', flush=True)
        period = 1.0 / args.rate
        next_time = time.monotonic()
        while not node.done():
            node.step()
            next_time += period
            time.sleep(max(0.0, next_time - time.monotonic()))
        node.wait_acked()
        print(json.dumps(node.counts), flush=True)
        node.destroy_node()
        return 0
    finally:
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
