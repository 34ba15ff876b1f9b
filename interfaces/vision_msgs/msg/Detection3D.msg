# One detection in 3D: class guesses plus the box that locates them.

std_msgs/Header header

# Class guesses for this detection (any number, best first by the producer's convention).
ObjectHypothesisWithPose[] results

# Where the detection is, in the frame of the header.
BoundingBox3D bbox

# Identifier that links this detection to other messages about the same object (may be empty).
string id
