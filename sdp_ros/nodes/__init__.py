"""rclpy nodes. Thin: parameters, message conversion, a core call, publishing."""
