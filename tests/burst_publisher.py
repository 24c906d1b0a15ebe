"""A writer that outruns a reader: String messages on /hsv/burst, reliable, KEEP_LAST depth 1.

Waits for one matched subscription and prints ``ready``; on a line on stdin publishes
``--count`` messages as fast as it can and prints ``burst done``; ``--settle`` s later one last
message (so that a reader sees the end of the sequence), then one JSON line of what it published.
A reader that could not take the burst in time loses what the writer's one-deep history
overwrote: the test's known loss.

    python burst_publisher.py --count 2000 --settle 3.5
"""

import argparse
import json
import sys
import time

import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

TOPIC = '/hsv/burst'


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument('--count', type=int, default=2000)
    parser.add_argument('--settle', type=float, default=3.5)
    args = parser.parse_args()
    rclpy.init()
    node = Node('burst_publisher')
    publisher = node.create_publisher(
        String, TOPIC, QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
    )
    try:
        while publisher.get_subscription_count() < 1:
            time.sleep(0.05)
        time.sleep(0.5)  # the reader's side of the match
        print('ready', flush=True)
        sys.stdin.readline()
        for k in range(args.count):
            publisher.publish(String(data=str(k)))
        print('burst done', flush=True)
        time.sleep(args.settle)
        publisher.publish(String(data='end'))
        time.sleep(0.5)
        print(json.dumps({TOPIC: args.count + 1}), flush=True)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
