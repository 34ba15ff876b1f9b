"""Tests of the Bumblebee-style desk generator and the Motorcycle stereo source."""
from __future__ import annotations

import numpy as np
import pytest

from sdp_ros.data import synth_desk as sd
from sdp_ros.data.synth_common import SynthFrame

W, H = 320, 240           # small frames keep the suite fast


def _frames(sequence: str, n: int, seed: int = 0, w: int = W, h: int = H) -> list[SynthFrame]:
    _cam, it = sd.generate(sequence, n_frames=n, seed=seed, width=w, height=h)
    return list(it)


@pytest.fixture(scope='module')
def occl_frames() -> list[SynthFrame]:
    return _frames('occlusion', 5, seed=1)


@pytest.fixture(scope='module')
def illum_frames() -> list[SynthFrame]:
    return _frames('illumination', 4, seed=2)


@pytest.fixture(scope='module')
def view_frames() -> list[SynthFrame]:
    return _frames('viewpoint', 3, seed=0)


def test_cameras() -> None:
    c = sd.BUMBLEBEE_CAMERA
    assert (c.width, c.height, c.cx, c.cy, c.baseline_m) == (1024, 768, 512.0, 384.0, 0.12)
    assert c.fx == pytest.approx(800.0) and c.fy == pytest.approx(800.0)
    assert c.frame_id == 'camera_left_optical_frame'
    small, _ = sd.generate('viewpoint', 1, width=512, height=384)
    assert (small.width, small.height) == (512, 384)
    assert small.fx == pytest.approx(400.0) and small.cx == pytest.approx(256.0)
    m = sd.motorcycle_camera()
    assert (m.width, m.height) == (741, 500)
    assert m.fx == pytest.approx(3979.911 / 4) and m.baseline_m == pytest.approx(0.193001)


def test_deterministic_bit_identical() -> None:
    a = _frames('occlusion', 3, seed=5, w=192, h=144)
    b = _frames('occlusion', 3, seed=5, w=192, h=144)
    for fa, fb in zip(a, b, strict=True):
        assert fa.stamp_ns == fb.stamp_ns
        assert fa.color_bgr.tobytes() == fb.color_bgr.tobytes()
        assert fa.disparity_px.tobytes() == fb.disparity_px.tobytes()
        assert fa.depth_m.tobytes() == fb.depth_m.tobytes()
        assert fa.instance_mask.tobytes() == fb.instance_mask.tobytes()
        assert fa.salient_mask.tobytes() == fb.salient_mask.tobytes()
        assert [o.to_json() for o in fa.objects] == [o.to_json() for o in fb.objects]
        assert fa.meta == fb.meta
    c = _frames('occlusion', 1, seed=6, w=192, h=144)
    assert c[0].color_bgr.tobytes() != a[0].color_bgr.tobytes()


@pytest.mark.parametrize('sequence', sd.SEQUENCES)
def test_shapes_dtypes_meta(sequence: str) -> None:
    cam, it = sd.generate(sequence, n_frames=2, seed=0, fps=5.0, width=W, height=H,
                          start_ns=1000)
    frames = list(it)
    assert len(frames) == 2
    assert [f.stamp_ns for f in frames] == [1000, 1000 + 200_000_000]
    for i, f in enumerate(frames):
        assert f.color_bgr.shape == (H, W, 3) and f.color_bgr.dtype == np.uint8
        assert f.depth_m.shape == (H, W) and f.depth_m.dtype == np.float32
        assert f.disparity_px.shape == (H, W) and f.disparity_px.dtype == np.float32
        assert f.instance_mask.shape == (H, W) and f.instance_mask.dtype == np.uint16
        assert f.salient_mask.shape == (H, W) and f.salient_mask.dtype == bool
        assert set(f.meta) == {'sequence', 'illumination', 'frame_index'}
        assert f.meta['sequence'] == sequence and f.meta['frame_index'] == i
        assert f.meta['illumination'] in ('bright', 'dim')
        # holes are 0.0 in disparity and NaN in depth, never negative / NaN disparity
        assert np.all(np.isfinite(f.disparity_px)) and np.all(f.disparity_px >= 0)
        assert np.array_equal(np.isnan(f.depth_m), f.disparity_px <= 0)
        # 1/16 px quantisation
        q = f.disparity_px * 16.0
        assert np.array_equal(q, np.round(q))
        assert cam.frame_id == 'camera_left_optical_frame'


def test_holes_exist_but_bounded(view_frames: list[SynthFrame],
                                 occl_frames: list[SynthFrame]) -> None:
    for f in view_frames + occl_frames:
        frac = float(np.mean(f.disparity_px <= 0))
        assert 0.03 < frac < 0.40, frac


