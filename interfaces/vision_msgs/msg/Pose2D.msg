# A position and an in-plane rotation in an image.
# position: pixels; theta: radians (0 for an axis-aligned box).
vision_msgs/Point2D position
float64 theta
