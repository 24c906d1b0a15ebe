"""Bag benchmark (on demand): the recorder's sustained rate without loss, and bag sizes.

    .venv/bin/python benchmarks/bench_bag.py [--rates 500 1000 2000 4000 8000] [--seconds 3]
                                              [--skip-scenario]

1. Sustained rate: hsv_recorder in one process, a publisher of /hsv/state (JointState of the
   seven states, reliable, depth 1000, the plant's QoS) in another, at each target rate for
   ``--seconds``; the bag's count is compared with what was published. The figure is the
   highest rate recorded without loss (and the publisher's achieved rate).
2. Size: the 100 s, 100 Hz altitude-velocity scenario through the real nodes
   (``hsv up --record``), and a synthetic bag of the same contract topics written directly.

Every process gets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a ROS_DOMAIN_ID of its own.
"""

import argparse
import json
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import tempfile
import time

VENV_BIN = pathlib.Path(sys.executable).parent
NS = 1_000_000_000


def ros_env(domain):
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    env['PATH'] = f'{VENV_BIN}{os.pathsep}{env.get("PATH", "")}'
    return env


def publish(rate, seconds):
    """Child process: publish /hsv/state at ``rate`` Hz for ``seconds``; print the count."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    rclpy.init()
    try:
        node = rclpy.create_node('bench_publisher')
        pub = node.create_publisher(
            JointState, '/hsv/state', QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        )
        deadline = time.monotonic() + 20
        while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
            time.sleep(0.05)
        msg = JointState(name=['V', 'alpha', 'q', 'h', 'theta', 'beta', 'beta_dot'])
        total = int(rate * seconds)
        start = time.monotonic()
        for k in range(total):
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * NS // 100, NS)
            msg.position = [4500.0 + k, 0.05, 0.0, 33500.0, 0.05, 0.2, 0.0]
            msg.velocity = [0.0] * 7
            pub.publish(msg)
            pause = start + (k + 1) / rate - time.monotonic()
            if pause > 0:
                time.sleep(pause)
        elapsed = time.monotonic() - start
        from rclpy.duration import Duration

        pub.wait_for_all_acked(Duration(seconds=10))
        print(json.dumps({'published': total, 'seconds': elapsed}), flush=True)
    finally:
        rclpy.try_shutdown()


def count_in_bag(path, topic):
    """(messages of ``topic`` in the bag, loss the recorder itself detected)."""
    import yaml
    from hsv_bag.reader import BagReader

    meta = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    detected = int((meta.get('custom_data') or {}).get('lost_messages', 0))
    return BagReader(path).info().topics.get(topic, {}).get('count', 0), detected


def sustained(rates, seconds, work):
    print('sustained recording rate (/hsv/state JointState, reliable depth 1000):')
    best, lossless = 0, True
    for index, rate in enumerate(sorted(rates)):
        env = ros_env(60 + index)
        bag = work / f'rate_{rate}'
        recorder = subprocess.Popen(
            [
                str(VENV_BIN / 'hsv_recorder'),
                '--ros-args',
                '-p',
                f'output:={bag}',
                '-p',
                'topics:=["/hsv/state"]',
            ],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        publisher = subprocess.run(
            [sys.executable, __file__, '--publish', str(rate), str(seconds)],
            env=env,
            capture_output=True,
            text=True,
            timeout=120,
            check=True,
        )
        result = json.loads(publisher.stdout.strip().splitlines()[-1])
        recorder.send_signal(signal.SIGINT)
        recorder.communicate(timeout=60)
        recorded, detected = count_in_bag(bag, '/hsv/state')
        achieved = result['published'] / result['seconds']
        lost = result['published'] - recorded
        print(
            f'  target {rate:6d}/s  achieved {achieved:8.0f}/s  published {result["published"]:7d}'
            f'  recorded {recorded:7d}  lost {lost} (recorder detected {detected})'
        )
        lossless = lossless and lost == 0
        if lossless:
            best = achieved
    print(f'  sustained without loss (every rate up to it lossless): {best:.0f} messages/s')
    return best


def scenario_size(work):
    bag = work / 'scenario'
    env = ros_env(70)
    start = time.monotonic()
    result = subprocess.run(
        [str(VENV_BIN / 'hsv'), 'up', '--scenario', 'altitude-velocity', '--record', str(bag)],
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    if result.returncode != 0:
        print(f'  scenario run failed ({result.returncode}): {result.stderr.strip()[-300:]}')
        return
    from hsv_bag.reader import BagReader

    info = BagReader(bag).info()
    size = sum(f.size for f in info.files)
    print(
        f'100 s, 100 Hz altitude-velocity run (hsv up --record): {info.message_count} messages, '
        f'{size / 1e3:.1f} kB ({size / info.message_count:.1f} B/message), '
        f'wall {time.monotonic() - start:.1f} s'
    )
    for name, topic in info.topics.items():
        print(f'  {name:16s} {topic["count"]:7d}')


def synthetic_size(work):
    """The contract topics of a 100 s, 100 Hz run, written directly (no DDS)."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from hsv_bag.ros.messages import encode
    from hsv_bag.writer import BagWriter
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from hsv_bag import qos

    bag = work / 'synthetic'
    start = time.monotonic()
    with BagWriter(bag) as writer:
        for topic, type_name in (
            ('/clock', 'rosgraph_msgs/msg/Clock'),
            ('/hsv/state', 'sensor_msgs/msg/JointState'),
            ('/hsv/actuators', 'sensor_msgs/msg/JointState'),
            ('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray'),
        ):
            writer.add_topic(topic, type_name, [qos.default_offer()])
        names = ['V', 'alpha', 'q', 'h', 'theta', 'beta', 'beta_dot']
        for k in range(10_001):
            t = k * NS // 100
            sec, nanosec = divmod(t, NS)
            clock = Clock()
            clock.clock.sec, clock.clock.nanosec = sec, nanosec
            writer.write('/clock', encode(clock), t)
            state = JointState(
                name=names,
                position=[
                    4500.0 + 0.3 * k / 100,
                    0.0497,
                    1e-4 * k,
                    33500.0 + 0.5 * k / 100,
                    0.0497,
                    0.2169,
                    0.0,
                ],
                velocity=[0.003, 0.0, 0.0, 0.5, 1e-4, 0.0, 0.0],
            )
            state.header.stamp = clock.clock
            writer.write('/hsv/state', encode(state), t)
            command = JointState(name=['delta_e', 'beta_c'], position=[-0.0098 + 1e-6 * k, 0.2169])
            command.header.stamp = clock.clock
            writer.write('/hsv/actuators', encode(command), t)
            if k % 100 == 0:
                array = DiagnosticArray(status=[DiagnosticStatus(name='hsv_plant', message='ok')])
                array.header.stamp = clock.clock
                writer.write('/diagnostics', encode(array), t)
    size = sum(p.stat().st_size for p in writer.paths)
    print(
        f'synthetic 100 s, 100 Hz bag (clock, state, actuators, 1 Hz diagnostics): '
        f'{writer.message_count} messages, {size / 1e3:.1f} kB '
        f'({size / writer.message_count:.1f} B/message), written in '
        f'{time.monotonic() - start:.2f} s'
    )


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rates', type=int, nargs='+', default=[500, 1000, 2000, 4000, 8000])
    parser.add_argument('--seconds', type=float, default=3.0)
    parser.add_argument('--skip-scenario', action='store_true')
    parser.add_argument('--publish', nargs=2, metavar=('RATE', 'SECONDS'), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.publish:
        publish(float(args.publish[0]), float(args.publish[1]))
        return 0
    work = pathlib.Path(tempfile.mkdtemp(prefix='bench_bag_'))
    try:
        sustained(args.rates, args.seconds, work)
        synthetic_size(work)
        if not args.skip_scenario:
            scenario_size(work)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
