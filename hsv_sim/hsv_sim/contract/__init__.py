"""The contract both sides import: topic names and types, the run status, the parameter and
YAML files (docs/architecture.md, docs/ros_interface.md). No ROS import."""
