"""The pure algorithm cores: arrays in, arrays and dataclasses out.

numpy / OpenCV / scikit-image / SciPy only: no rclpy and no message types, so every function
runs and is tested without ROS. Configs are frozen dataclasses whose defaults are the papers'
values (or a documented, measured departure, with the paper's version kept as an option).
"""
