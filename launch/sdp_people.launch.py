"""sdp_node + people_detector on one RGB-D camera, in the camera's namespace (ROS 2 Jazzy).

    ros2 launch sdp_ros sdp_people.launch.py camera:=zed
    ros2 launch sdp_ros sdp_people.launch.py camera:=realsense detector_input:=crops
    ros2 launch sdp_ros sdp_people.launch.py camera:=bumblebee camera_prefix:=/bumblebee

Start the camera driver first (CAMERA_PRESETS in sdp_ros/messages/topics.py says how).
Arguments (``--show-args``) and wiring: sdp_ros/tools/launch_support.py.
"""
from sdp_ros.tools.launch_support import launch_description

NODES = ('sdp_node', 'people_detector')


def generate_launch_description():
    return launch_description(NODES)
