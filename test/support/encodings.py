"""The raw ``sensor_msgs/Image`` encodings, written down independently of the converters.

Kept apart from :data:`sdp_ros.messages.image_io.ENCODINGS` so that a test comparing the two
notices an encoding dropped from (or added to) the converter.
"""
from __future__ import annotations

#: The raw ``sensor_msgs/Image`` encodings the converters must handle, written down from
#: ``sensor_msgs/image_encodings.hpp`` independently of ``image_io.ENCODINGS`` (so a test that
#: compares the two notices an encoding dropped from the converter): name -> (numpy dtype of
#: one channel, channels, how ``image_to_bgr`` / ``image_to_depth_m`` read it). Kinds: ``bgr``,
#: ``rgb``, ``bgra``, ``rgba`` (channel orders), ``mono`` (grey), ``mono16`` (grey, and depth
#: in mm), ``bayer_<pattern>`` (mosaic named from the top-left 2x2 block), ``depth_mm``,
#: ``depth_m``. The OpenCV-style names ``8UC3`` / ``8UC4`` are read as BGR / BGRA (cv_bridge).
RAW_ENCODINGS: dict[str, tuple[str, int, str]] = {
    'rgb8': ('u1', 3, 'rgb'),
    'bgr8': ('u1', 3, 'bgr'),
    'rgba8': ('u1', 4, 'rgba'),
    'bgra8': ('u1', 4, 'bgra'),
    'mono8': ('u1', 1, 'mono'),
    'mono16': ('u2', 1, 'mono16'),
    'bayer_rggb8': ('u1', 1, 'bayer_rggb'),
    'bayer_bggr8': ('u1', 1, 'bayer_bggr'),
    'bayer_gbrg8': ('u1', 1, 'bayer_gbrg'),
    'bayer_grbg8': ('u1', 1, 'bayer_grbg'),
    '8UC1': ('u1', 1, 'mono'),
    '8UC3': ('u1', 3, 'bgr'),
    '8UC4': ('u1', 4, 'bgra'),
    '16UC1': ('u2', 1, 'depth_mm'),
    '32FC1': ('f4', 1, 'depth_m'),
}
