"""Topic wiring between camera drivers and the nodes' relative inputs.

Pure module. The nodes subscribe to relative names (``color/image``, ``depth/image`` or
``disparity``, ``color/camera_info``); :data:`CAMERA_PRESETS` says where each camera driver
publishes them, and these helpers give the remaps (``--ros-args`` or launch-file
``remappings``) that connect a node to it -- exactly what a user types on a live camera -- and
name the image_transport topics of the compressed transports. The generated bags use these
topics.

Compressed transports follow image_transport: the ``compressed`` colour topic of a base topic
``T`` is ``T/compressed``, the ``compressedDepth`` depth topic ``T/compressedDepth``. A node with
``color_transport:=compressed`` subscribes the remapped base name + ``/compressed``, so the
same ``-r color/image:=T`` remap serves every transport.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from sdp_ros.messages.compressed import COLOR_TRANSPORTS, DEPTH_TRANSPORTS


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
    'zed_legacy': CameraPreset(
        'zed_legacy', '/zed/zed_node',
        {'color/image': 'rgb/image_rect_color', 'color/camera_info': 'rgb/camera_info',
         'depth/image': 'depth/depth_registered'},
        'depth', 'Stereolabs zed_wrapper, older releases (colour on rgb/image_rect_color; the '
        "newer ones publish rgb/color/rect/image, preset 'zed'): ros2 launch zed_wrapper "
        'zed_camera.launch.py camera_model:=<model>'),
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
    'kinect': CameraPreset(
        'kinect', '/camera',
        {'color/image': 'rgb/image_raw', 'color/camera_info': 'rgb/camera_info',
         'depth/image': 'depth_registered/image_raw'},
        'depth', 'openni2_camera (Kinect v1 / Xtion): ros2 launch openni2_camera '
        'camera_with_cloud.launch.py depth_registration:=true (16UC1 mm depth registered to '
        'the colour image)'),
}

ZED_TOPICS = CAMERA_PRESETS['zed'].absolute()
ZED_LEGACY_TOPICS = CAMERA_PRESETS['zed_legacy'].absolute()
BUMBLEBEE_TOPICS = CAMERA_PRESETS['bumblebee'].absolute()
REALSENSE_TOPICS = CAMERA_PRESETS['realsense'].absolute()
KINECT_TOPICS = CAMERA_PRESETS['kinect'].absolute()

#: Camera style -> node input -> absolute topic, with each driver's default prefix.
STYLE_TOPICS = {'zed': ZED_TOPICS, 'zed_legacy': ZED_LEGACY_TOPICS,
                'realsense': REALSENSE_TOPICS, 'kinect': KINECT_TOPICS,
                'bumblebee': BUMBLEBEE_TOPICS}


def transport_topic(base: str, transport: str) -> str:
    """image_transport's topic of ``transport`` for the base topic ``base``.

    ``transport_topic('/cam/image_raw', 'compressed') == '/cam/image_raw/compressed'``;
    ``'raw'`` gives ``base`` itself. Raises ValueError for an unknown transport.
    """
    suffix = COLOR_TRANSPORTS.get(transport, DEPTH_TRANSPORTS.get(transport))
    if suffix is None:
        raise ValueError(f'unknown transport {transport!r}; expected one of '
                         f'{sorted({*COLOR_TRANSPORTS, *DEPTH_TRANSPORTS})}')
    return base.rstrip('/') + suffix if suffix else base


def base_topic(topic: str) -> tuple[str, str]:
    """Split a transport topic: ``'/a/image/compressed'`` -> ``('/a/image', 'compressed')``.

    A topic without a transport suffix is ``(topic, 'raw')``.
    """
    for transport, suffix in (*COLOR_TRANSPORTS.items(), *DEPTH_TRANSPORTS.items()):
        if suffix and topic.endswith(suffix):
            return topic[:-len(suffix)], transport
    return topic, 'raw'


def camera_ros_args(style: str, color_transport: str = 'raw',
                    depth_transport: str = 'raw') -> list[str]:
    """``--ros-args`` tail (without ``--ros-args``) wiring a node to a camera style.

    Parameters
    ----------
    style : {'zed', 'zed_legacy', 'realsense', 'kinect', 'bumblebee'}
        ``'bumblebee'`` also sets ``depth_mode:=disparity``.
    color_transport, depth_transport : str
        Non-raw transports add ``-p color_transport:=...`` / ``-p depth_transport:=...``.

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
    if color_transport != 'raw':
        args += ['-p', f'color_transport:={color_transport}']
    if depth_transport != 'raw':
        args += ['-p', f'depth_transport:={depth_transport}']
    return args
