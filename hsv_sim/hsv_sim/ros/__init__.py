"""ROS glue of the simulator: the plant, recorder and replay nodes and the runtime every node
of the project shares (docs/architecture.md). The numerics at the package top import nothing
from here."""
