# All 3D detections of one observation.

std_msgs/Header header

Detection3D[] detections
