"""unit_map_to_uint8 / unit_map_to_mono8: saliency maps in [0, 1] as mono8 images."""
from __future__ import annotations

from builtin_interfaces.msg import Time
import numpy as np
from std_msgs.msg import Header

from sdp_ros.messages import image_io
from sdp_ros.messages.unit_maps import unit_map_to_mono8, unit_map_to_uint8


def test_quantisation_clips_and_rounds_half_to_even() -> None:
    values = np.array([[-0.5, 0.0, 0.25, 0.5, 1.0, 3.0],
                       [1 / 255, 0.4 / 255, 0.6 / 255, 254.5 / 255, np.float32(0.999), 0.75]])
    got = unit_map_to_uint8(values)
    assert got.dtype == np.uint8 and got.shape == values.shape
    np.testing.assert_array_equal(got, [[0, 0, 64, 128, 255, 255], [1, 0, 1, 254, 255, 191]])


def test_float32_map_matches_the_float64_rule() -> None:
    rng = np.random.default_rng(3)
    m = rng.normal(0.5, 0.5, (13, 17)).astype(np.float32)
    np.testing.assert_array_equal(unit_map_to_uint8(m),
                                  np.rint(np.clip(m, 0.0, 1.0) * 255.0).astype(np.uint8))


def test_mono8_image_carries_the_map_and_the_header() -> None:
    m = np.linspace(0.0, 1.0, 12, dtype=np.float64).reshape(3, 4)
    header = Header(stamp=Time(sec=5, nanosec=7), frame_id='cam')
    msg = unit_map_to_mono8(m, header)
    assert (msg.encoding, msg.height, msg.width, msg.step) == ('mono8', 3, 4, 4)
    assert msg.header.frame_id == 'cam' and msg.header.stamp.nanosec == 7
    np.testing.assert_array_equal(image_io.image_to_array(msg), unit_map_to_uint8(m))
