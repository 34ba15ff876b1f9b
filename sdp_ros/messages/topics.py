"""Topic wiring between the generated bags' camera topics and the nodes' relative inputs.

Pure module. The nodes subscribe to relative names (``color/image``, ``depth/image`` or
``disparity``, ``color/camera_info``); these helpers give the ``--ros-args`` that remap them to
a ZED-style or Bumblebee-style camera, exactly what a user types on a live camera.
"""
from __future__ import annotations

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

STYLE_TOPICS = {'zed': ZED_TOPICS, 'bumblebee': BUMBLEBEE_TOPICS}


def camera_ros_args(style: str) -> list[str]:
    """``--ros-args`` tail (without ``--ros-args``) wiring a node to a camera style.

    Parameters
    ----------
    style : {'zed', 'bumblebee'}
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
    if style == 'bumblebee':
        args += ['-p', 'depth_mode:=disparity']
    return args
