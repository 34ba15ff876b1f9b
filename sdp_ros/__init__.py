"""sdp_ros: RGB-D attention for robots without a GPU.

Pure algorithm modules (no rclpy import) live at the package top level; rclpy nodes live in
:mod:`sdp_ros.nodes`.
"""

__version__ = '0.1.0'
