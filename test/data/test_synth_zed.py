"""Tests of the ZED-style synthetic pedestrian sequences (sdp_ros.data.synth_zed)."""
from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from sdp_ros.data.synth_common import SynthFrame
from sdp_ros.data.synth_zed import ZED_CAMERA, camera_for_size, generate, hog_window_to_person_box


def _frames(scene: str, n: int, seed: int, w: int = 640, h: int = 480) -> list[SynthFrame]:
    _, it = generate(scene, n_frames=n, seed=seed, width=w, height=h)
    return list(it)


def _iou(a, b) -> float:
    ax, ay, aw, ah = (float(v) for v in a)
    bx, by, bw, bh = (float(v) for v in b)
    ix = max(0.0, min(ax + aw, bx + bw) - max(ax, bx))
    iy = max(0.0, min(ay + ah, by + bh) - max(ay, by))
    inter = ix * iy
    return inter / (aw * ah + bw * bh - inter)


@pytest.fixture(scope='module')
def corridor_frames() -> list[SynthFrame]:
    return _frames('corridor', 6, seed=3)


@pytest.fixture(scope='module')
def outdoor_frames() -> list[SynthFrame]:
    return _frames('outdoor', 6, seed=3)


def test_camera_intrinsics():
    assert (ZED_CAMERA.width, ZED_CAMERA.height) == (1280, 720)
    assert ZED_CAMERA.fx == pytest.approx(700.0) and ZED_CAMERA.fy == pytest.approx(700.0)
    assert (ZED_CAMERA.cx, ZED_CAMERA.cy) == (640.0, 360.0)
    assert ZED_CAMERA.frame_id == 'zed_left_camera_frame_optical'
    assert ZED_CAMERA.baseline_m == pytest.approx(0.12)
    cam = camera_for_size(640, 480)
    assert (cam.fx, cam.fy, cam.cx, cam.cy) == (350.0, 350.0, 320.0, 240.0)
    cam, _ = generate('corridor', 1, width=320, height=240)
    assert (cam.width, cam.height, cam.fx) == (320, 240, 175.0)


def test_invalid_arguments():
    with pytest.raises(ValueError):
        generate('kitchen')
    with pytest.raises(ValueError):
        generate('corridor', n_frames=0)
    with pytest.raises(ValueError):
        generate('corridor', fps=0.0)


def test_frames_are_lazy_and_stamped():
    cam, it = generate('corridor', n_frames=3, seed=1, fps=10.0, width=320, height=240,
                       start_ns=1000)
    assert iter(it) is it   # an iterator, not a list
    frames = list(it)
    assert [f.stamp_ns for f in frames] == [1000, 1000 + 100_000_000, 1000 + 200_000_000]
    assert [f.meta['frame_index'] for f in frames] == [0, 1, 2]
    assert all(f.meta['scene'] == 'corridor' for f in frames)


@pytest.mark.parametrize('scene', ['corridor', 'outdoor'])
def test_shapes_and_dtypes(scene, corridor_frames, outdoor_frames):
    frames = corridor_frames if scene == 'corridor' else outdoor_frames
    for f in frames:
        assert f.color_bgr.shape == (480, 640, 3) and f.color_bgr.dtype == np.uint8
        assert f.depth_m.shape == (480, 640) and f.depth_m.dtype == np.float32
        assert f.disparity_px is None
        assert f.instance_mask.shape == (480, 640) and f.instance_mask.dtype == np.uint16
        assert f.meta['scene'] == scene
        cats = {o.category for o in f.objects}
        assert 'person' in cats and 'clutter' in cats


def test_determinism():
    a = _frames('outdoor', 3, seed=11, w=320, h=240)
    b = _frames('outdoor', 3, seed=11, w=320, h=240)
    c = _frames('outdoor', 3, seed=12, w=320, h=240)
    for fa, fb in zip(a, b, strict=True):
        assert np.array_equal(fa.color_bgr, fb.color_bgr)
        assert np.array_equal(fa.depth_m, fb.depth_m, equal_nan=True)
        assert np.array_equal(fa.instance_mask, fb.instance_mask)
        assert [o.to_json() for o in fa.objects] == [o.to_json() for o in fb.objects]
        assert fa.stamp_ns == fb.stamp_ns
    assert not np.array_equal(a[0].color_bgr, c[0].color_bgr)
    assert not np.array_equal(a[0].depth_m, c[0].depth_m, equal_nan=True)


