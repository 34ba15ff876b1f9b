# A 2D box, possibly rotated about its centre. Pixels, as floats.

# Centre of the box and its rotation.
vision_msgs/Pose2D center

# Full width (size_x) and height (size_y) of the box, in the box's own frame.
float64 size_x
float64 size_y
