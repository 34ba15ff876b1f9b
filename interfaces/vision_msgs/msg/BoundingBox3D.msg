# A 3D box, possibly rotated about its centre. Metres, in the frame of the parent message.

# Position of the box centre and orientation of the box axes (identity for an axis-aligned box).
geometry_msgs/Pose center

# Full extent of the box along its own x, y and z axes, metres.
geometry_msgs/Vector3 size
