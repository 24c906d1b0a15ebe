"""rosbag2-compatible MCAP bags: a writer, a recovering reader, metadata and QoS helpers.

Pure Python on top of the ``mcap`` library: the writer and the reader never import rclpy
(messages go in and out as serialized CDR bytes). Only the node support modules do:
:mod:`~hsv_sim.bag.cdr` (messages <-> CDR), :mod:`~hsv_sim.bag.parameters` and
:mod:`~hsv_sim.bag.process`.
"""

from hsv_sim.bag.errors import BagError
from hsv_sim.bag.reader import BagInfo, BagMessage, BagReader
from hsv_sim.bag.writer import BagWriter

__all__ = ['BagError', 'BagInfo', 'BagMessage', 'BagReader', 'BagWriter']
