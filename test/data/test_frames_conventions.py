"""Frames folders as other datasets store them: depth units other than millimetres.

``intrinsics.json``'s ``depth_scale_m_per_unit`` is the depth PNG's unit (0.1 mm for some
RealSense exports, 0.2 mm for TUM); without it the unit is 1 mm (REP 118). Values chosen so
that any other unit gives other metres, and 0 stays "no data" whatever the unit.
"""
from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from sdp_ros.data.frames import iter_frames_folder

RAW = np.array([[0, 1, 20000], [50000, 65535, 7]], np.uint16)


def _folder(root: Path, scale: float | None) -> Path:
    root.mkdir()
    cv2.imwrite(str(root / 'f1_rgb.png'), np.full((2, 3, 3), 90, np.uint8))
    cv2.imwrite(str(root / 'f1_depth_mm.png'), RAW)
    if scale is not None:
        intr = {'fx': 500.0, 'fy': 501.0, 'cx': 1.0, 'cy': 0.5, 'depth_scale_m_per_unit': scale}
        (root / 'intrinsics.json').write_text(json.dumps(intr))
    return root


@pytest.mark.parametrize('scale', [None, 0.001, 0.0001, 0.0002])
def test_depth_png_units(tmp_path: Path, scale: float | None) -> None:
    frame = next(iter_frames_folder(_folder(tmp_path / 'frames', scale)))
    unit = 0.001 if scale is None else scale
    want = np.where(RAW > 0, RAW.astype(np.float64) * unit, np.nan)
    np.testing.assert_allclose(frame.depth_m, want, rtol=1e-6)
    assert frame.metric_depth
    assert frame.intrinsics == (None if scale is None else (500.0, 501.0, 1.0, 0.5))
    # 65535 units: 65.5 m in mm, 6.55 m in 0.1 mm -- beyond 20 m is kept as depth
    assert frame.depth_m[1, 1] == pytest.approx(65535 * unit, rel=1e-6)
