# One class guess without a pose.

# Class identifier (a name or a number written as a string); what it means is the producer's to
# document (vision_msgs/VisionInfo in the upstream package).
string class_id

# Confidence, by convention in [0, 1].
float64 score
