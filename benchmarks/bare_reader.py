"""A second reader that records nothing: bench_ros.py's ``--second-reader`` (run by it).

Subscribes to the three lockstep streams the way hsv_recorder does (raw, reliable, volatile,
its queue depth) and takes their messages in batches, its taking thread at the recorder's
niceness and batch period, writing nothing. A lockstep run beside it costs what a second DDS
reader costs, without the recording; the difference to a recorded run is the recorder's own.
Prints one JSON line of the messages it took per topic when SIGINT or SIGTERM ends it.
"""

import json
import os
import signal
import sys
import threading

import rclpy
from hsv_bag.ros.messages import message_class
from hsv_sim.contract.interface import ACTUATORS, CLOCK, STATE, TOPIC_TYPES
from hsv_sim.ros import recorder_node
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

STREAMS = (CLOCK, STATE, ACTUATORS)  # relative: the run's namespace is the root


def main():
    rclpy.init()
    node = Node('bench_bare_reader')
    profile = QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=recorder_node.QUEUE_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )
    created = [
        node.create_subscription(
            message_class(TOPIC_TYPES[topic]), topic, lambda _data: None, profile, raw=True
        )
        for topic in STREAMS
    ]
    subscriptions = {subscription.topic_name: subscription for subscription in created}
    taken = dict.fromkeys(subscriptions, 0)
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    os.nice(recorder_node.RECORDING_NICENESS)  # this thread only, as the recorder's
    try:
        while True:
            for topic, subscription in subscriptions.items():
                while batch := recorder_node.take_waiting(subscription):
                    taken[topic] += len(batch)
            if stop.is_set():
                break
            stop.wait(recorder_node.BATCH_PERIOD)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print(json.dumps(taken), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
