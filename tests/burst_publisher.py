"""A writer that outruns a reader: String messages on /hsv/burst, reliable, KEEP_LAST depth 1.

Prints ``ready`` once the match is made on both sides: its writer counts the recorder's
subscription, and the recorder's run status counts this writer. On a line on stdin publishes
``--count`` messages as fast as it can and prints ``burst done``; once the reader has
acknowledged what the writer still holds (the test resumes the reader after ``burst done``),
one last message (so that a reader sees the end of the sequence), then, that one acknowledged
too, one JSON line of what it published. A reader that could not take the burst in time loses
what the writer's one-deep history overwrote: the test's known loss.

    python burst_publisher.py --count 2000
"""

import argparse
import json
import sys
import time

import rclpy
from hsv_sim.contract import run_status as rs
from hsv_sim.ros import runtime as rc
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

TOPIC = '/hsv/burst'
READER = 'hsv_recorder'
# Failure guards, never margins: each wait ends as soon as its condition holds.
TIMEOUT = 120.0  # s


def fail(what):
    print(f'burst_publisher: timed out after {TIMEOUT:g} s waiting for {what}', file=sys.stderr)
    sys.exit(1)


def wait_for_the_reader(node, publisher):
    """Until the writer counts a subscription and the reader's run status counts a publisher
    of TOPIC: a writer matched with a reader that has not yet matched it back sends samples
    the reader drops."""
    statuses = {}

    def on_status(msg):
        try:
            status = rs.decode(msg.data)
        except rs.StatusError:
            return
        statuses[status[rs.NODE]] = status

    node.create_subscription(String, rc.TOPIC_STATUS, on_status, rc.STATUS_READER_QOS)
    deadline = time.monotonic() + TIMEOUT
    while not (
        publisher.get_subscription_count() >= 1
        and rs.all_matched(statuses.get(READER), rs.PUBLISHERS, (TOPIC,))
    ):
        if time.monotonic() > deadline:
            fail(f'{READER} to match {TOPIC}')
        rclpy.spin_once(node, timeout_sec=0.1)


def wait_for_acknowledgement(publisher, what):
    if not publisher.wait_for_all_acked(Duration(seconds=TIMEOUT)):
        fail(what)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument('--count', type=int, default=2000)
    args = parser.parse_args()
    rclpy.init()
    node = Node('burst_publisher')
    publisher = node.create_publisher(
        String, TOPIC, QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
    )
    try:
        wait_for_the_reader(node, publisher)
        print('ready', flush=True)
        sys.stdin.readline()
        for k in range(args.count):
            publisher.publish(String(data=str(k)))
        print('burst done', flush=True)
        wait_for_acknowledgement(publisher, 'the reader to take the burst')
        publisher.publish(String(data='end'))
        wait_for_acknowledgement(publisher, 'the reader to take the last message')
        print(json.dumps({TOPIC: args.count + 1}), flush=True)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
