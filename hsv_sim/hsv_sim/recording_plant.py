"""``hsv_recording_plant``: hsv_plant and hsv_recorder composed in one process.

The two nodes keep their names, parameters, topics, services and run statuses (a launcher
sees the same graph as with ``hsv_plant`` and ``hsv_recorder`` apart), but share one rclpy
context, one DDS participant and one executor thread. What the plant publishes reaches the
recorder inside the process (Fast DDS's intra-process delivery: no second process woken for
each message), and the actuator commands the plant receives are received once for both. The
plant's lockstep loop records the fast streams (/clock, /hsv/state, /hsv/actuators) while it
waits for each command (:meth:`hsv_sim.recorder_node.Recorder.stream_recorder`); the other
topics are recorded by the executor's turns. A stop (SIGINT, SIGTERM) stops the plant first,
then drains what has arrived and closes the bag, as ``hsv_recorder`` does.

Parameters: each node's own (``hsv_plant``, ``hsv_recorder``), addressed by node name in
parameter files (a ``-p name:=value`` would set both nodes' ``name``).
"""

import sys
import time

from rclpy.executors import SingleThreadedExecutor

from hsv_sim import recorder_node
from hsv_sim.bag_nodes import run_node
from hsv_sim.interface import ACTUATORS, CLOCK, STATE
from hsv_sim.params_file import exit_on_bad_params_file
from hsv_sim.plant_node import HsvPlant
from hsv_sim.trim import TrimError

NAME = 'hsv_recording_plant'
# The streams recorded while the plant waits (relative: resolved in the recorder's namespace).
STREAMS = (CLOCK, STATE, ACTUATORS)


class RecordingPlant:
    """The two nodes of the process, the plant made first (its start-up /clock tick, published
    before any recorder exists in the separate graph too, is not recorded)."""

    def __init__(self):
        try:
            self.plant = HsvPlant()
        except (ValueError, TrimError) as exc:
            print(f'hsv_plant: error: {exc}', flush=True)
            raise SystemExit(2) from None
        try:
            self.recorder = recorder_node.Recorder()
        except BaseException:
            self.plant.destroy_node()
            raise
        streams = [self.recorder.resolve_topic_name(topic) for topic in STREAMS]
        self.plant.work_while_waiting(self.recorder.stream_recorder(streams))

    def destroy_node(self):
        self.recorder.destroy_node()
        self.plant.destroy_node()


def run(nodes, stop):
    """Spin both nodes until ``stop`` (or a write error); then the recorder alone drains and
    closes the bag. The exit code: 1 after a write error, else 0."""
    plant, recorder = nodes.plant, nodes.recorder
    executor = SingleThreadedExecutor()
    executor.add_node(plant)
    executor.add_node(recorder)
    last_drain = 0.0
    while not stop.is_set() and not recorder.failed:
        executor.spin_once(timeout_sec=0.1)
        now = time.monotonic()
        # Between the plant's lockstep loops (its budget) and in real time: what the
        # executor's turns (one message per subscription) have not taken.
        if now - last_drain >= recorder_node.BATCH_PERIOD:
            recorder.drain()
            last_drain = now
    executor.remove_node(plant)  # it advances no more: the drain takes a finished run
    return recorder_node.finish(recorder, executor)


def main(args=None):
    exit_on_bad_params_file(NAME, args)
    return run_node(NAME, RecordingPlant, run, args)


if __name__ == '__main__':
    sys.exit(main())
