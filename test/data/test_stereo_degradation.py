"""The stereo degradation model: its fit on a real stereo pair and what it does to depth."""
from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from skimage import data as skdata

from sdp_ros.data import frames
from sdp_ros.data.stereo_degradation import (
    StereoDegradation,
    degrade_depth,
    degrade_frames_folder,
    fit_stereo_degradation,
    hole_probability,
)


def _scene(h: int = 120, w: int = 160) -> tuple[np.ndarray, np.ndarray]:
    """A wall at 3 m with a box at 1 m; textured left half, flat right half."""
    z = np.full((h, w), 3.0, np.float32)
    z[40:90, 50:110] = 1.0
    rng = np.random.default_rng(1)
    gray = np.full((h, w), 128, np.uint8)
    gray[:, : w // 2] = rng.integers(0, 255, (h, w // 2), dtype=np.uint8)
    return z, gray


def test_fit_on_the_motorcycle_pair_gives_a_stereo_like_model() -> None:
    left, right, disp = skdata.stereo_motorcycle()
    gl = cv2.cvtColor(left, cv2.COLOR_RGB2GRAY)
    gr = cv2.cvtColor(right, cv2.COLOR_RGB2GRAY)
    gt = np.nan_to_num(disp, nan=0.0).astype(np.float32)
    model, report = fit_stereo_degradation(gl, gr, gt, num_disparities=96, block_size=11)
    assert model.edge_hole_p > model.far_hole_p  # holes gather along depth edges
    assert 0 < report['matched_share'] < 1 and report['decay_px'] >= 1
    assert model.smooth_frac == pytest.approx(5 / gt.shape[1], abs=1e-4)


def test_degraded_depth_is_quantised_holey_and_deterministic() -> None:
    z, gray = _scene()
    model = StereoDegradation(levels=8, band_frac=0.1)
    out = degrade_depth(z, gray, model, seed=3)
    assert out.shape == z.shape and out.dtype == np.float32
    assert np.array_equal(out, degrade_depth(z, gray, model, seed=3), equal_nan=True)
    assert not np.array_equal(out, degrade_depth(z, gray, model, seed=4), equal_nan=True)
    assert np.isnan(out[:, :16]).all()  # the left band
    vals = np.unique(out[np.isfinite(out)])
    assert 1 < vals.size <= 8  # at most `levels` disparity levels
    assert np.nanmin(out) >= 0.99 and np.nanmax(out) <= 3.01
    assert np.isnan(out).mean() > 0.1


def test_input_holes_stay_holes_and_empty_input() -> None:
    z, gray = _scene()
    z[0:10, 100:120] = np.nan
    z[100:110, 100:120] = 0.0
    out = degrade_depth(z, gray, StereoDegradation(band_frac=0.0, far_hole_p=0.0,
                                                   edge_hole_p=0.0, flat_hole_p=0.0))
    assert np.isnan(out[0:10, 100:120]).all() and np.isnan(out[100:110, 100:120]).all()
    assert np.isfinite(out[20:30, 10:40]).all()  # with zero hole rates nothing else is lost
    assert np.isnan(degrade_depth(np.full((20, 20), np.nan, np.float32),
                                  np.zeros((20, 20), np.uint8))).all()


def test_holes_are_more_likely_near_edges_and_in_flat_areas() -> None:
    m = StereoDegradation()
    p = hole_probability(np.array([0.0, 5.0, 1e9]), np.array([100.0, 100.0, 100.0]), 640, m)
    assert p[0] == pytest.approx(m.edge_hole_p, abs=1e-3) and p[0] > p[1] > p[2]
    assert p[2] == pytest.approx(m.far_hole_p, abs=1e-3)
    flat = hole_probability(np.array([1e9]), np.array([0.0]), 640, m)[0]
    assert flat == pytest.approx(1 - (1 - m.far_hole_p) * (1 - m.flat_hole_p), abs=1e-3)


def test_fattening_moves_the_foreground_edge_outward() -> None:
    z, gray = _scene(120, 400)
    base = StereoDegradation(levels=64, smooth_frac=0.0, band_frac=0.0, far_hole_p=0.0,
                             edge_hole_p=0.0, flat_hole_p=0.0, fatten_frac=0.0)
    fat = StereoDegradation(**{**base.__dict__, 'fatten_frac': 0.01})  # 4 px at 400 wide
    a, b = degrade_depth(z, gray, base), degrade_depth(z, gray, fat)
    near_a, near_b = (a < 2).sum(axis=1)[60], (b < 2).sum(axis=1)[60]
    assert near_a == 60 and near_b == 60 + 2 * 4


@pytest.mark.parametrize('kw', [dict(levels=1), dict(edge_hole_p=1.5), dict(band_frac=1.0),
                                dict(flat_texture=0.0)])
def test_bad_models_rejected(kw: dict) -> None:
    with pytest.raises(ValueError):
        StereoDegradation(**kw)


def test_frames_folder_round_trip(tmp_path: Path) -> None:
    src = tmp_path / 'src'
    src.mkdir()
    z, gray = _scene()
    rgb = cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR)
    cv2.imwrite(str(src / 'a_rgb.png'), rgb)
    cv2.imwrite(str(src / 'a_depth_mm.png'), (z * 1000).astype(np.uint16))
    cv2.imwrite(str(src / 'a_label_objects.png'), (z < 2).astype(np.uint8) * 2)
    (src / 'intrinsics.json').write_text(json.dumps({'fx': 100, 'fy': 100, 'cx': 80,
                                                     'cy': 60}))
    cv2.imwrite(str(src / 'b_rgb.png'), rgb)
    cv2.imwrite(str(src / 'b_depth.png'), np.where(z < 2, 10, 200).astype(np.uint8))
    cv2.imwrite(str(src / 'b_gt.png'), (z < 2).astype(np.uint8) * 255)
    assert degrade_frames_folder(src, tmp_path / 'dst') == 2
    got = {f.name: f for f in frames.iter_frames_folder(tmp_path / 'dst')}
    assert set(got) == {'a', 'b'}
    a = got['a']
    assert np.isnan(a.depth_m).mean() > 0.1 and a.instance_mask is not None
    assert np.nanmax(a.depth_m) <= 3.001 and np.nanmin(a.depth_m) >= 0.999
    b8 = cv2.imread(str(tmp_path / 'dst' / 'b_depth.png'), cv2.IMREAD_UNCHANGED)
    assert b8.dtype == np.uint8 and {10, 200, 255} <= set(np.unique(b8).tolist())
    assert b8.min() >= 10  # smoothing makes ramps between the two depths, never beyond
    assert (tmp_path / 'dst' / 'degradation.json').is_file()
