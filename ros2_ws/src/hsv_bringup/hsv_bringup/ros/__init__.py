"""ROS glue of the bringup: the in-process launcher, sessions, live views, the Foxglove bridge,
domain checks and stopping (docs/architecture.md)."""
