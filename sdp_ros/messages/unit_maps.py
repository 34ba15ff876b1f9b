"""Maps of values in [0, 1] (saliency) as 8-bit images: one quantisation for every node.

A saliency map is a float array; consumers that display or record it want a ``mono8`` image.
Every node publishes it the same way, ``round(255 * clip(S, 0, 1))``, so recorded maps of
different methods compare pixel for pixel. Message types only, no rclpy.
"""
from __future__ import annotations

import numpy as np
from sensor_msgs.msg import Image
from std_msgs.msg import Header

from sdp_ros.messages.image_io import mono8_to_image

__all__ = ['unit_map_to_mono8', 'unit_map_to_uint8']


def unit_map_to_uint8(values: np.ndarray) -> np.ndarray:
    """``(H, W)`` float map -> ``(H, W) uint8`` ``round(255 * clip(values, 0, 1))``.

    Rounding is numpy's round-half-to-even (:func:`numpy.rint`).
    """
    return np.rint(np.clip(values, 0.0, 1.0) * 255.0).astype(np.uint8)


def unit_map_to_mono8(values: np.ndarray, header: Header | None) -> Image:
    """``(H, W)`` float map in [0, 1] -> ``mono8`` Image (:func:`unit_map_to_uint8`)."""
    return mono8_to_image(unit_map_to_uint8(values), header)
