"""Between ROS messages and the algorithms: image conversion, RGB-D synchronization,
structured outputs and topic names. Message types only, no rclpy graph objects."""
