"""ROS glue of the tuner: its service node (docs/architecture.md)."""