def test_hole_causes() -> None:
    layout = sd.make_layout(0)
    cam = sd.bumblebee_camera(W, H)
    r = sd.render_rgbd_desk(layout, sd.camera_pose(0.0), 'bright', 0, cam)
    for cause in ('occlusion', 'border', 'textureless', 'speckle'):
        assert r.holes[cause].any(), cause
    assert np.array_equal(r.disparity_px <= 0, np.logical_or.reduce(list(r.holes.values())))
    # border: exactly the pixels that map outside the right image
    d_true = cam.fx * cam.baseline_m / r.depth_true_m
    u = np.arange(W)[None, :]
    assert np.array_equal(r.holes['border'], u - d_true < 0)
    # occlusion shadows lie left of a nearer surface: some pixel to the right maps at (within
    # the 2-pixel splat and 1 px tolerance) or left of the pixel's right-image position
    xr = u - d_true
    right_min = np.minimum.accumulate(xr[:, ::-1], axis=1)[:, ::-1]
    right_min = np.concatenate([right_min[:, 1:], np.full((H, 1), np.inf)], axis=1)
    assert np.all(right_min[r.holes['occlusion']] < xr[r.holes['occlusion']] + 1.5)
    # and they sit next to depth discontinuities (within the jump width)
    ys, xs = np.nonzero(r.holes['occlusion'])
    jump = np.zeros(len(xs), bool)
    for k in range(1, 60):
        xx = np.clip(xs + k, 0, W - 1)
        jump |= d_true[ys, xx] > d_true[ys, xs] + 2.0
    assert jump.mean() > 0.95


def test_disparity_is_fx_T_over_Z() -> None:
    layout = sd.make_layout(3)
    cam = sd.bumblebee_camera(W, H)
    r = sd.render_rgbd_desk(layout, sd.camera_pose(0.1), 'dim', 7, cam)
    valid = r.disparity_px > 0
    assert valid.mean() > 0.6
    expected = cam.fx * cam.baseline_m / r.depth_true_m.astype(np.float64)
    err = r.disparity_px[valid] - expected[valid]
    assert abs(float(np.median(err))) < 0.05
    assert 0.05 < float(np.std(err)) < 0.35          # ~0.15 px noise + 1/16 px quantum
    assert float(np.max(np.abs(err))) < 1.5
    depth = cam.fx * cam.baseline_m / r.disparity_px[valid].astype(np.float64)
    np.testing.assert_allclose(r.depth_m[valid], depth, rtol=1e-5)
    # scene scale of the paper's robot set-up: objects 0.6-1.5 m, wall 1.5-3 m
    for o in r.objects:
        assert 0.6 <= o.distance_m <= 1.5, o
    wall_depth = r.depth_true_m[:5][r.instance_mask[:5] == 0]
    assert 1.5 < float(np.median(wall_depth)) < 3.0


def test_salient_mask_and_objects(view_frames: list[SynthFrame],
                                  occl_frames: list[SynthFrame]) -> None:
    for f in view_frames + occl_frames:
        ids = [o.instance_id for o in f.objects if o.salient]
        assert len(ids) >= 5
        assert np.array_equal(f.salient_mask, np.isin(f.instance_mask, ids))
        present = set(np.unique(f.instance_mask)) - {0}
        assert present <= {o.instance_id for o in f.objects}
        vis = sd.visible_bboxes(f)
        for o in f.objects:
            m = f.instance_mask == o.instance_id
            assert (o.visible_fraction > 0) == bool(m.any())
            assert 0.0 <= o.visible_fraction <= 1.0
            if m.any():    # amodal box (clipped to the image) contains the visible box
                x, y, w, h = o.bbox_xywh
                vx, vy, vw, vh = vis[o.instance_id]
                assert x <= vx and y <= vy and vx + vw <= x + w and vy + vh <= y + h
    cats = {o.category for o in view_frames[0].objects}
    assert {'notebook', 'book', 'cup', 'box', 'bottle'} <= cats


def test_illumination_two_levels(illum_frames: list[SynthFrame]) -> None:
    assert [f.meta['illumination'] for f in illum_frames] == ['bright', 'bright', 'dim', 'dim']
    means = [float(f.color_bgr.mean()) for f in illum_frames]
    assert min(means[:2]) > max(means[2:]) + 15.0
    assert abs(means[0] - means[1]) < 5.0 and abs(means[2] - means[3]) < 5.0
    # same viewpoint in both halves: identical geometry, different light
    assert np.array_equal(illum_frames[0].instance_mask, illum_frames[2].instance_mask)
    # the dim light is also warmer (less blue relative to red)
    b, r = [], []
    for f in illum_frames:
        b.append(f.color_bgr[..., 0].mean())
        r.append(f.color_bgr[..., 2].mean())
    assert b[2] / r[2] < b[0] / r[0]


