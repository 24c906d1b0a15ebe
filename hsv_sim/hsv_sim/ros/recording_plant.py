"""``hsv_recording_plant``: hsv_plant and hsv_recorder composed in one process.

The two nodes keep their names, parameters, topics, services and run statuses, and the bag is
the one ``hsv_recorder`` writes in a process of its own; they share one rclpy context, one DDS
participant and one executor thread. The streams of a lockstep run are recorded at their
source: the plant hands the bytes of each /clock and /hsv/state it publishes and of each
/hsv/actuators message it takes to the recorder (:meth:`hsv_sim.ros.plant_node.HsvPlant.
record_streams`), which writes them while the plant waits for the controller's next command;
no DDS reader of the recorder takes them, and no second process wakes for each message. The
other topics (trim, diagnostics, run statuses, setpoints) the recorder subscribes to as
always, served by the executor's turns. A stop (SIGINT, SIGTERM) stops the plant first, then
records what has arrived and closes the bag, as ``hsv_recorder`` does.

Parameters: each node's own (``hsv_plant``, ``hsv_recorder``), addressed by node name in
parameter files (a ``-p name:=value`` would set both nodes' ``name``).
"""

import sys
import threading
import time

from rclpy.executors import SingleThreadedExecutor

from hsv_sim.contract.params_file import exit_on_bad_params_file
from hsv_sim.ros import recorder_node
from hsv_sim.ros.bag_nodes import run_node
from hsv_sim.ros.plant_node import HsvPlant
from hsv_sim.trim import TrimError

NAME = 'hsv_recording_plant'


class RecordingPlant:
    """The two nodes of the process, the plant made first (its start-up /clock tick, published
    before any recorder exists in the separate graph too, is not recorded)."""

    def __init__(self) -> None:
        try:
            self.plant = HsvPlant()
        except (ValueError, TrimError) as exc:
            print(f'hsv_plant: error: {exc}', flush=True)
            raise SystemExit(2) from None
        try:
            self.recorder = recorder_node.Recorder(sources=self.plant.stream_topics())
        except BaseException:
            self.plant.destroy_node()
            raise
        self.plant.record_streams(self.recorder.take_from_source, self.recorder.record_pending)

    def destroy_node(self) -> None:
        self.recorder.destroy_node()
        self.plant.destroy_node()


def run(nodes: RecordingPlant, stop: threading.Event) -> int:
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


def main(args: list[str] | None = None) -> int:
    exit_on_bad_params_file(NAME, args)
    return run_node(NAME, RecordingPlant, run, args)


if __name__ == '__main__':
    sys.exit(main())
