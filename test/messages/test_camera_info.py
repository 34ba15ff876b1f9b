"""Tests of sdp_ros.messages.camera_info: CameraInfo -> Intrinsics, image_proc's crop rule."""
from __future__ import annotations

import math

from builtin_interfaces.msg import Time
import numpy as np
import pytest
from sensor_msgs.msg import CameraInfo
from std_msgs.msg import Header

from sdp_ros.algorithms.camera import Intrinsics
from sdp_ros.messages import camera_info
from sdp_ros.messages.image_io import ImageConversionError


def header(frame_id: str = 'cam') -> Header:
    return Header(stamp=Time(sec=12, nanosec=345), frame_id=frame_id)


def make_info(fx: float = 500.0, fy: float = 510.0, w: int = 640, h: int = 480) -> CameraInfo:
    info = CameraInfo(header=header('cam_optical'), width=w, height=h)
    info.k = [fx, 0.0, 320.5, 0.0, fy, 240.5, 0.0, 0.0, 1.0]
    info.p = [fx, 0.0, 320.5, 0.0, 0.0, fy, 240.5, 0.0, 0.0, 0.0, 1.0, 0.0]
    info.d = [0.1, -0.2, 0.0, 0.0, 0.05]
    info.distortion_model = 'plumb_bob'
    return info



def test_camera_info_to_intrinsics() -> None:
    intr = camera_info.camera_info_to_intrinsics(make_info())
    assert intr == Intrinsics(500.0, 510.0, 320.5, 240.5, 640, 480, 'cam_optical')
    np.testing.assert_array_equal(intr.k_matrix()[0], [500.0, 0.0, 320.5])
    # ROI and binning are not applied: the intrinsics are those of the full image.
    info = make_info()
    info.binning_x, info.roi.x_offset, info.roi.width = 2, 100, 200
    assert camera_info.camera_info_to_intrinsics(info) == intr
    info = make_info()
    info.k = info.k[:8]
    with pytest.raises(ImageConversionError, match='K must have 9 entries, got 8'):
        camera_info.camera_info_to_intrinsics(info)


@pytest.mark.parametrize('fx, fy', [(0.0, 500.0), (500.0, -1.0), (math.nan, 500.0),
                                    (500.0, math.inf)])
def test_camera_info_bad_focal_rejected(fx: float, fy: float) -> None:
    with pytest.raises(ImageConversionError, match='must be finite and > 0'):
        camera_info.camera_info_to_intrinsics(make_info(fx=fx, fy=fy))



def test_crop_camera_info_from_info_follows_image_proc() -> None:
    info = make_info()
    crop_header = header('cam_optical')
    out = camera_info.crop_camera_info(info, crop_header, 100, 50, 200, 120, 640, 480)
    assert (out.width, out.height) == (640, 480)  # full sensor size kept
    assert (out.roi.x_offset, out.roi.y_offset, out.roi.width, out.roi.height) == (
        100, 50, 200, 120)
    assert out.roi.do_rectify and (out.binning_x, out.binning_y) == (1, 1)
    np.testing.assert_array_equal(out.k, info.k)
    np.testing.assert_array_equal(out.p, info.p)
    assert list(out.d) == list(info.d) and out.distortion_model == 'plumb_bob'
    assert out.header == crop_header and out.header is not crop_header
    full = camera_info.crop_camera_info(info, crop_header, 0, 0, 640, 480, 640, 480)
    assert not full.roi.do_rectify
    with pytest.raises(ImageConversionError, match='not inside'):
        camera_info.crop_camera_info(info, crop_header, 600, 0, 50, 10, 640, 480)
    with pytest.raises(ImageConversionError, match='not inside'):
        camera_info.crop_camera_info(info, crop_header, 0, 0, 0, 10, 640, 480)



def test_crop_camera_info_from_intrinsics() -> None:
    intr = Intrinsics(400.0, 400.0, 319.5, 239.5, 640, 480, 'cam')
    out = camera_info.crop_camera_info(intr, header(), 10, 20, 30, 40, 640, 480)
    assert list(out.k) == [400.0, 0.0, 319.5, 0.0, 400.0, 239.5, 0.0, 0.0, 1.0]
    assert list(out.p)[:4] == [400.0, 0.0, 319.5, 0.0] and list(out.d) == [0.0] * 5
    assert (out.roi.x_offset, out.roi.y_offset, out.roi.width, out.roi.height) == (
        10, 20, 30, 40)
    # The crop intrinsics derived from it map a crop pixel back to the same ray.
    assert camera_info.camera_info_to_intrinsics(out).cx - out.roi.x_offset == pytest.approx(309.5)



