"""Tests of the Salient Depth Partitioning core (sdp_ros.algorithms.sdp and its sdp_* modules;
paper Sec. III, Eq. 1-2, Alg. 1)."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from sdp_ros.algorithms.sdp import (
    bounding_roi,
    depth_edges,
    downscale_depth,
    filter_patches,
    patch_counts,
    rois_to_mask,
    run_sdp,
    salient_depth_partitioning,
    subpartition,
)
from sdp_ros.algorithms.sdp_config import SdpConfig, auto_gamma
from sdp_ros.algorithms.sdp_invalid_depth import prepare_depth
from sdp_ros.algorithms.sdp_support import support_bottom

H, W = 720, 1280


def scene(bg: float = 6.0, boxes: tuple = (), shape: tuple[int, int] = (H, W),
          floor: bool = False) -> np.ndarray:
    """Wall at ``bg`` metres (optionally with a flat floor) plus fronto-parallel boxes.

    ``boxes``: ``(x, y, w, h, z)`` full-resolution rectangles at depth ``z``.
    """
    h, w = shape
    d = np.full((h, w), bg, dtype=np.float32)
    if floor:
        d = floor_depth(bg, shape)
    for x, y, bw, bh, z in boxes:
        d[y:y + bh, x:x + bw] = z
    return d


def floor_depth(wall: float, shape: tuple[int, int] = (H, W), fy: float = 700.0,
                cam_h: float = 1.0) -> np.ndarray:
    """Flat floor seen by a level camera ``cam_h`` m high (ZED-720p-like f_y), wall beyond."""
    h, w = shape
    v = np.arange(h, dtype=np.float64)[:, None] - h / 2.0
    with np.errstate(divide='ignore'):
        z = np.where(v > 0, fy * cam_h / np.maximum(v, 1e-9), np.inf)
    z = np.minimum(z, wall)
    return np.repeat(z, w, axis=1).astype(np.float32)


def contains(roi: tuple[int, int, int, int], box: tuple) -> bool:
    x, y, w, h = roi
    bx, by, bw, bh = box[:4]
    return x <= bx and y <= by and x + w >= bx + bw and y + h >= by + bh


def overlap(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> bool:
    return not (a[0] + a[2] <= b[0] or b[0] + b[2] <= a[0] or a[1] + a[3] <= b[1]
                or b[1] + b[3] <= a[1])


# ------------------------------------------------------------------------------------------
# Config
# ------------------------------------------------------------------------------------------
def test_defaults_and_paper_preset():
    cfg = SdpConfig()
    assert (cfg.patch_size, cfg.rho, cfg.min_height_px, cfg.min_width_px) == (5, 5, 128, 64)
    assert cfg.gamma is None and cfg.gamma_for(1280) == 4
    assert cfg.max_depth_m == 20.0 and cfg.min_depth_m == 0.3 and cfg.margin_px == 0
    # Departures from the paper, measured on the real dev sets (docs/results/sdp.md).
    assert (cfg.roi_mode, cfg.eq1_shifted_grid, cfg.far_hole_size) == ('support', True, 32)
    assert cfg.border_band_frac == 0.2 and cfg.support_search_px == 64
    paper = SdpConfig.paper()
    assert (paper.roi_mode, paper.eq1_shifted_grid, paper.border_band_frac,
            paper.far_hole_size) == ('paper', False, 0.0, 5)
    assert (paper.patch_size, paper.rho, paper.nan_policy) == (5, 5, 'hybrid')
    assert SdpConfig.paper(rho=7, margin_px=3) == SdpConfig.paper().__class__(
        **{**vars(paper), 'rho': 7, 'margin_px': 3})


@pytest.mark.parametrize('kwargs', [
    {'gamma': 0}, {'gamma': 2.5}, {'gamma': True}, {'edge_threshold_m': 0.0},
    {'edge_threshold_m': float('nan')}, {'edge_mode': 'canny'}, {'patch_size': 0},
    {'rho': -1}, {'rho': 25}, {'rho': 2.0}, {'min_height_px': 0}, {'min_width_px': 3.5},
    {'margin_px': -1}, {'min_depth_m': 0.0}, {'max_depth_m': 0.2},
    {'max_depth_m': float('inf')}, {'nan_policy': 'zero'}, {'recursive_split': 1},
    {'eq1_shifted_grid': 'yes'}, {'roi_mode': 'grow'}, {'border_band_frac': -0.1},
    {'border_band_frac': 0.6}, {'border_band_frac': True}, {'support_search_px': -1},
    {'support_search_px': 2.0},
])
def test_config_validation(kwargs):
    with pytest.raises(ValueError):
        SdpConfig(**kwargs)


def test_auto_gamma():
    assert auto_gamma(1280) == 4  # paper
    assert auto_gamma(640) == 2
    assert auto_gamma(320) == 1
    assert auto_gamma(100) == 1
    assert auto_gamma(1920) == 6
    assert auto_gamma(2208) == 7
    with pytest.raises(ValueError):
        auto_gamma(0)


# ------------------------------------------------------------------------------------------
# Sec. III-A: downscale and edges
# ------------------------------------------------------------------------------------------
def test_downscale_samples_top_left_of_blocks():
    d = np.arange(7 * 9, dtype=np.float32).reshape(7, 9)
    s = downscale_depth(d, 4)
    assert s.shape == (2, 3)
    np.testing.assert_array_equal(s, d[::4, ::4])
    assert s.flags['C_CONTIGUOUS'] and s.dtype == np.float32
    big = np.random.default_rng(0).random((720, 1280)).astype(np.float32)
    np.testing.assert_array_equal(
        downscale_depth(big, 4), cv2.resize(big, (320, 180), interpolation=cv2.INTER_NEAREST))
    with pytest.raises(ValueError):
        downscale_depth(d, 0)


def test_prepare_depth_invalid_handling():
    cfg = SdpConfig()
    z = np.full((20, 20), 3.0, dtype=np.float32)
    z[0, 0] = np.inf
    z[0, 1] = 50.0
    z[0, 2] = -np.inf
    z[0, 3] = 0.1
    z[10:13, 10:13] = np.nan
    z[5, 5] = 0.0
    z[6, 6] = -2.0
    out = prepare_depth(z, cfg)
    assert out is not None and np.isfinite(out).all()
    assert out[0, 0] == 20.0 and out[0, 1] == 20.0  # far
    assert out[0, 2] == pytest.approx(0.3) and out[0, 3] == pytest.approx(0.3)  # near
    # Unknown pixels inside a 3 m wall are inpainted with ~3 m.
    np.testing.assert_allclose(out[10:13, 10:13], 3.0, atol=1e-5)
    assert abs(out[5, 5] - 3.0) < 0.1 and abs(out[6, 6] - 3.0) < 0.1  # far row nearby leaks
    assert prepare_depth(np.full((4, 4), np.nan, np.float32), cfg) is None
    far = prepare_depth(z, SdpConfig(nan_policy='far'))
    assert far is not None and far[11, 11] == 20.0


def test_inpainting_keeps_valid_pixels_and_plane():
    rng = np.random.default_rng(1)
    yy, xx = np.mgrid[0:90, 0:160]
    plane = (2.0 + 0.01 * xx + 0.02 * yy).astype(np.float32)
    z = plane.copy()
    holes = rng.random(z.shape) < 0.2
    z[holes] = np.nan
    z[30:50, 60:90] = np.nan  # a large hole
    out = prepare_depth(z, SdpConfig(nan_policy='inpaint'))
    assert out is not None
    np.testing.assert_array_equal(out[~np.isnan(z)], plane[~np.isnan(z)])
    assert np.abs(out - plane).max() < 0.15  # smooth fill, close to the plane


def test_depth_edges_step_and_flat():
    cfg = SdpConfig()
    flat = np.full((40, 60), 4.0, dtype=np.float32)
    assert not depth_edges(flat, cfg).any()
    step = flat.copy()
    step[:, 30:] = 8.0
    e = depth_edges(step, cfg)
    assert e[:, 29].all() and e[:, 30].all()
    assert not e[:, :29].any() and not e[:, 31:].any()


def test_depth_edges_threshold_scales_with_depth_squared():
    # 'inverse' mode: |grad Z| / Z^2 vs edge_threshold_m. A ramp of slope s m/px at depth Z
    # is an edge iff s / Z^2 > thr (approximately, the ramp is short).
    cfg = SdpConfig(edge_threshold_m=0.01)
    xx = np.arange(60, dtype=np.float32)[None, :].repeat(20, axis=0)
    near = (1.0 + 0.005 * (xx - 30)).astype(np.float32)  # 1 m, 5 mm/px -> 0.005 < 0.01
    assert not depth_edges(near, cfg).any()
    near2 = (1.0 + 0.02 * (xx - 30)).astype(np.float32)  # ~1 m, 2 cm/px -> 0.02 > 0.01
    assert depth_edges(near2, cfg)[:, 25:35].all()
    far = (10.0 + 0.5 * (xx - 30)).astype(np.float32)  # 10 m, 0.5 m/px -> 0.005 < 0.01
    assert not depth_edges(far, cfg)[:, 25:35].any()
    # metric mode thresholds |grad Z| directly: the far ramp (0.5 m/px) is an edge.
    assert depth_edges(far, SdpConfig(edge_mode='metric', edge_threshold_m=0.01))[:, 25:35].all()
    # log mode: |grad Z| / Z: 0.5 / 10 = 0.05 > 0.01.
    assert depth_edges(far, SdpConfig(edge_mode='log'))[:, 25:35].all()


def test_floor_and_wall_make_no_edges():
    d = floor_depth(12.0)
    s = downscale_depth(d, 4)
    e = depth_edges(s, SdpConfig())
    # Only the floor / wall junction (a crease, not a step) may respond weakly; no ROI results.
    assert e.sum() < 0.01 * e.size
    assert salient_depth_partitioning(d) == []


# ------------------------------------------------------------------------------------------
# Sec. III-B: Eq. 1
# ------------------------------------------------------------------------------------------
def _naive_eq1(edges: np.ndarray, p: int, rho: int) -> np.ndarray:
    out = np.zeros_like(edges)
    for r in range(0, edges.shape[0], p):
        for c in range(0, edges.shape[1], p):
            blk = edges[r:r + p, c:c + p]
            if blk.sum() > rho:
                out[r:r + p, c:c + p] = blk
    return out


def test_eq1_exactly_rho_erased_rho_plus_one_kept():
    e = np.zeros((10, 15), dtype=bool)
    flat = np.arange(25)
    e[:5, :5].flat[flat[:5]] = True  # patch (0, 0): exactly rho = 5 edges -> erased
    e[:5, 5:10].flat[flat[::4][:6]] = True  # patch (0, 1): rho + 1 = 6 edges -> kept
    e[5:10, 10:15] = True  # patch (1, 2): 25 -> kept
    out = filter_patches(e, 5, 5)
    assert not out[:5, :5].any()
    np.testing.assert_array_equal(out[:5, 5:10], e[:5, 5:10])
    assert out[5:10, 10:15].all()
    assert out.sum() == 6 + 25
    np.testing.assert_array_equal(patch_counts(e, 5), [[5, 6, 0], [0, 0, 25]])


def test_eq1_partial_border_patches_and_reference():
    e = np.zeros((7, 7), dtype=bool)
    e[5:7, 5:7] = True  # the bottom-right partial 2x2 patch holds 4 edges
    assert filter_patches(e, 5, 3)[5:7, 5:7].all()
    assert not filter_patches(e, 5, 4).any()
    rng = np.random.default_rng(2)
    for shape in [(180, 320), (37, 53), (4, 3)]:
        for dens in (0.1, 0.3):
            r = rng.random(shape) < dens
            for p, rho in [(5, 5), (5, 0), (3, 2), (1, 0)]:
                np.testing.assert_array_equal(filter_patches(r, p, rho), _naive_eq1(r, p, rho))


# ------------------------------------------------------------------------------------------
# Sec. III-C: Eq. 2 and Algorithm 1
# ------------------------------------------------------------------------------------------
def test_eq2_bounding_roi():
    m = np.zeros((30, 40), dtype=bool)
    assert bounding_roi(m) is None
    m[5, 7] = True
    m[20, 33] = True
    assert bounding_roi(m) == (5, 21, 7, 34)
    m2 = np.zeros((30, 40), dtype=np.uint8)
    m2[0, 39] = 1
    assert bounding_roi(m2) == (0, 1, 39, 40)


def test_alg1_gap_larger_than_T_splits_gap_equal_T_does_not():
    T = 4
    p = np.zeros(30, dtype=bool)
    p[2:6] = True
    p[11:14] = True  # gap 6..10 = 5 empty entries > T -> split
    p[18:20] = True  # gap 14..17 = 4 empty entries == T -> no split
    assert subpartition(p, T) == [(2, 6), (11, 20)]
    assert subpartition(p, 5) == [(2, 20)]
    assert subpartition(p, 3) == [(2, 6), (11, 14), (18, 20)]
    assert subpartition(np.zeros(5, dtype=bool), 1) == []
    assert subpartition([False, True, True, False], 0) == [(1, 3)]
    assert subpartition([True, False, True], 0) == [(0, 1), (2, 3)]
    with pytest.raises(ValueError):
        subpartition(np.zeros((2, 2), dtype=bool), 1)


# ------------------------------------------------------------------------------------------
# End to end
# ------------------------------------------------------------------------------------------
PEOPLE = ((203, 186, 110, 380, 2.5), (903, 150, 98, 470, 4.0))


def test_two_people_far_apart_give_two_partitions():
    d = scene(6.0, PEOPLE, floor=True)
    assert len(salient_depth_partitioning(d)) == 2
    rois = salient_depth_partitioning(d, SdpConfig.paper())  # Algorithm 1 as printed: tight
    assert len(rois) == 2
    for roi, person in zip(rois, PEOPLE, strict=True):
        assert contains(roi, person)
        x, y, w, h = roi
        # tight: at most one downscaled pixel (+ rounding) of background on each side
        assert w <= person[2] + 2 * 8 and h <= person[3] + 2 * 8
        assert w >= 64 and h >= 128
    assert not overlap(rois[0], rois[1])


def test_people_closer_than_T_stay_in_one_partition():
    # Horizontal gap of 40 px full-res = 10 downscaled px <= T = 64 / 4 = 16: no column cut.
    people = ((301, 150, 90, 300, 3.0), (431, 170, 90, 300, 3.5))
    rois = salient_depth_partitioning(scene(7.0, people))
    assert len(rois) == 1
    assert contains(rois[0], people[0]) and contains(rois[0], people[1])
    # Gap of 120 px = 30 downscaled px > 16: two partitions.
    people2 = ((301, 150, 90, 300, 3.0), (511, 170, 90, 300, 3.5))
    rois2 = salient_depth_partitioning(scene(7.0, people2))
    assert len(rois2) == 2


def test_flat_scenes_give_no_roi():
    assert salient_depth_partitioning(np.full((H, W), 5.0, dtype=np.float32)) == []
    assert salient_depth_partitioning(floor_depth(15.0)) == []
    yy, xx = np.mgrid[0:H, 0:W]
    oblique = (2.0 + 6.0 * xx / W).astype(np.float32)  # wall seen at an angle
    assert salient_depth_partitioning(oblique) == []


def _blobs(d: np.ndarray, rng: np.random.Generator, n: int, rmin: int, rmax: int) -> None:
    yy, xx = np.ogrid[0:d.shape[0], 0:d.shape[1]]
    for _ in range(n):
        cx, cy = rng.integers(100, d.shape[1] - 100), rng.integers(100, d.shape[0] - 100)
        r = rng.integers(rmin, rmax)
        d[(yy - cy) ** 2 + (xx - cx) ** 2 < r * r] = np.nan


def test_small_nan_holes_do_not_create_rois():
    # Default 'hybrid': speckles, small holes (< 20 x 20 px) and thin bands are inpainted.
    rng = np.random.default_rng(3)
    for base in (np.full((H, W), 5.0, dtype=np.float32), floor_depth(15.0)):
        d = base.copy()
        d[rng.random(d.shape) < 0.2] = np.nan
        _blobs(d, rng, 30, 3, 9)
        d[100:600, 700:712] = np.nan  # 12 px wide band (occlusion-shadow like)
        d[400:410, 100:300] = 0.0  # zero = no data (Kinect / RealSense convention)
        for cfg in (SdpConfig(), SdpConfig(nan_policy='inpaint')):
            assert salient_depth_partitioning(d, cfg) == []


def test_large_nan_holes_per_policy():
    rng = np.random.default_rng(3)
    for base in (np.full((H, W), 5.0, dtype=np.float32), floor_depth(15.0)):
        d = base.copy()
        d[rng.random(d.shape) < 0.2] = np.nan
        _blobs(d, rng, 8, 20, 80)
        d[300:500, 0:200] = 0.0
        # 'inpaint' never lets holes create ROIs ...
        assert salient_depth_partitioning(d, SdpConfig(nan_policy='inpaint')) == []
    # ... while 'hybrid' / 'far' treat a large unknown region as far: a big NaN patch on a
    # near wall becomes salient (documented cost of never hiding a person, see below).
    d = np.full((H, W), 3.0, dtype=np.float32)
    d[203:497, 503:697] = np.nan
    assert salient_depth_partitioning(d, SdpConfig(nan_policy='inpaint')) == []
    for pol in ('hybrid', 'far'):
        rois = salient_depth_partitioning(d, SdpConfig(nan_policy=pol))
        assert len(rois) == 1 and contains(rois[0], (503, 203, 194, 294))
    # prepare_depth: in 'hybrid' a region holding a far_hole_size square is far, the rest
    # inpainted (default 32 downscaled px: a 20 x 20 hole is a textureless patch, not far).
    z = np.full((60, 80), 3.0, dtype=np.float32)
    z[10:30, 10:30] = np.nan
    z[40:42, 60:62] = np.nan
    for k, hole in ((5, 20.0), (32, 3.0)):
        out = prepare_depth(z, SdpConfig(far_hole_size=k))
        assert out is not None
        np.testing.assert_allclose(out[10:30, 10:30], hole, atol=1e-4)
        np.testing.assert_allclose(out[40:42, 60:62], 3.0, atol=1e-4)


def test_person_in_front_of_beyond_range_background_is_found():
    person = (523, 203, 100, 300, 4.0)
    for far in (np.inf, 50.0, 20.5):
        d = scene(far, (person,))
        for pol in ('hybrid', 'inpaint', 'far'):
            rois = salient_depth_partitioning(d, SdpConfig(nan_policy=pol))
            assert len(rois) == 1 and contains(rois[0], person), (far, pol)
    # A person at 13 m (the paper's ZED range, ~154 x 64 px) against beyond-range is found.
    p13 = (601, 281, 66, 154, 13.0)
    rois = salient_depth_partitioning(scene(np.inf, (p13,)))
    assert len(rois) == 1 and contains(rois[0], p13)


def test_person_in_front_of_nan_reported_far_background():
    # Sensors (and sdp_ros.data.synth_zed) that report sky / beyond range as NaN: a person on a
    # floor whose far part and the sky are NaN.
    for zp in (3.0, 6.0, 10.0):
        d = floor_depth(np.inf)
        d[d > 13.0] = np.nan
        h, w = int(1.75 * 700 / zp), int(0.5 * 700 / zp)
        top = int(360 + 700 / zp) - h
        person = (603, top, w, h)
        d[top:top + h, 603:603 + w] = zp
        cfg = SdpConfig(margin_px=16)
        rois = salient_depth_partitioning(d, cfg)
        assert any(contains(r, person) for r in rois), zp
        if zp >= 6.0:
            # 'inpaint' fills the NaN background from the person: silhouette lost.
            lost = salient_depth_partitioning(d, SdpConfig(margin_px=16, nan_policy='inpaint'))
            assert not any(contains(r, person) for r in lost)


def test_person_with_occlusion_holes_is_found():
    person = (523, 203, 100, 300, 3.0)
    d = scene(8.0, (person,), floor=True)
    d[203:503, 510:523] = np.nan  # stereo occlusion shadow on the left of the person
    rng = np.random.default_rng(4)
    d[rng.random(d.shape) < 0.05] = np.nan
    rois = salient_depth_partitioning(d)
    assert len(rois) == 1 and contains(rois[0], person)


def test_near_and_all_invalid():
    d = scene(6.0, ((401, 101, 200, 300, -np.inf),))  # ZED "too close"
    rois = salient_depth_partitioning(d)
    assert len(rois) == 1 and contains(rois[0], (401, 101, 200, 300))
    assert salient_depth_partitioning(np.full((H, W), np.nan, dtype=np.float32)) == []
    dbg = run_sdp(np.full((H, W), np.nan, dtype=np.float32))
    assert dbg.roi is None and not dbg.edges.any()


def test_small_objects_are_removed():
    # 40 x 80 px object: smaller than the 64 x 128 detector window -> dropped.
    d = scene(6.0, ((601, 301, 40, 80, 2.0),))
    dbg = run_sdp(d)
    assert dbg.roi is not None and dbg.rois == [] and len(dbg.dropped_small) == 1
    # Removal uses min_height_px / min_width_px.
    assert len(salient_depth_partitioning(d, SdpConfig(min_height_px=64, min_width_px=32))) == 1
    # The size test applies after the margin (detector context): a 50 x 106 px person is
    # dropped without margin and kept with 16 px (partition ~58 x 112 + 32 >= 64 x 128).
    p = (601, 301, 50, 106, 3.0)
    d2 = scene(6.0, (p,))
    assert salient_depth_partitioning(d2, SdpConfig(margin_px_per_m=0.0)) == []
    grown = salient_depth_partitioning(d2, SdpConfig(margin_px=16, margin_px_per_m=0.0))
    assert len(grown) == 1 and contains(grown[0], p)
    assert grown[0][2] >= 64 and grown[0][3] >= 128


def test_recursive_xy_cut_vs_single_pass():
    # A (top-left) and C (top-right) far apart; B below spans the columns between them.
    a = (101, 41, 100, 200, 3.0)
    c = (1001, 41, 100, 200, 3.0)
    b = (151, 421, 900, 200, 3.0)
    d = scene(8.0, (a, c, b))
    rec = salient_depth_partitioning(d)
    one = salient_depth_partitioning(d, SdpConfig(recursive_split=False))
    assert len(rec) == 3 and len(one) == 2
    for obj in (a, b, c):
        assert any(contains(r, obj) for r in rec)
        assert any(contains(r, obj) for r in one)
    for rs in (rec, one):
        for i in range(len(rs)):
            for j in range(i + 1, len(rs)):
                assert not overlap(rs[i], rs[j])


def test_margin_grows_but_never_overlaps_and_is_clipped():
    people = ((21, 150, 98, 400, 3.0), (301, 180, 98, 400, 3.0), (1161, 10, 110, 690, 2.0))
    d = scene(7.0, people)
    base = salient_depth_partitioning(d)
    assert len(base) == 3
    for m in (8, 40, 200):
        grown = salient_depth_partitioning(d, SdpConfig(margin_px=m))
        assert len(grown) == 3
        for g, r in zip(grown, base, strict=True):
            assert contains(g, r)
            x, y, w, h = g
            assert x >= 0 and y >= 0 and x + w <= W and y + h <= H
        for i in range(3):
            for j in range(i + 1, 3):
                assert not overlap(grown[i], grown[j])
    small = salient_depth_partitioning(d, SdpConfig(margin_px=8))
    assert small[1] == (base[1][0] - 8, base[1][1] - 8, base[1][2] + 16, base[1][3] + 16)


def test_determinism_and_input_untouched():
    rng = np.random.default_rng(5)
    d = scene(6.0, PEOPLE, floor=True)
    d[rng.random(d.shape) < 0.1] = np.nan
    d = (d * (1 + 0.01 * rng.standard_normal(d.shape))).astype(np.float32)
    before = d.copy()
    r1 = salient_depth_partitioning(d)
    r2 = salient_depth_partitioning(d)
    assert r1 == r2 and len(r1) == 2
    np.testing.assert_array_equal(d, before)
    assert all(isinstance(v, int) for r in r1 for v in r)


def test_other_resolution_and_explicit_gamma():
    # 640 x 360 -> gamma 2.
    people = ((101, 93, 55, 190, 2.5), (451, 77, 51, 235, 4.0))
    d = scene(6.0, people, shape=(360, 640))
    rois = salient_depth_partitioning(d, SdpConfig(min_height_px=64, min_width_px=32))
    assert len(rois) == 2 and all(contains(r, p) for r, p in zip(rois, people, strict=True))
    dbg = run_sdp(d, SdpConfig(gamma=1, min_height_px=64, min_width_px=32))
    assert dbg.gamma == 1 and dbg.edges.shape == (360, 640) and len(dbg.rois) == 2
    with pytest.raises(ValueError):
        salient_depth_partitioning(np.zeros((3, 4, 2), np.float32))


def test_debug_intermediates():
    d = scene(6.0, PEOPLE)
    dbg = run_sdp(d)
    assert dbg.gamma == 4 and dbg.edges.shape == (180, 320) and dbg.filtered.shape == (180, 320)
    assert dbg.edges.dtype == bool and (dbg.filtered <= dbg.edges).all()
    assert dbg.roi == bounding_roi(dbg.filtered)
    assert len(dbg.parts_small) == len(dbg.rois) == 2


def test_eq1_literal_straddling_straight_edge_is_erased():
    # Documented consequence of applying Eq. 1 literally to an un-thinned 3x3 Sobel map: a
    # perfectly straight step edge responds on the 2 pixels beside it; if those straddle a
    # patch border each patch holds exactly 5 = rho edge pixels and both are erased.
    z = np.full((40, 40), 3.0, dtype=np.float32)
    z[:, 20:] = 6.0  # response on columns 19 | 20 (patch border at 20)
    assert not filter_patches(depth_edges(z, SdpConfig()), 5, 5).any()
    z2 = np.full((40, 40), 3.0, dtype=np.float32)
    z2[:, 22:] = 6.0  # response on columns 21, 22 (same patch): 10 > rho, kept
    assert filter_patches(depth_edges(z2, SdpConfig()), 5, 5)[:, 21:23].all()


def test_eq1_shifted_grid_option_keeps_straddling_edges_not_specks():
    z = np.full((40, 40), 3.0, dtype=np.float32)
    z[:, 20:] = 6.0
    e = depth_edges(z, SdpConfig())
    kept = filter_patches(e, 5, 5, shifted_grid=True)
    # The straddling line survives on the offset grid (except in its partial border patch).
    assert not filter_patches(e, 5, 5).any()
    np.testing.assert_array_equal(kept[:38], e[:38])
    assert kept.sum() >= 0.9 * e.sum()
    # Clusters of <= rho pixels far enough apart are erased on both grids.
    lone = np.zeros((60, 60), dtype=bool)
    lone[10:12, 10:12] = True
    lone[40, 40] = True
    assert not filter_patches(lone, 5, 5, shifted_grid=True).any()
    rng = np.random.default_rng(7)
    r = rng.random((60, 60)) < 0.2
    lit, both = filter_patches(r, 5, 5), filter_patches(r, 5, 5, shifted_grid=True)
    assert (lit <= both).all() and (both <= r).all()  # superset of the literal result
    # End to end: a patch-aligned box whose four sides straddle patch borders (x, y, w, h all
    # multiples of 20 px = 5 downscaled px) loses its sides with the literal rule.
    box = (300, 200, 120, 400, 3.0)
    d = scene(8.0, (box,))
    lit = salient_depth_partitioning(d, SdpConfig.paper())
    assert not any(contains(r, box) for r in lit)
    shifted = salient_depth_partitioning(d, SdpConfig.paper(eq1_shifted_grid=True))
    assert len(shifted) == 1 and contains(shifted[0], box)
    assert len(salient_depth_partitioning(d)) == 1  # on by default


def test_eq1_shifted_grid_matches_reference():
    rng = np.random.default_rng(12)
    for shape in [(180, 320), (37, 53), (4, 3)]:
        r = rng.random(shape) < 0.2
        for p, rho in [(5, 5), (3, 2), (4, 3)]:
            off = p // 2
            pad = np.zeros((shape[0] + off, shape[1] + off), dtype=bool)
            pad[off:, off:] = r
            ref = _naive_eq1(r, p, rho) | _naive_eq1(pad, p, rho)[off:, off:]
            np.testing.assert_array_equal(filter_patches(r, p, rho, shifted_grid=True), ref)


def test_stereo_noise_growing_with_depth_squared_makes_no_extra_rois():
    # ZED-720p-like stereo: sigma_Z = Z^2 * sigma_d / (f * B), sigma_d = 0.3 px, f = 700 px,
    # B = 0.12 m; floor from 1.7 m to the 15 m wall, two people, 3 % missing pixels.
    rng = np.random.default_rng(8)
    d = scene(15.0, PEOPLE, floor=True).astype(np.float64)
    d = d + d ** 2 * (0.3 / (700 * 0.12)) * rng.standard_normal(d.shape)
    d = d.astype(np.float32)
    d[rng.random(d.shape) < 0.03] = np.nan
    rois = salient_depth_partitioning(d)
    assert len(rois) == 2
    for r, p in zip(rois, PEOPLE, strict=True):
        assert contains(r, p)
    # The same noise on a person-free scene gives nothing.
    e = floor_depth(15.0).astype(np.float64)
    e = (e + e ** 2 * (0.3 / (700 * 0.12)) * rng.standard_normal(e.shape)).astype(np.float32)
    assert salient_depth_partitioning(e) == []
    # A plain metric threshold of the same value at 1 m floods the far range with noise.
    assert salient_depth_partitioning(e, SdpConfig(edge_mode='metric')) != []


def test_rois_to_mask():
    m = rois_to_mask([(2, 1, 3, 2), (8, 8, 10, 10)], (10, 10, 3))
    assert m.shape == (10, 10) and m.dtype == np.uint8
    assert m[1:3, 2:5].all() and m.sum() == 255 * (6 + 4)
    assert m[0].sum() == 0 and m[8:, 8:].all()


def test_thread_safety_and_no_aliasing_of_scratch_buffers():
    from concurrent.futures import ThreadPoolExecutor

    rng = np.random.default_rng(9)
    maps = []
    for k in range(6):
        d = scene(6.0 + k, PEOPLE if k % 2 else PEOPLE[:1], floor=True)
        d[rng.random(d.shape) < 0.05] = np.nan
        maps.append(d)
    expected = [salient_depth_partitioning(d) for d in maps]
    with ThreadPoolExecutor(max_workers=4) as ex:
        got = list(ex.map(salient_depth_partitioning, maps * 4))
    assert got == expected * 4
    a = run_sdp(maps[0])
    edges_a, small_a = a.edges.copy(), a.depth_small.copy()
    run_sdp(maps[1])  # must not overwrite a's arrays
    np.testing.assert_array_equal(a.edges, edges_a)
    np.testing.assert_array_equal(a.depth_small, small_a)


# ------------------------------------------------------------------------------------------
# Not in the paper: whole objects, robust edges on stereo / RGB-D depth
# ------------------------------------------------------------------------------------------
def standing_box(z: float = 3.0, height_m: float = 1.2, width_m: float = 0.5,
                 x: int = 606, fy: float = 700.0, cam_h: float = 1.0
                 ) -> tuple[np.ndarray, tuple[int, int, int, int]]:
    """A box standing on the floor of :func:`floor_depth` (contact row = the floor at ``z``):
    the object meets the floor without a depth step, like a person's feet or a can's base."""
    d = floor_depth(12.0, fy=fy, cam_h=cam_h)
    bottom = int(round(H / 2 + fy * cam_h / z))  # floor row at depth z
    top = int(round(H / 2 + fy * (cam_h - height_m) / z))
    w = int(round(fy * width_m / z))
    d[top:bottom, x:x + w] = z
    return d, (x, top, w, bottom - top)


def test_object_on_a_plane_gets_its_base():
    for z in (2.5, 3.0, 5.0):
        d, box = standing_box(z)
        paper = salient_depth_partitioning(d, SdpConfig.paper())
        assert len(paper) == 1 and not contains(paper[0], box), z  # the base is cut off
        assert paper[0][1] + paper[0][3] < box[1] + box[3]
        dbg = run_sdp(d, SdpConfig(margin_px_per_m=0.0))  # the support alone
        assert len(dbg.rois) == 1 and contains(dbg.rois[0], box), z
        assert dbg.support_rows[0] > 0
        # ... extended to just below the contact, not down to the image bottom
        assert dbg.rois[0][1] + dbg.rois[0][3] <= box[1] + box[3] + 4 * 4, z
    # Nothing nearer below (the object hangs in front of a wall): no extension.
    hanging = scene(8.0, ((600, 200, 120, 300, 3.0),))
    dbg = run_sdp(hanging)
    assert dbg.support_rows == [0] and contains(dbg.rois[0], (600, 200, 120, 300))


def test_support_bottom_walks_to_the_nearer_support():
    q = np.full((40, 30), 0.2, dtype=np.float32)  # wall at 5 m
    q[25:, :] = 0.45 + 0.01 * (np.arange(25, 40)[:, None] - 25)  # floor, nearer downwards
    q[5:24, 10:20] = 0.5  # object at 2 m above the floor's q = 0.5 row
    filt = np.zeros(q.shape, dtype=bool)
    filt[5:21, 9:11] = filt[5:21, 19:21] = True  # its side edges fade before its base
    part = (5, 21, 9, 21)
    # The floor is more than 0.01 (tol) nearer than the object from row 32: the base.
    assert support_bottom(q, filt, part, 0.01, 20) == 33
    assert support_bottom(q, filt, part, 0.01, 5) == 21  # base not within reach: unchanged
    assert support_bottom(q, filt, part, 0.2, 20) == 21  # support never nearer by 0.2
    assert support_bottom(q, filt, (5, 40, 9, 21), 0.01, 20) == 40  # already at the bottom
    assert support_bottom(q, np.zeros_like(filt), part, 0.01, 20) == 21  # no bottom edges


def test_speckle_and_textureless_holes_make_no_roi():
    # A 2.5 m wall seen by a stereo camera: textureless patches up to ~25 downscaled px and
    # 3 % speckle. Paper preset: holes >= 5 px are "far", their rims become one big ROI.
    rng = np.random.default_rng(11)
    d = np.full((H, W), 2.5, dtype=np.float32)
    _blobs(d, rng, 25, 8, 48)
    d[rng.random(d.shape) < 0.03] = np.nan
    assert salient_depth_partitioning(d) == []
    paper = salient_depth_partitioning(d, SdpConfig.paper())
    assert paper and rois_to_mask(paper, d.shape).mean() / 255 > 0.5
    # An object in front of the speckled wall is still found, whole.
    obj = (500, 250, 150, 300)
    d[250:550, 500:650] = 1.2
    rois = salient_depth_partitioning(d)
    assert len(rois) == 1 and contains(rois[0], obj)
    assert rois_to_mask(rois, d.shape).mean() / 255 < 0.15


def stereo_band(d: np.ndarray, f_b: float = 84.0) -> np.ndarray:
    """NaN the left-border blind band of a left-referenced stereo camera: pixel u has no match
    when u < f * B / Z(u) (``f_b`` = f * B in px * m; ZED 720p: 700 px * 0.12 m)."""
    out = d.copy()
    u = np.arange(d.shape[1])[None, :]
    out[u < f_b / d] = np.nan
    return out


def test_stereo_blind_band_makes_no_roi():
    small = SdpConfig(min_width_px=16, min_height_px=32)  # thin ROIs survive, to see them
    d = stereo_band(floor_depth(12.0))  # 7 px wide at the wall, 43 px at the bottom
    assert np.isnan(d[:, 0]).all() and not np.isnan(d[:, 60]).any()
    paper = salient_depth_partitioning(d, SdpConfig.paper(min_width_px=16, min_height_px=32))
    assert paper and paper[0][0] < 16  # the band's rim: a tall spurious ROI at the border
    dbg = run_sdp(d, small)
    assert dbg.rois == [] and dbg.band is not None and dbg.band[:, 0].all()
    assert not dbg.filtered[:, :20].any()
    # A person near the band is kept whole; a strip of blind columns is a band too.
    person = (301, 203, 100, 300)
    dp = floor_depth(12.0)
    dp[203:503, 301:401] = 3.0
    rois = salient_depth_partitioning(stereo_band(dp))
    assert len(rois) == 1 and contains(rois[0], person)
    strip = floor_depth(12.0)
    strip[:, :48] = np.nan
    assert not run_sdp(strip).filtered.any()
    assert run_sdp(strip, SdpConfig.paper()).filtered[:, 11:13].all()  # the strip's rim


def test_far_region_at_the_border_is_not_a_band():
    # A removed / beyond-range background along the left border whose width does not follow
    # f * B / Z (it narrows linearly in front of a constant 3 m wall): it stays "far" and its
    # boundary is salient; a right-border Kinect-like strip next to it is a band.
    d = np.full((H, W), 3.0, dtype=np.float32)
    widths = np.linspace(300, 150, H).astype(int)
    for r, wd in enumerate(widths):
        d[r, :wd] = np.nan
    d[:, W - 32:] = np.nan
    dbg = run_sdp(d, SdpConfig(min_width_px=16, min_height_px=32))
    assert dbg.band is not None and dbg.band[:, -1].all()
    # Only the strip unknown in >= 95 % of the rows (~150 px = 37-39 downscaled) may count as
    # a band; where the far region extends beyond it by a far-sized square (the upper rows)
    # its boundary stays an edge.
    assert not dbg.band[:, 40:300].any()
    assert dbg.filtered[5:60, 40:76].any(axis=1).all()
    assert len(dbg.rois) == 1 and dbg.rois[0][0] <= 4 * 40 <= dbg.rois[0][0] + dbg.rois[0][2]
