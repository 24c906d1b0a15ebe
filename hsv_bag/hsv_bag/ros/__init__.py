"""The part of the bag library that needs ROS: generated message classes and rclpy's serializer
(docs/architecture.md). The writer, the reader and :mod:`hsv_bag.cdr` import no ROS module."""
