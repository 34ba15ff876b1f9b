"""Four sdp_ros nodes on one RGB-D camera, in the camera's namespace (ROS 2 Jazzy):
sdp_node + people_detector, discovery_node and saliency_node (not passthrough_node).

    ros2 launch sdp_ros camera_all.launch.py camera:=zed
    ros2 launch sdp_ros camera_all.launch.py camera:=zed_legacy     # older zed_wrapper topics
    ros2 launch sdp_ros camera_all.launch.py camera:=realsense namespace:=/front
    ros2 launch sdp_ros camera_all.launch.py camera:=bumblebee

discovery_node and saliency_node take seconds per 720p frame on two CPU cores: they process the
newest frame and skip the rest. Arguments (``--show-args``) and wiring:
sdp_ros/tools/launch_support.py.
"""
from sdp_ros.tools.launch_support import launch_description

NODES = ('sdp_node', 'people_detector', 'discovery_node', 'saliency_node')


def generate_launch_description():
    return launch_description(NODES)
