"""The echo side of bench_ros.py's DDS round-trip measurement (run by it, not by hand).

Answers every /bench/ping JointState on /bench/pong with the same message, through the
same hot-path poller and QoS the plant and controller use, until none comes for 5 s.
"""

import rclpy
from hsv_sim.ros import runtime as rc
from hsv_sim.ros.input_sources import IdentifiedSubscription
from rclpy.node import Node
from sensor_msgs.msg import JointState

PING, PONG = '/bench/ping', '/bench/pong'


def endpoints(node, send_topic, receive_topic):
    """(publisher on send_topic, subscription on receive_topic, its hot-path poller)."""
    publisher = node.create_publisher(JointState, send_topic, rc.STREAM_QOS)
    subscription = IdentifiedSubscription(
        node, JointState, receive_topic, lambda _msg, _gid: None, rc.STREAM_QOS
    )
    return publisher, subscription, rc.SubscriptionPoller(node, subscription)


def main():
    rclpy.init()
    node = Node('bench_echo')
    try:
        pong, _, poller = endpoints(node, PONG, PING)
        while (taken := poller.take(5.0)) is not None:
            pong.publish(taken[0])
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
