"""Topic wiring between camera drivers and the nodes' relative inputs.

Pure module. The nodes subscribe to relative names (``color/image``, ``depth/image`` or
``disparity``, ``color/camera_info``); :data:`CAMERA_PRESETS` says where each camera driver
publishes them, and these helpers give the remaps (``--ros-args`` or launch-file
``remappings``) that connect a node to it -- exactly what a user types on a live camera. The
generated bags use the ZED and Bumblebee topics.
"""
from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class CameraPreset:
    """Where one camera driver publishes what the RGB-D nodes read.

    Attributes
    ----------
    name : str
    prefix : str
        The driver's topic prefix with its default launch (its namespace and node name).
    topics : dict
        Node input (relative name) -> driver topic relative to ``prefix``.
    depth_mode : str
        The nodes' ``depth_mode`` parameter for this camera (``'depth'`` or ``'disparity'``).
    driver : str
        How the driver is started for these topics.
    """

    name: str
    prefix: str
    topics: dict[str, str] = field(default_factory=dict)
    depth_mode: str = 'depth'
    driver: str = ''

    def absolute(self, prefix: str | None = None) -> dict[str, str]:
        """Node input -> absolute driver topic (under ``prefix``, default :attr:`prefix`)."""
        base = (self.prefix if prefix is None else prefix).rstrip('/')
        return {src: f'{base}/{dst}' for src, dst in self.topics.items()}


CAMERA_PRESETS: dict[str, CameraPreset] = {
    'zed': CameraPreset(
        'zed', '/zed/zed_node',
        {'color/image': 'rgb/color/rect/image', 'color/camera_info': 'rgb/color/rect/camera_info',
         'depth/image': 'depth/depth_registered'},
        'depth', 'Stereolabs zed_wrapper: ros2 launch zed_wrapper zed_camera.launch.py '
        'camera_model:=<model> (32FC1 depth registered to the left colour image)'),
    'realsense': CameraPreset(
        'realsense', '/camera/camera',
        {'color/image': 'color/image_raw', 'color/camera_info': 'color/camera_info',
         'depth/image': 'aligned_depth_to_color/image_raw'},
        'depth', 'realsense2_camera: ros2 launch realsense2_camera rs_launch.py '
        'align_depth.enable:=true (16UC1 depth in mm aligned to the colour image)'),
    'bumblebee': CameraPreset(
        'bumblebee', '/camera',
        {'color/image': 'left/image_rect_color', 'color/camera_info': 'left/camera_info',
         'disparity': 'disparity'},
        'disparity', 'a Bumblebee stereo pair (left/ and right/ image_raw + camera_info) '
        'through stereo_image_proc in the camera namespace (rectified left colour image, '
        'stereo_msgs/DisparityImage)'),
}

ZED_TOPICS = CAMERA_PRESETS['zed'].absolute()
BUMBLEBEE_TOPICS = CAMERA_PRESETS['bumblebee'].absolute()
REALSENSE_TOPICS = CAMERA_PRESETS['realsense'].absolute()

#: Camera style -> node input -> absolute topic, with each driver's default prefix.
STYLE_TOPICS = {'zed': ZED_TOPICS, 'bumblebee': BUMBLEBEE_TOPICS, 'realsense': REALSENSE_TOPICS}


def camera_ros_args(style: str) -> list[str]:
    """``--ros-args`` tail (without ``--ros-args``) wiring a node to a camera style.

    Parameters
    ----------
    style : {'zed', 'bumblebee', 'realsense'}
        ``'bumblebee'`` also sets ``depth_mode:=disparity``.

    Raises
    ------
    ValueError
        For an unknown style.
    """
    if style not in STYLE_TOPICS:
        raise ValueError(f'unknown camera style {style!r}; expected one of {sorted(STYLE_TOPICS)}')
    args: list[str] = []
    for src, dst in STYLE_TOPICS[style].items():
        args += ['-r', f'{src}:={dst}']
    if CAMERA_PRESETS[style].depth_mode != 'depth':
        args += ['-p', f'depth_mode:={CAMERA_PRESETS[style].depth_mode}']
    return args
