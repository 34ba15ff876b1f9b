"""rclpy nodes. Thin: parameters, message conversion, a core call, publishing.

They import only :mod:`sdp_ros.algorithms` and :mod:`sdp_ros.messages`."""
