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

import importlib
from typing import Any

from hsv_bag.errors import BagError

# The reader and the writer are imported on first use (PEP 562): every node imports this
# package for its errors or CDR layouts, and the reader and writer pull in mcap, lz4, zstandard
# and YAML, which only the nodes that read or write bags need.
_LAZY = {'BagInfo': 'reader', 'BagMessage': 'reader', 'BagReader': 'reader', 'BagWriter': 'writer'}

__all__ = ['BagError', 'BagInfo', 'BagMessage', 'BagReader', 'BagWriter']


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
    return getattr(importlib.import_module(f'{__name__}.{_LAZY[name]}'), name)