@pytest.mark.parametrize('scene', ['corridor', 'outdoor'])
def test_depth_sensor_model(scene, corridor_frames, outdoor_frames):
    frames = corridor_frames if scene == 'corridor' else outdoor_frames
    for f in frames:
        d = f.depth_m
        fin = np.isfinite(d)
        assert 0.3 < fin.mean() < 0.97      # dense but with holes
        assert np.all(d[fin] > 0)
        max_r = f.meta['max_range_m']
        assert 13.0 <= max_r <= 20.0
        assert np.nanmax(d) <= max_r + 1e-3
        # 1 mm quantisation
        mm = d[fin].astype(np.float64) * 1000.0
        assert np.max(np.abs(mm - np.round(mm))) < 0.01
    if scene == 'outdoor':
        # the sky (top of the image, between facades and trees) has no depth
        top = np.stack([f.depth_m[:20] for f in frames])
        assert np.isnan(top).mean() > 0.3


def test_depth_noise_grows_with_distance():
    """Depth error std follows the stereo law (grows ~ Z**2): far surfaces are noisier."""
    _, it = generate('corridor', 1, seed=2, width=640, height=480)
    f = next(it)
    d = f.depth_m
    # floor rows: the true depth of a floor pixel is constant along a row (no yaw dependence
    # for the ray z-component), so the within-row spread measures the noise; compare a near
    # and a far row of the floor in the image centre (no people/clutter: instance 0)
    def spread(row: int) -> float:
        vals = d[row, 290:350][f.instance_mask[row, 290:350] == 0]
        vals = vals[np.isfinite(vals)]
        return float(np.std(vals)), float(np.median(vals))
    s_near, z_near = spread(470)
    s_far, z_far = spread(300)
    assert z_far > z_near
    assert s_far > s_near


@pytest.mark.parametrize('scene', ['corridor', 'outdoor'])
def test_instance_mask_matches_objects(scene, corridor_frames, outdoor_frames):
    frames = corridor_frames if scene == 'corridor' else outdoor_frames
    for f in frames:
        ids = {o.instance_id for o in f.objects}
        assert len(ids) == len(f.objects)
        present = set(np.unique(f.instance_mask).tolist()) - {0}
        # every visible person/clutter pixel belongs to a listed object (people outside
        # 2-20 m are never rendered)
        assert present <= ids
        for o in f.objects:
            m = f.instance_mask == o.instance_id
            assert m.any()
            x, y, w, h = o.bbox_xywh
            assert w > 0 and h > 0 and x >= 0 and y >= 0 and x + w <= 640 and y + h <= 480
            ys, xs = np.nonzero(m)
            assert xs.min() >= x and xs.max() < x + w and ys.min() >= y and ys.max() < y + h
            assert 0.0 < o.visible_fraction <= 1.0
            if o.category == 'clutter':   # clutter box = tight box of the visible pixels
                assert (xs.min(), ys.min(), xs.max() + 1, ys.max() + 1) == (x, y, x + w, y + h)


def test_people_distances_and_variety():
    frames = _frames('corridor', 8, seed=5, w=320, h=240) + _frames('outdoor', 8, seed=6,
                                                                     w=320, h=240)
    dists = []
    for f in frames:
        people = [o for o in f.objects if o.category == 'person']
        assert 1 <= len(people) <= 6
        for o in people:
            assert 2.0 <= o.distance_m <= 20.0
            dists.append(o.distance_m)
        # pedestrian pixels have depth close to the reported distance
        for o in people:
            m = (f.instance_mask == o.instance_id) & np.isfinite(f.depth_m)
            if m.sum() > 30 and o.distance_m < 10.0:
                assert abs(float(np.median(f.depth_m[m])) - o.distance_m) < 0.2 + 0.03 * \
                    o.distance_m ** 2
    assert max(dists) - min(dists) > 3.0     # several distances
    assert any(o.visible_fraction < 0.95 for f in frames for o in f.objects
               if o.category == 'person')   # some occlusion or truncation


