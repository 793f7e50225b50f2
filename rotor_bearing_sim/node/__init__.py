"""The ROS 2 layer: the `bearing` node, the speed_ramp publisher, the PointCloud2 block codec."""
