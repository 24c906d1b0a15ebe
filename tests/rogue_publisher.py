"""A rogue publisher on one of the simulator's JointState topics (attack tests, issue 11).

    python rogue_publisher.py TOPIC NAMES VALUES [VALUES ...] [--answer-states] [--latched]
        [--period S] [--node NAME]

NAMES is a comma-separated list of joint names (``delta_e,beta_c``); each VALUES a
comma-separated list of numbers (``1e5,0.2``, ``nan,0.2``; fewer or more than the names is a
message of the wrong length). The messages are sent in turn, over and over: every ``--period``
wall seconds, stamped with the newest /hsv/state seen (so that a real-time plant takes them as
answers), or with ``--answer-states`` one for each /hsv/state, stamped like it (as a controller
answers: the rogue races the controller in lockstep). ``--latched``: transient local, as the
plant's /hsv/trim. Prints ``rogue: publishing`` once it runs, and the count it sent at exit
(SIGINT or SIGTERM).
"""

import argparse
import itertools
import signal
import sys

import rclpy
from hsv_sim.ros import runtime as rc
from rclpy.executors import ExternalShutdownException
from sensor_msgs.msg import JointState


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument('topic')
    parser.add_argument('names')
    parser.add_argument('values', nargs='+')
    parser.add_argument('--answer-states', action='store_true')
    parser.add_argument('--latched', action='store_true')
    parser.add_argument('--period', type=float, default=0.02)
    parser.add_argument('--node', default='rogue')
    args = parser.parse_args()
    names = args.names.split(',')
    cycle = itertools.cycle([[float(v) for v in text.split(',')] for text in args.values])
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    rclpy.init()
    node = rclpy.create_node(args.node)
    publisher = node.create_publisher(
        JointState, args.topic, rc.LATCHED_QOS if args.latched else rc.STREAM_QOS
    )
    newest = {'stamp': rc.stamp(0.0)}
    sent = [0]

    def send(stamp):
        msg = JointState(name=names, position=next(cycle))
        msg.header.stamp = stamp
        publisher.publish(msg)
        sent[0] += 1

    def on_state(msg):
        newest['stamp'] = msg.header.stamp
        if args.answer_states:
            send(msg.header.stamp)

    node.create_subscription(JointState, rc.TOPIC_STATE, on_state, rc.STREAM_QOS)
    if not args.answer_states:
        node.create_timer(args.period, lambda: send(newest['stamp']))
    print('rogue: publishing', flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException, SystemExit):
        pass
    finally:
        print(f'rogue: sent {sent[0]}', flush=True)
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