def test_people_stand_out_in_depth(corridor_frames, outdoor_frames):
    """SDP needs depth edges: a person is nearer than its surroundings, with an occlusion
    shadow (no depth) just left of its silhouette, not right of it."""
    checked = 0
    left_nan, right_nan = [], []
    for f in corridor_frames[:3] + outdoor_frames[:3]:
        for o in f.objects:
            if o.category != 'person' or o.visible_fraction < 0.8 or o.distance_m > 10.0:
                continue
            m = f.instance_mask == o.instance_id
            x, y, w, h = o.bbox_xywh
            ring = cv2.dilate(m.astype(np.uint8), np.ones((15, 15), np.uint8)).astype(bool) & ~m
            ring &= f.instance_mask == 0
            ring[y + int(0.8 * h):] = False   # the floor at the feet is as near as the person
            zp = f.depth_m[m]
            zr = f.depth_m[ring]
            zp, zr = zp[np.isfinite(zp)], zr[np.isfinite(zr)]
            if len(zp) < 50 or len(zr) < 50:
                continue
            checked += 1
            assert np.median(zr) - np.median(zp) > 0.5
            for row in range(y + h // 4, y + 3 * h // 4):
                cols = np.flatnonzero(m[row])
                if len(cols) == 0 or cols[0] < 2 or cols[-1] > 636:
                    continue
                if f.instance_mask[row, cols[0] - 1] == 0:
                    left_nan.append(np.isnan(f.depth_m[row, cols[0] - 1]))
                if f.instance_mask[row, cols[-1] + 1] == 0:
                    right_nan.append(np.isnan(f.depth_m[row, cols[-1] + 1]))
    assert checked >= 3
    assert np.mean(left_nan) > 0.6
    assert np.mean(left_nan) > np.mean(right_nan) + 0.3


@pytest.mark.parametrize('scene', ['corridor', 'outdoor'])
def test_small_sizes_do_not_crash(scene):
    for w, h in ((640, 480), (320, 240)):
        cam, it = generate(scene, n_frames=2, seed=9, width=w, height=h)
        for f in it:
            assert f.color_bgr.shape == (h, w, 3)
            assert f.depth_m.shape == (h, w)
        assert cam.fx == pytest.approx(700.0 * w / 1280)


def test_hog_window_to_person_box():
    assert hog_window_to_person_box((0, 0, 64, 128)) == pytest.approx((12.8, 16.0, 38.4, 96.0))


@pytest.mark.timeout(60)
def test_hog_people_detector_finds_pedestrians():
    """OpenCV's default HOG people detector finds a real share of the rendered pedestrians.

    Ground truth: people at <= 13 m, >= 60 % visible, box >= 128 px tall. A detection matches
    with IoU >= 0.5 after removing the HOG window margins (one-to-one assignment). Measured
    rate: 0.69 over 150 frames / 404 people (seeds 0-4, both scenes); on these 6 frames 0.8.
    The threshold leaves a wide margin.
    """
    hog = cv2.HOGDescriptor()
    hog.setSVMDetector(cv2.HOGDescriptor_getDefaultPeopleDetector())
    n_gt = n_hit = n_fp = 0
    for scene in ('corridor', 'outdoor'):
        _, it = generate(scene, n_frames=7, seed=0)
        for i, f in enumerate(it):
            if i % 3:
                continue
            rects, _ = hog.detectMultiScale(f.color_bgr, winStride=(8, 8), padding=(8, 8),
                                            scale=1.05)
            boxes = [hog_window_to_person_box(r) for r in rects]
            people = [o for o in f.objects if o.category == 'person']
            gts = [o for o in people if o.distance_m <= 13.0 and o.visible_fraction >= 0.6
                   and o.bbox_xywh[3] >= 128]
            n_gt += len(gts)
            if gts and boxes:
                iou = np.array([[_iou(g.bbox_xywh, b) for b in boxes] for g in gts])
                r, c = linear_sum_assignment(-iou)
                n_hit += int((iou[r, c] >= 0.5).sum())
            n_fp += sum(1 for b in boxes if not any(_iou(o.bbox_xywh, b) >= 0.3 for o in people))
    print(f'HOG: {n_hit}/{n_gt} people found, {n_fp} false positives')
    assert n_gt >= 10
    assert n_hit / n_gt >= 0.4
    assert n_fp <= 3
