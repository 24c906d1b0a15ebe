"""ROS glue of the controller: its node (docs/architecture.md)."""
