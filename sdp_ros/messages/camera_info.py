"""Conversion between ``sensor_msgs/CameraInfo`` and the package's camera model.

:func:`camera_info_to_intrinsics` reads ``K`` into :class:`sdp_ros.algorithms.camera.Intrinsics`
(the one camera model of the package); :func:`crop_camera_info` writes the CameraInfo of a crop
in image_proc's ``crop_decimate`` convention (the full camera's size and calibration, the crop
in ``roi``), so that consumers of the crops the nodes publish can map crop pixels to camera
rays with the standard ROS tools. Malformed calibrations raise
:class:`~sdp_ros.messages.image_io.ImageConversionError`. Message types only, no rclpy.
"""
from __future__ import annotations

import numpy as np
from sensor_msgs.msg import CameraInfo
from std_msgs.msg import Header

from sdp_ros.algorithms.camera import Intrinsics
from sdp_ros.messages.image_io import ImageConversionError, copy_header

__all__ = ['camera_info_to_intrinsics', 'crop_camera_info']


def camera_info_to_intrinsics(msg: CameraInfo) -> Intrinsics:
    """``sensor_msgs/CameraInfo`` -> :class:`Intrinsics` from ``K`` (row-major 3x3).

    Width / height are copied (0 = unknown, as some drivers send). ROI and binning are not
    applied: the result describes the full-resolution image that ``K`` refers to.

    Raises
    ------
    ImageConversionError
        ``K`` does not have 9 entries, or ``fx`` / ``fy`` not finite and > 0.
    """
    k = [float(v) for v in msg.k]
    if len(k) != 9:
        raise ImageConversionError(f'camera_info: K must have 9 entries, got {len(k)}')
    try:
        return Intrinsics(k[0], k[4], k[2], k[5], int(msg.width), int(msg.height),
                          str(msg.header.frame_id))
    except ValueError as exc:
        raise ImageConversionError(f'camera_info: {exc}') from exc


def crop_camera_info(info_or_intrinsics: CameraInfo | Intrinsics, header: Header | None,
                     x: int, y: int, w: int, h: int, full_width: int,
                     full_height: int) -> CameraInfo:
    """CameraInfo describing a crop, following image_proc's ``crop_decimate`` convention.

    The result is the CameraInfo of the *full* camera (``width = full_width``, ``height =
    full_height``; ``K, D, R, P``, distortion model copied from ``info`` if one is given) whose
    ``roi`` holds the crop: as image_proc does, ``binning = max(binning_in, 1)`` (decimation 1),
    ``roi.x_offset += x * binning_x``, ``roi.y_offset += y * binning_y``,
    ``roi.width = w * binning_x``, ``roi.height = h * binning_y`` and ``roi.do_rectify = True``
    when the crop is smaller than the full image. From :class:`Intrinsics`, ``D`` is five zeros
    (plumb_bob, rectified), ``R`` identity and ``P = [K | 0]``.

    Parameters
    ----------
    info_or_intrinsics : sensor_msgs.msg.CameraInfo or Intrinsics
        Calibration of the full image.
    header : std_msgs.msg.Header or None
        Header of the crop (copied, not restamped).
    x, y, w, h : int
        Crop rectangle, pixels of the full image, x/y of the top-left corner.
    full_width, full_height : int
        Size of the full image.
    """
    vals = [x, y, w, h, full_width, full_height]
    if any(isinstance(v, bool) or not isinstance(v, (int, np.integer)) for v in vals):
        raise ImageConversionError(f'crop_camera_info: integer arguments required, got {vals}')
    x, y, w, h, full_width, full_height = (int(v) for v in vals)
    if full_width <= 0 or full_height <= 0:
        raise ImageConversionError(
            f'crop_camera_info: full size must be > 0, got {full_width}x{full_height}')
    if x < 0 or y < 0 or w <= 0 or h <= 0 or x + w > full_width or y + h > full_height:
        raise ImageConversionError(
            f'crop_camera_info: crop (x={x}, y={y}, w={w}, h={h}) is not inside the '
            f'{full_width}x{full_height} image')
    out = CameraInfo()
    out.header = copy_header(header)
    out.width = full_width
    out.height = full_height
    src = info_or_intrinsics
    if isinstance(src, Intrinsics):
        k = [src.fx, 0.0, src.cx, 0.0, src.fy, src.cy, 0.0, 0.0, 1.0]
        out.k = k
        out.d = [0.0] * 5
        out.distortion_model = 'plumb_bob'
        out.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
        out.p = [src.fx, 0.0, src.cx, 0.0, 0.0, src.fy, src.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
        bx = by = 1
        x0 = y0 = 0
        do_rectify = False
    else:
        out.k = [float(v) for v in src.k]
        out.d = [float(v) for v in src.d]
        out.distortion_model = str(src.distortion_model)
        out.r = [float(v) for v in src.r]
        out.p = [float(v) for v in src.p]
        bx = max(int(src.binning_x), 1)
        by = max(int(src.binning_y), 1)
        x0 = int(src.roi.x_offset)
        y0 = int(src.roi.y_offset)
        do_rectify = bool(src.roi.do_rectify)
    out.binning_x = bx
    out.binning_y = by
    out.roi.x_offset = x0 + x * bx
    out.roi.y_offset = y0 + y * by
    out.roi.width = w * bx
    out.roi.height = h * by
    out.roi.do_rectify = do_rectify or (w != full_width or h != full_height)
    return out

