"""Data in and out: frames folders, rosbag2 bags (read, write, ground truth) and the
deterministic synthetic scene and bag generators."""
