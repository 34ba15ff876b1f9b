"""Topic wiring between camera drivers' topics and the nodes' relative inputs.

Pure module. The nodes subscribe to relative names (``color/image``, ``depth/image`` or
``disparity``, ``color/camera_info``); these helpers give the ``--ros-args`` that remap them to
a ZED, RealSense, Kinect (OpenNI) or Bumblebee camera, exactly what a user types on a live
camera, and name the image_transport topics of the compressed transports.

Compressed transports follow image_transport: the ``compressed`` colour topic of a base topic
``T`` is ``T/compressed``, the ``compressedDepth`` depth topic ``T/compressedDepth``. A node with
``color_transport:=compressed`` subscribes the remapped base name + ``/compressed``, so the
same ``-r color/image:=T`` remap serves every transport.
"""
from __future__ import annotations

from sdp_ros.messages.image_io import COLOR_TRANSPORTS, DEPTH_TRANSPORTS

ZED_TOPICS = {
    'color/image': '/zed/zed_node/rgb/color/rect/image',
    'color/camera_info': '/zed/zed_node/rgb/color/rect/camera_info',
    'depth/image': '/zed/zed_node/depth/depth_registered',
}

BUMBLEBEE_TOPICS = {
    'color/image': '/camera/left/image_rect_color',
    'color/camera_info': '/camera/left/camera_info',
    'disparity': '/camera/disparity',
}

#: ``realsense2_camera`` (``rs_launch.py align_depth.enable:=true``): rgb8 colour, 16UC1 mm
#: depth aligned to the colour image (frame ``camera_color_optical_frame``).
REALSENSE_TOPICS = {
    'color/image': '/camera/camera/color/image_raw',
    'color/camera_info': '/camera/camera/color/camera_info',
    'depth/image': '/camera/camera/aligned_depth_to_color/image_raw',
}

#: ``openni2_camera`` (Kinect v1 / Xtion) with ``depth_registration:=true``: rgb8 colour, 16UC1
#: mm depth registered to the colour image (frame ``camera_rgb_optical_frame``).
KINECT_TOPICS = {
    'color/image': '/camera/rgb/image_raw',
    'color/camera_info': '/camera/rgb/camera_info',
    'depth/image': '/camera/depth_registered/image_raw',
}

STYLE_TOPICS = {'zed': ZED_TOPICS, 'realsense': REALSENSE_TOPICS, 'kinect': KINECT_TOPICS,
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
    style : {'zed', 'realsense', 'kinect', 'bumblebee'}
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
    if style == 'bumblebee':
        args += ['-p', 'depth_mode:=disparity']
    if color_transport != 'raw':
        args += ['-p', f'color_transport:={color_transport}']
    if depth_transport != 'raw':
        args += ['-p', f'depth_transport:={depth_transport}']
    return args