def test_crop_camera_info_boundaries_and_binning() -> None:
    info = make_info(w=640, h=480)
    hd = header()
    edge = camera_info.crop_camera_info(info, hd, 600, 400, 40, 80, 640, 480)  # touches the corner
    assert (edge.roi.x_offset, edge.roi.y_offset, edge.roi.width, edge.roi.height) == (
        600, 400, 40, 80)
    for x, y, w, h in ((601, 0, 40, 10), (0, 401, 10, 80), (-1, 0, 10, 10), (0, -1, 10, 10),
                       (0, 0, 10, 0), (0, 0, 641, 10), (0, 0, 10, 481)):
        with pytest.raises(ImageConversionError, match='is not inside the 640x480 image'):
            camera_info.crop_camera_info(info, hd, x, y, w, h, 640, 480)
    for fw, fh in ((0, 480), (640, 0)):
        with pytest.raises(ImageConversionError, match=f'full size must be > 0, got {fw}x{fh}'):
            camera_info.crop_camera_info(info, hd, 0, 0, 1, 1, fw, fh)
    with pytest.raises(ImageConversionError, match='integer arguments required'):
        camera_info.crop_camera_info(info, hd, True, 0, 1, 1, 640, 480)  # type: ignore[arg-type]
    with pytest.raises(ImageConversionError, match='integer arguments required'):
        camera_info.crop_camera_info(info, hd, 0, 0, 1.0, 1, 640, 480)  # type: ignore[arg-type]
    full_w = camera_info.crop_camera_info(info, hd, 0, 0, 640, 10, 640, 480)
    assert full_w.roi.do_rectify  # narrower in one direction only is still a crop
    full_h = camera_info.crop_camera_info(info, hd, 0, 0, 10, 480, 640, 480)
    assert full_h.roi.do_rectify
    # A binned camera with an ROI already (image_proc: offsets and sizes in full-sensor
    # pixels, binning kept, an upstream do_rectify kept).
    info.binning_x, info.binning_y = 2, 3
    info.roi.x_offset, info.roi.y_offset, info.roi.do_rectify = 8, 9, True
    out = camera_info.crop_camera_info(info, hd, 10, 20, 30, 40, 640, 480)
    assert (out.binning_x, out.binning_y) == (2, 3)
    assert (out.roi.x_offset, out.roi.y_offset, out.roi.width, out.roi.height) == (
        8 + 20, 9 + 60, 60, 120)
    full = camera_info.crop_camera_info(info, hd, 0, 0, 640, 480, 640, 480)
    assert full.roi.do_rectify  # kept from the input
    assert list(full.r) == list(info.r) and list(full.d) == list(info.d)
    intr = camera_info.crop_camera_info(Intrinsics(10.0, 20.0, 3.0, 4.0, 640, 480), None, 0, 0,
                                        640, 480, 640, 480)
    assert not intr.roi.do_rectify and (intr.binning_x, intr.binning_y) == (1, 1)
    assert intr.distortion_model == 'plumb_bob'
    assert list(intr.r) == [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    assert list(intr.p) == [10.0, 0.0, 3.0, 0.0, 0.0, 20.0, 4.0, 0.0, 0.0, 0.0, 1.0, 0.0]
    assert intr.header == Header()



def test_crop_camera_info_smallest_crop_and_image() -> None:
    info = make_info(w=1, h=1)
    one = camera_info.crop_camera_info(info, header(), 0, 0, 1, 1, 1, 1)
    assert (one.width, one.height, one.roi.width, one.roi.height) == (1, 1, 1, 1)
    assert not one.roi.do_rectify
    px = camera_info.crop_camera_info(make_info(), header(), 5, 7, 1, 1, 640, 480)
    assert (px.roi.x_offset, px.roi.y_offset, px.roi.width, px.roi.height) == (5, 7, 1, 1)

