# One class guess together with the 6D pose predicted for it (frame from the parent message).
ObjectHypothesis hypothesis
geometry_msgs/PoseWithCovariance pose
