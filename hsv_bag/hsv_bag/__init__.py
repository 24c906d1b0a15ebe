"""rosbag2-compatible MCAP bags: a writer, a recovering reader, metadata and QoS helpers.

Import the classes from their modules (``from hsv_bag.reader import BagReader``): from the
repository root the top-level directory ``hsv_bag/`` would shadow this package.

Pure Python on top of the ``mcap`` library, with no knowledge of what is recorded: the writer
and the reader never import rclpy (messages go in and out as serialized CDR bytes); only
:mod:`hsv_bag.ros.messages` (messages <-> CDR, for nodes and tools) needs it. Modules: writer,
reader, metadata (``metadata.yaml``), qos (offered profiles), definitions (message definitions
for the MCAP schemas), log_time (the log time of a message in simulation time), cdr (CDR bytes
without ROS: leading stamps, the JointState and Clock layouts), flatten (decoded messages as
table rows); ros.messages.
"""

from hsv_bag.errors import BagError
from hsv_bag.reader import BagInfo, BagMessage, BagReader
from hsv_bag.writer import BagWriter

__all__ = ['BagError', 'BagInfo', 'BagMessage', 'BagReader', 'BagWriter']
