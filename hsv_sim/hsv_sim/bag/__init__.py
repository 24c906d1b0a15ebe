"""rosbag2-compatible MCAP bags: a writer, a recovering reader, metadata and QoS helpers.

Pure Python on top of the ``mcap`` library; nothing here imports rclpy (messages are passed in
and out as serialized CDR bytes; :mod:`hsv_sim.bag.cdr` converts them where needed).
"""

from hsv_sim.bag.errors import BagError
from hsv_sim.bag.reader import BagInfo, BagMessage, BagReader
from hsv_sim.bag.writer import BagWriter

__all__ = ['BagError', 'BagInfo', 'BagMessage', 'BagReader', 'BagWriter']