def test_occlusion_lowers_visible_fraction(occl_frames: list[SynthFrame]) -> None:
    first = {o.instance_id: o.visible_fraction for o in occl_frames[0].objects if o.salient}
    drops = []
    hands = []
    for f in occl_frames[1:]:
        for o in f.objects:
            if o.salient:
                drops.append(first[o.instance_id] - o.visible_fraction)
            else:
                hands.append(o)
    assert max(drops) > 0.2
    assert hands and all(h.category == 'hand' and not h.salient for h in hands)
    hand_id = hands[0].instance_id
    assert any((f.instance_mask == hand_id).any() for f in occl_frames)
    assert not any(f.salient_mask[f.instance_mask == hand_id].any() for f in occl_frames)
    # the static camera: table objects do not move between frames (amodal boxes equal)
    boxes0 = {o.instance_id: o.bbox_xywh for o in occl_frames[0].objects}
    for o in occl_frames[-1].objects:
        if o.salient:
            assert o.bbox_xywh == boxes0[o.instance_id]


def test_viewpoint_moves_camera(view_frames: list[SynthFrame]) -> None:
    a, b = view_frames[0], view_frames[-1]
    assert np.mean(a.instance_mask != b.instance_mask) > 0.01
    assert all(f.meta['illumination'] == 'bright' for f in view_frames)


def test_invalid_arguments() -> None:
    with pytest.raises(ValueError):
        sd.generate('kitchen')
    with pytest.raises(ValueError):
        sd.generate('viewpoint', n_frames=0)
    with pytest.raises(ValueError):
        sd.DeskRenderConfig(texture_window=4)
    with pytest.raises(ValueError):
        sd.DeskRenderConfig(speckle_fraction=0.7)
    with pytest.raises(ValueError):
        sd.motorcycle(num_disparities=50)
    with pytest.raises(ValueError):
        sd.render_rgbd_desk(sd.make_layout(0), sd.camera_pose(), 'sunset', 0,
                            sd.bumblebee_camera(64, 48))


def test_full_size_frame_compresses() -> None:
    zstd = pytest.importorskip('zstandard')
    _cam, it = sd.generate('viewpoint', n_frames=1, seed=0)
    f = next(it)
    assert f.color_bgr.shape == (768, 1024, 3)
    comp = zstd.ZstdCompressor(level=10)
    assert len(comp.compress(f.color_bgr.tobytes())) < 450_000
    assert len(comp.compress(f.disparity_px.tobytes())) < 400_000


def test_motorcycle_sgbm_matches_ground_truth() -> None:
    data = pytest.importorskip('skimage.data')
    try:
        left = data.stereo_motorcycle()[0]
    except Exception as exc:     # distro packages may ship scikit-image without its data
        pytest.skip(f'scikit-image stereo data unavailable: {exc}')
    cam, it = sd.motorcycle(n_frames=2, fps=10.0, start_ns=0)
    frames = list(it)
    assert [f.stamp_ns for f in frames] == [0, 100_000_000]
    f = frames[0]
    assert f.color_bgr.shape == (500, 741, 3) and f.color_bgr.dtype == np.uint8
    assert np.array_equal(f.color_bgr, left[..., ::-1])                 # RGB -> BGR
    assert f.meta == {'sequence': 'motorcycle'} and f.objects == [] and f.salient_mask is None
    assert f.instance_mask.dtype == np.uint16 and not f.instance_mask.any()
    d = f.disparity_px
    assert d.dtype == np.float32
    holes = d <= 0
    assert 0.02 < holes.mean() < 0.3                                   # real SGBM failures
    assert holes[:, :60].all()                                         # no match range there
    gt = sd.motorcycle_ground_truth_disparity()
    assert gt.shape == (500, 741)
    both = ~holes & np.isfinite(gt)
    err = np.abs(d[both] - gt[both])
    assert float(np.median(err)) < 0.5
    assert float(np.mean(err > 2.0)) < 0.15
    # metric depth: Middlebury Motorcycle spans ~2.1-5 m (GT d + doffs = 38.3-91 px)
    z = f.depth_m[both]
    lo, hi = np.percentile(z, [1, 99])
    assert 2.0 < lo < 2.6 and 4.0 < hi < 5.5
    zgt = cam.fx * cam.baseline_m / gt[np.isfinite(gt)]
    assert 2.0 < float(zgt.min()) and float(zgt.max()) < 5.1
    np.testing.assert_allclose(f.depth_m[~holes], cam.fx * cam.baseline_m / d[~holes],
                               rtol=1e-5)
    assert np.array_equal(frames[1].disparity_px, d)
