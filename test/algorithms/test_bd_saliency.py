"""Tests of sdp_ros.algorithms.bd_saliency (background-distribution RGB-D saliency, PLOS ONE
2017)."""
from __future__ import annotations

import itertools
from pathlib import Path

import cv2
import numpy as np
import pytest

from sdp_ros.algorithms import bd_saliency as bd
from sdp_ros.algorithms.bd_saliency import BdConfig, compute_saliency
from sdp_ros.evaluation.saliency_metrics import adaptive_prf, evaluate_dataset, mae

DEV = Path(__file__).resolve().parents[3] / 'shared' / 'data' / 'rgbd_sod_dev'


def _disc(h: int, w: int, cy: float, cx: float, r: float) -> np.ndarray:
    yy, xx = np.mgrid[:h, :w]
    return (yy - cy) ** 2 + (xx - cx) ** 2 <= r * r


def make_scene(seed: int = 0, h: int = 240, w: int = 320,
               holes: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Compact red disc on a textured banded background with a distinctive border strip.

    The yellow strip along the top border has a colour unlike everything else (so the primary
    saliency alone finds it salient) but is elongated and touches the border (so the background
    distribution suppresses it), like the floor in the paper's Fig. 2.
    """
    rng = np.random.default_rng(seed)
    img = np.zeros((h, w, 3), np.uint8)
    pal = np.array([[90, 100, 110], [120, 110, 100], [80, 95, 80], [110, 120, 135]], np.int16)
    y = 0
    while y < h:
        bh = int(rng.integers(20, 50))
        img[y:y + bh] = pal[rng.integers(len(pal))]
        y += bh
    tex = rng.integers(-12, 13, (-(-h // 4), -(-w // 4), 1)).repeat(4, 0).repeat(4, 1)[:h, :w]
    img = np.clip(img.astype(np.int16) + tex, 0, 255).astype(np.uint8)
    depth = np.full((h, w), 3.0, np.float32) + rng.normal(0, 0.01, (h, w)).astype(np.float32)
    img[:int(0.1 * h), :int(0.6 * w)] = (0, 220, 230)
    depth[:int(0.1 * h), :int(0.6 * w)] = 2.5
    obj = _disc(h, w, int(0.55 * h), int(0.55 * w), int(0.12 * h))
    img[obj] = (30, 30, 220)
    depth[obj] = 1.0
    if holes:
        cy = int(0.55 * h)
        depth[cy - 6:cy + 6, :] = np.nan
        depth[:8, :] = np.nan
    return img, depth, obj


# ------------------------------------------------------------------------------- config


def test_config_defaults_keep_the_paper_values() -> None:
    c = BdConfig()
    assert (c.n_bins, c.phi, c.alpha, c.beta, c.gamma) == (8, 0.75, 3.0, 1.5, 2.5)
    assert c.use_rs and c.use_bd and c.model == 'rgbd' and c.uses_depth_foreground
    p = BdConfig.paper()
    assert p.model == 'paper' and not p.uses_depth_foreground and not p.refines
    assert {k: getattr(p, k) for k in bd.PRE_TUNING_SEGMENTATION} == bd.PRE_TUNING_SEGMENTATION
    assert BdConfig.paper('rs_only', seg_k=99.0).use_bd is False
    assert BdConfig.paper(seg_k=99.0).seg_k == 99.0


@pytest.mark.parametrize('kw', [
    {'n_bins': 1}, {'phi': 0.0}, {'phi': 1.5}, {'alpha': -1.0}, {'gamma': -0.1},
    {'fg_line_factor': -1.0},
    {'depth_sigma': -1.0}, {'seg_k': 0.0}, {'seg_min_size': 0}, {'work_width': 4},
    {'min_saliency': 1.5}, {'model': 'nope'}, {'fg_weight': 1.5}, {'fg_bd_gate': -0.1},
    {'fg_tau': 0.0}, {'fg_radius_frac': 0.0}, {'fg_sigma': -1.0}, {'fg_min_valid': 2.0},
    {'refine_radius_frac': -0.01}, {'refine_eps': 0.0}, {'fg_tau': float('nan')},
    {'min_region_area_frac': 1.0}, {'use_rs': False, 'use_bd': False}, {'max_foci': -1},
])
def test_config_validation(kw: dict[str, object]) -> None:
    with pytest.raises(ValueError):
        BdConfig(**kw)  # type: ignore[arg-type]


def test_variants() -> None:
    assert BdConfig.variant('rs_only').use_bd is False
    assert BdConfig.variant('bd_only').use_rs is False
    full = BdConfig.variant('full', seg_k=99.0)
    assert full.use_rs and full.use_bd and full.seg_k == 99.0
    with pytest.raises(ValueError):
        BdConfig.variant('nope')


# ------------------------------------------------------------------------------- geometry


@pytest.mark.parametrize('r', [8.0, 15.0, 30.0, 60.0])
def test_disc_roundness_close_to_one(r: float) -> None:
    lab = _disc(150, 160, 75.3, 79.6, r).astype(np.int32)
    st = bd.region_stats(lab)
    assert abs(bd.roundness(st.area, st.perimeter)[1] - 1.0) < 0.1
    assert st.perimeter[1] == pytest.approx(2 * np.pi * r, rel=0.05)


def test_thin_strip_roundness_much_lower() -> None:
    lab = np.zeros((100, 120), np.int32)
    lab[50:53, 10:110] = 1
    lab[20:60, 20:40] = np.where(lab[20:60, 20:40] == 1, 1, 0)
    st = bd.region_stats(lab)
    rd = bd.roundness(st.area, st.perimeter)
    disc = _disc(100, 120, 50, 60, 20).astype(np.int32)
    sd = bd.region_stats(disc)
    assert rd[1] < 0.15
    assert rd[1] < 0.2 * bd.roundness(sd.area, sd.perimeter)[1]


def test_perimeter_square_and_image_border_counted() -> None:
    lab = np.zeros((60, 60), np.int32)
    lab[10:30, 20:40] = 1
    per = bd.region_perimeters(lab)
    # Crofton with 4 directions underestimates axis-aligned squares by ~5 %.
    assert per[1] == pytest.approx(80.0, rel=0.08)
    # Background: image border (240) + hole (80), the image border counts as contour.
    assert per[0] == pytest.approx(320.0, rel=0.08)


def test_boundary_connectivity_border_strip_vs_central_blob() -> None:
    lab = np.zeros((120, 160), np.int32)
    lab[:10, :] = 1  # strip along the top border
    lab[_disc(120, 160, 60, 80, 15)] = 2
    st = bd.region_stats(lab)
    bc = bd.boundary_connectivity(st.boundary_px, st.area)
    assert st.boundary_px[1] == 160 + 2 * 9
    assert bc[1] == pytest.approx((160 + 18) / np.sqrt(1600))
    assert bc[2] == 0.0
    assert bc[1] > 4.0


def test_center_distance() -> None:
    lab = np.zeros((120, 160), np.int32)
    lab[_disc(120, 160, 59.5, 79.5, 20)] = 1
    lab[:20, :20] = 2
    dc = bd.center_distance(bd.region_stats(lab).centroid)
    assert dc[1] < 0.01
    assert dc[2] == pytest.approx(np.hypot(0.5 - 10 / 160, 0.5 - 10 / 120), abs=1e-9)


def test_background_distribution_ranks_border_strip_above_central_disc() -> None:
    lab = np.zeros((120, 160), np.int32)
    lab[:10, :] = 1
    lab[_disc(120, 160, 60, 80, 15)] = 2
    st = bd.region_stats(lab)
    bdist = bd.background_distribution(st, beta=1.5)
    assert bdist[2] < 0.05  # central compact: omega_BD ~ 0
    assert bdist[1] > 5 * bdist[2] and bdist[1] > 0.4
    # Eq. (6) with delta = max: the most border-connected + farthest region has omega <= 0.865.
    assert np.all(bdist <= 1.0 - np.exp(-2.0) + 1e-12)


# ------------------------------------------------------------------------------- colours


def _region_with_hist(counts: list[int], colors: list[tuple[int, int, int]]) -> np.ndarray:
    px = np.concatenate([np.tile(np.array(c, np.float64), (n, 1))
                         for n, c in zip(counts, colors, strict=True)])
    return px.reshape(1, -1, 3) / 255.0


@pytest.mark.parametrize(('counts', 'n_kept'), [
    ([40, 30, 20, 10], 3),  # 0.40 + 0.30 < 0.75 <= 0.90
    ([50, 25, 15, 10], 2),  # exactly 0.75 covered by two bins
    ([80, 10, 5, 5], 1),
    ([25, 25, 25, 25], 3),
])
def test_color_delegation_keeps_bins_covering_phi(counts: list[int], n_kept: int) -> None:
    colors = [(20, 20, 20), (240, 20, 20), (20, 240, 20), (20, 20, 240)]
    rgb = _region_with_hist(counts, colors)
    labels = np.zeros(rgb.shape[:2], np.int64)
    d = bd.color_delegation(rgb, labels, n_bins=8, phi=0.75)
    assert d.freq.size == n_kept
    assert np.all(d.region == 0)
    assert d.freq == pytest.approx(np.array(counts[:n_kept]) / sum(counts))
    if len(set(counts[:n_kept + 1])) == n_kept + 1:  # no ties: kept colours are known
        np.testing.assert_allclose(d.color, np.array(colors[:n_kept]) / 255.0, atol=1e-12)
    else:  # ties are broken by bin index; kept colours are still actual region colours
        kept = {tuple(np.rint(c * 255).astype(int)) for c in d.color}
        assert len(kept) == n_kept and kept <= set(colors)
    assert d.freq.sum() >= 0.75
    assert d.freq[:-1].sum() < 0.75


def test_color_delegation_mean_of_bin_and_two_regions() -> None:
    # Region 0: two shades in the same 8-level bin (32-wide) -> one colour, their mean.
    # Region 1: a single colour.
    rgb = np.zeros((2, 4, 3), np.float64)
    rgb[0, :2] = np.array([64, 64, 64]) / 255.0
    rgb[0, 2:] = np.array([90, 70, 80]) / 255.0
    rgb[1] = np.array([250, 0, 0]) / 255.0
    labels = np.array([[0, 0, 0, 0], [1, 1, 1, 1]])
    d = bd.color_delegation(rgb, labels, n_bins=8, phi=0.75)
    assert list(d.region) == [0, 1]
    np.testing.assert_allclose(d.color[0], np.array([77, 67, 72]) / 255.0)
    assert d.bin[1] == (7 * 8 + 0) * 8 + 0


def test_color_distance_matrix_matches_eq2_brute_force() -> None:
    rng = np.random.default_rng(3)
    rgb = rng.random((12, 15, 3))
    labels = rng.integers(0, 4, (12, 15))
    d = bd.color_delegation(rgb, labels, n_bins=4, phi=0.75)
    got = bd.color_distance_matrix(d, 4)
    for i, j in itertools.product(range(4), repeat=2):
        pi, pj = np.flatnonzero(d.region == i), np.flatnonzero(d.region == j)
        ref = sum(d.freq[p] * d.freq[q] * np.linalg.norm(d.color[p] - d.color[q])
                  for p in pi for q in pj)
        assert got[i, j] == pytest.approx(ref)


def test_primary_saliency_matches_eq1_eq3_brute_force() -> None:
    rng = np.random.default_rng(4)
    r = 5
    dc = rng.random((r, r))
    ar = rng.random(r)
    cen = rng.random((r, 2))
    got = bd.primary_saliency(dc, ar, cen, alpha=3.0)
    for i in range(r):
        ref = sum(ar[j] * np.exp(-3.0 * np.linalg.norm(cen[i] - cen[j])) * dc[i, j]
                  for j in range(r) if j != i)
        assert got[i] == pytest.approx(ref)


def test_rs_highest_for_region_with_unlike_colour() -> None:
    # 2 x 3 grid of equal regions: five greys and one red.
    h, w = 60, 90
    rgb = np.zeros((h, w, 3))
    labels = np.zeros((h, w), np.int64)
    greys = [0.4, 0.45, 0.5, 0.55, 0.6]
    k = 0
    for gy in range(2):
        for gx in range(3):
            labels[gy * 30:(gy + 1) * 30, gx * 30:(gx + 1) * 30] = k
            rgb[gy * 30:(gy + 1) * 30, gx * 30:(gx + 1) * 30] = (
                (0.9, 0.1, 0.1) if k == 4 else (greys[min(k, 4)],) * 3)
            k += 1
    st = bd.region_stats(labels)
    d = bd.color_delegation(rgb, labels, 8, 0.75)
    rs = bd.primary_saliency(bd.color_distance_matrix(d, 6), st.area / labels.size,
                             st.centroid, 3.0)
    assert int(np.argmax(rs)) == 4
    assert rs[4] > 2 * np.max(np.delete(rs, 4))


# ------------------------------------------------------------------------------- depth


def test_normalise_depth_units_and_invalid() -> None:
    d = np.array([[1.0, 2.0, np.nan], [0.0, -1.0, 3.0]], np.float32)
    dn, valid = bd.normalise_depth(d)
    assert valid.tolist() == [[True, True, False], [False, False, True]]
    dn_mm, _ = bd.normalise_depth(d * 1000.0)
    np.testing.assert_allclose(dn, dn_mm, atol=1e-6)
    assert dn[0, 0] == 0.0 and dn[1, 2] == 1.0 and dn[0, 2] == 0.0


def test_fill_depth_holes_nearest() -> None:
    dn = np.zeros((5, 8), np.float32)
    dn[:, 4:] = 1.0
    valid = np.ones((5, 8), bool)
    valid[2, :] = False
    f = bd.fill_depth_holes(np.where(valid, dn, 123.0).astype(np.float32), valid)
    np.testing.assert_array_equal(f, dn)
    assert np.all(bd.fill_depth_holes(dn, np.zeros_like(valid)) == 0.0)


def test_depth_separates_equal_colours() -> None:
    rng = np.random.default_rng(0)
    img = np.clip(120 + rng.normal(0, 2, (60, 80, 3)), 0, 255).astype(np.uint8)
    depth = np.full((60, 80), 2.0, np.float32)
    depth[:, 40:] = 4.0
    cfg = BdConfig(work_width=80, depth_weight=1.0)
    lab_d = bd.segment_rgbd(img, depth, cfg)
    lab_c = bd.segment_rgbd(img, None, cfg)
    assert lab_c.max() == 0  # colour-only: one region
    assert set(np.unique(lab_d[:, :39])).isdisjoint(np.unique(lab_d[:, 41:]))


def test_depth_holes_do_not_split_uniform_region() -> None:
    img = np.full((60, 80, 3), 100, np.uint8)
    img[:, 40:] = (20, 20, 200)
    depth = np.full((60, 80), 2.0, np.float32)
    depth[:, 40:] = 2.2
    depth[20:40, 10:30] = np.nan  # hole inside the left half
    depth[25:35, 35:45] = np.nan  # hole straddling the colour edge
    labels = bd.segment_rgbd(img, depth, BdConfig(work_width=80, depth_weight=1.0))
    assert np.unique(labels[:, :38]).size == 1
    assert np.unique(labels[:, 42:]).size == 1
    assert labels[0, 0] != labels[0, 79]


# ------------------------------------------------------------------------------- depth foreground


def tilted_plane(h: int = 120, w: int = 160) -> np.ndarray:
    """Depth (m) of a plane seen at an angle: inverse depth linear in the pixel coordinates."""
    yy, xx = np.mgrid[:h, :w].astype(np.float32)
    return (1.0 / (0.3 + 0.004 * yy + 0.001 * xx)).astype(np.float32)


def test_inverse_depth_averages_valid_pixels_only() -> None:
    d = np.full((4, 4), 2.0, np.float32)
    d[0, 0] = np.nan
    d[0, 1] = 4.0
    inv, vf = bd.inverse_depth(d, (2, 2))
    assert vf.tolist() == [[0.75, 1.0], [1.0, 1.0]]
    assert inv[0, 0] == pytest.approx((0.25 + 0.5 + 0.5) / 3)
    assert inv[1, 1] == pytest.approx(0.5)
    inv_full, vf_full = bd.inverse_depth(d, (4, 4))
    assert inv_full[0, 0] == 0.0 and vf_full[0, 0] == 0.0 and inv_full[0, 1] == 0.25


def test_depth_foreground_plane_is_background_box_protrudes() -> None:
    depth = tilted_plane()
    box = np.zeros(depth.shape, bool)
    box[50:80, 60:95] = True
    depth[box] *= 0.8  # 20 % nearer than the plane behind it
    inv, vf = bd.inverse_depth(depth, depth.shape)
    df, conf = bd.depth_foreground(inv, vf, radius_px=20, tau=0.05, sigma=0.5)
    inner = np.zeros_like(box)
    inner[53:77, 63:92] = True
    assert df[inner].min() > 0.95
    ring = ~np.pad(np.ones((50, 55), bool), ((40, 30), (50, 55)), constant_values=False)
    assert df[ring & ~box].max() < 0.05  # the plane, up to the image borders, is background
    assert (conf == 1.0).all()
    # unit-free: millimetres give the same map
    inv_mm, _ = bd.inverse_depth(depth * 1000.0, depth.shape)
    np.testing.assert_allclose(bd.depth_foreground(inv_mm, vf, 20, 0.05, 0.5)[0], df,
                               atol=1e-4)
    # holes have confidence 0 and take their neighbours' value for the opening
    holed = depth.copy()
    holed[:, :20] = np.nan
    inv_h, vf_h = bd.inverse_depth(holed, depth.shape)
    df_h, conf_h = bd.depth_foreground(inv_h, vf_h, 20, 0.05, 0.5)
    assert (conf_h[:, :20] == 0).all() and df_h[inner].min() > 0.95
    none = bd.depth_foreground(np.zeros((8, 8), np.float32), np.zeros((8, 8), np.float32), 3,
                               0.05)
    assert not none[0].any() and not none[1].any()


def test_depth_foreground_table_edge_does_not_protrude() -> None:
    """A table (steep ramp in inverse depth) whose front edge drops to the floor: with the disc
    alone the near strip of the table comes out as protruding; the horizontal segment keeps it
    background, and a box on the table still protrudes."""
    h, w = 120, 160
    yy, xx = np.mgrid[:h, :w].astype(np.float32)
    inv = 0.3 + 0.02 * yy  # table, nearer towards the bottom
    inv[100:] = 0.3  # the floor below the table's front edge, far away
    box = np.zeros((h, w), bool)
    box[50:75, 70:95] = True
    inv[box] *= 1.25
    vf = np.ones((h, w), np.float32)
    disc, _ = bd.depth_foreground(inv, vf, 18, 0.015)
    both, _ = bd.depth_foreground(inv, vf, 18, 0.015, line_factor=2.0)
    strip = np.zeros((h, w), bool)
    strip[88:98, 10:150] = True
    assert disc[strip].mean() > 0.5
    assert both[strip].max() < 0.05
    assert both[53:72, 73:92].min() > 0.95


def test_region_means() -> None:
    labels = np.array([[0, 0, 1], [2, 2, 1]])
    values = np.array([[1.0, 3.0, 5.0], [0.0, 0.0, 7.0]])
    weights = np.array([[1.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    mean, mw = bd.region_means(labels, values, weights, 3)
    np.testing.assert_allclose(mean, [2.0, 7.0, 0.0])
    np.testing.assert_allclose(mw, [1.0, 0.5, 0.0])


def test_guided_filter_keeps_constants_and_follows_guide_edges() -> None:
    guide = np.zeros((60, 80), np.float32)
    guide[:, 40:] = 1.0
    np.testing.assert_allclose(bd.guided_filter(guide, np.full_like(guide, 0.3), 4, 1e-3),
                               0.3, atol=1e-5)
    rng = np.random.default_rng(0)
    src = (0.1 + 0.8 * guide + rng.normal(0, 0.1, guide.shape)).astype(np.float32)
    out = bd.guided_filter(guide, src, 4, 1e-3)
    box = cv2.blur(src, (9, 9))
    # the step stays sharp where the guide has it (a box filter smears it), the noise goes
    assert abs(out[:, 39].mean() - 0.1) < 0.05 and abs(out[:, 40].mean() - 0.9) < 0.05
    assert abs(box[:, 39].mean() - 0.1) > 0.3
    assert out[:, :30].std() < 0.5 * src[:, :30].std()
    big = cv2.resize(guide, (160, 120), interpolation=cv2.INTER_NEAREST)
    assert bd.guided_filter(guide, src, 4, 1e-4, out_guide=big).shape == (120, 160)
    bgr = np.dstack([(big * 255).astype(np.uint8)] * 3)
    sal = cv2.resize(src, (160, 120), interpolation=cv2.INTER_LINEAR)
    ref = bd.refine_map(bgr, sal, 0.05, 1e-4)
    assert ref.shape == (120, 160) and ref.min() >= 0.0 and ref.max() <= 1.0


def grey_object_scene(seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A textured grey floor and a box barely lighter than it (+16 grey levels) that stands
    out in depth, with a wall strip and a rug of distinctive colours (what colour contrast
    picks). Segmented by colour the box is its own region; only depth says it is an object."""
    rng = np.random.default_rng(seed)
    h, w = 240, 320
    img = np.clip(110 + rng.normal(0, 6, (h, w, 3)), 0, 255).astype(np.uint8)
    img[: h // 6] = (60, 170, 200)
    img[h - 30:, : w // 3] = (200, 60, 60)
    depth = tilted_plane(h, w) * 2.0
    obj = np.zeros((h, w), bool)
    obj[100:160, 140:200] = True
    img[obj] = np.clip(img[obj].astype(int) + 16, 0, 255).astype(np.uint8)
    depth[obj] *= 0.75
    return img, depth, obj


def test_rgbd_model_finds_an_object_only_depth_shows() -> None:
    img, depth, obj = grey_object_scene()
    rgbd = compute_saliency(img, depth)
    paper = compute_saliency(img, depth, BdConfig.paper())
    assert rgbd.fg is not None and rgbd.fg_conf is not None and paper.fg is None
    first = rgbd.attention[0]
    assert np.mean(obj[rgbd.labels == first.label]) > 0.9
    f_rgbd, f_paper = adaptive_prf(rgbd.saliency, obj)[2], adaptive_prf(paper.saliency, obj)[2]
    assert f_rgbd > 0.8 and f_rgbd > f_paper + 0.3
    assert mae(rgbd.saliency, obj) < mae(paper.saliency, obj) - 0.02
    # without depth the 'rgbd' model is the colour model
    no_depth = compute_saliency(img, None)
    assert no_depth.fg is None


def test_paper_model_ignores_the_departure_parameters() -> None:
    img, depth, _ = make_scene(0)
    a = compute_saliency(img, depth, BdConfig.paper())
    b = compute_saliency(img, depth, BdConfig.paper(fg_weight=0.2, fg_bd_gate=0.9,
                                                    refine_radius_frac=0.05))
    np.testing.assert_array_equal(a.saliency, b.saliency)
    np.testing.assert_array_equal(a.saliency, a.region_scores[a.labels])  # constant per region


def test_rgbd_combination_and_stages() -> None:
    img, depth, _ = make_scene(1)
    cfg = BdConfig(fg_bd_gate=0.5, refine_radius_frac=0.0)
    res = compute_saliency(img, depth, cfg)
    assert res.fg is not None and res.fg_conf is not None and res.rs is not None
    assert res.bd is not None
    wc = cfg.fg_weight * res.fg_conf
    p = (1 - wc) * res.rs + wc * res.fg
    bdg = res.bd * (1 - cfg.fg_bd_gate * res.fg_conf * res.fg)
    comb = p * np.exp(-cfg.gamma * bdg)
    np.testing.assert_allclose(res.region_scores, (comb - comb.min()) / (comb.max() - comb.min()),
                               atol=1e-5)
    terms = bd.region_terms(img, depth, cfg)
    np.testing.assert_array_equal(terms.full_labels(), res.labels)
    np.testing.assert_allclose(bd.combine_terms(terms, cfg), res.region_scores)
    # ablations: rs_only = P, bd_only = exp(-gamma BD) of Eqs. 4-7 (no depth gate)
    rs_only = bd.combine_terms(terms, BdConfig.variant('rs_only', fg_bd_gate=0.5))
    np.testing.assert_allclose(rs_only, (p - p.min()) / (p.max() - p.min()), atol=1e-5)
    e = np.exp(-cfg.gamma * res.bd)
    bd_only = bd.combine_terms(terms, BdConfig.variant('bd_only', fg_bd_gate=0.5))
    np.testing.assert_allclose(bd_only, (e - e.min()) / (e.max() - e.min()), atol=1e-5)
    refined = compute_saliency(img, depth, BdConfig(refine_radius_frac=0.02))
    assert not np.array_equal(refined.saliency, refined.region_scores[refined.labels])
    assert np.abs(refined.saliency - refined.region_scores[refined.labels]).mean() < 0.05


# ------------------------------------------------------------------------------- full model


@pytest.mark.parametrize('shape', [(240, 320), (233, 347)])
@pytest.mark.parametrize('model', ['rgbd', 'paper'])
def test_compute_saliency_outputs(shape: tuple[int, int], model: str) -> None:
    img, depth, _ = make_scene(0, *shape)
    cfg = BdConfig() if model == 'rgbd' else BdConfig.paper()
    res = compute_saliency(img, depth, cfg)
    h, w = img.shape[:2]
    assert res.saliency.shape == (h, w) and res.saliency.dtype == np.float32
    assert res.labels.shape == (h, w) and res.labels.dtype == np.int32
    assert 0.0 <= res.saliency.min() and res.saliency.max() <= 1.0
    r = res.region_scores.size
    assert np.array_equal(np.unique(res.labels), np.arange(r))
    assert res.region_scores.max() == pytest.approx(1.0)
    if cfg.refines:
        assert np.abs(res.saliency - res.region_scores[res.labels]).mean() < 0.05
    else:
        np.testing.assert_array_equal(res.saliency, res.region_scores[res.labels])
    scores = [f.score for f in res.attention]
    assert scores == sorted(scores, reverse=True)
    assert [f.rank for f in res.attention] == list(range(1, len(scores) + 1))
    for f in res.attention:
        assert f.area_px >= cfg.min_region_area_frac * h * w and f.score >= cfg.min_saliency
        assert f.area_px == int(np.count_nonzero(res.labels == f.label))
        x, y, bw, bh = f.bbox_xywh
        assert x <= f.centroid_xy[0] <= x + bw and y <= f.centroid_xy[1] <= y + bh
        ys, xs = np.nonzero(res.labels == f.label)
        assert f.centroid_xy == pytest.approx((xs.mean(), ys.mean()))
        assert (x, y, bw, bh) == (xs.min(), ys.min(), xs.max() - xs.min() + 1,
                                  ys.max() - ys.min() + 1)


@pytest.mark.parametrize('seed', [0, 1, 2])
@pytest.mark.parametrize('model', ['rgbd', 'paper'])
def test_full_model_ranks_object_first_and_beats_rs_only(seed: int, model: str) -> None:
    img, depth, obj = make_scene(seed)
    make = BdConfig.variant if model == 'rgbd' else BdConfig.paper
    full = compute_saliency(img, depth, make('full'))
    rs = compute_saliency(img, depth, make('rs_only'))
    first = full.attention[0]
    assert np.mean(obj[full.labels == first.label]) > 0.95
    assert first.area_px > 0.7 * obj.sum()
    assert np.hypot(first.centroid_xy[0] - 0.55 * 320, first.centroid_xy[1] - 0.55 * 240) < 5
    if model == 'paper':
        assert mae(full.saliency, obj) < mae(rs.saliency, obj) - 0.05
    else:  # both are small with the depth foreground; BD still removes most of what is left
        assert mae(full.saliency, obj) < 0.7 * mae(rs.saliency, obj)
    if model == 'paper':
        assert adaptive_prf(full.saliency, obj)[2] > adaptive_prf(rs.saliency, obj)[2] + 0.05
    # (With the depth foreground the primary term alone already finds the disc, and on this
    # toy scene its adaptive F can be the higher one.)
    # The distinctive border strip is suppressed by the background distribution.
    strip = np.zeros_like(obj)
    strip[:24, :192] = True
    assert full.saliency[strip].mean() < 0.5 * rs.saliency[strip].mean()


def test_ablation_maps_paper_model() -> None:
    img, depth, _ = make_scene(1)
    full = compute_saliency(img, depth, BdConfig.paper())
    rs = compute_saliency(img, depth, BdConfig.paper('rs_only'))
    bo = compute_saliency(img, depth, BdConfig.paper('bd_only'))
    assert full.rs is not None and full.bd is not None
    np.testing.assert_array_equal(rs.labels, full.labels)
    np.testing.assert_allclose(rs.region_scores, full.rs, atol=1e-6)
    comb = full.rs * np.exp(-2.5 * full.bd)
    comb = (comb - comb.min()) / (comb.max() - comb.min())
    np.testing.assert_allclose(full.region_scores, comb, atol=1e-5)
    e = np.exp(-2.5 * full.bd)
    np.testing.assert_allclose(bo.region_scores, (e - e.min()) / (e.max() - e.min()), atol=1e-5)


@pytest.mark.parametrize('seed', [0, 1])
def test_depth_holes_handled(seed: int) -> None:
    img, depth, obj = make_scene(seed, holes=True)
    assert np.isnan(depth).any()
    res = compute_saliency(img, depth)
    assert np.isfinite(res.saliency).all()
    assert np.mean(obj[res.labels == res.attention[0].label]) > 0.95
    assert res.attention[0].area_px > 0.7 * obj.sum()
    all_nan = compute_saliency(img, np.full(depth.shape, np.nan, np.float32))
    no_depth = compute_saliency(img, None)
    np.testing.assert_array_equal(all_nan.labels, no_depth.labels)
    assert np.isfinite(all_nan.saliency).all()


@pytest.mark.parametrize('model', ['rgbd', 'paper'])
def test_depth_unit_and_orientation_invariance(model: str) -> None:
    img, depth, _ = make_scene(2)
    cfg = BdConfig(model=model, depth_weight=1.0)
    a = compute_saliency(img, depth, cfg)
    b = compute_saliency(img, depth * 1000.0, cfg)  # millimetres
    np.testing.assert_array_equal(a.labels, b.labels)
    np.testing.assert_allclose(a.saliency, b.saliency, atol=1e-4)
    # 8-bit relative depth (smaller = nearer), as the RGB-D SOD sets: still finds the object.
    d8 = np.clip((depth - 1.0) / 2.0 * 254.0, 0, 254).astype(np.uint8).astype(np.float32) + 1.0
    c = compute_saliency(img, d8, cfg)
    assert c.attention and c.attention[0].area_px > 1500


def test_full_resolution_without_working_downsample() -> None:
    img, depth, obj = make_scene(0, h=90, w=120)
    res = compute_saliency(img, depth, BdConfig(work_width=120, seg_min_size=10))
    assert res.saliency.shape == (90, 120)
    assert np.mean(obj[res.labels == res.attention[0].label]) > 0.9


def test_input_validation() -> None:
    img, depth, _ = make_scene(0, h=60, w=80)
    with pytest.raises(ValueError):
        compute_saliency(img.astype(np.float32), depth)
    with pytest.raises(ValueError):
        compute_saliency(img, depth[:10])


@pytest.mark.skipif(not DEV.is_dir(), reason='rgbd_sod_dev not available')
def test_dev_set_full_beats_ablations_and_paper() -> None:
    import cv2
    variants = {'full': BdConfig(), 'rs_only': BdConfig.variant('rs_only'),
                'bd_only': BdConfig.variant('bd_only'), 'paper': BdConfig.paper()}
    pairs: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {v: [] for v in variants}
    for p in sorted(DEV.glob('*_rgb.png')):
        name = p.name[:-len('_rgb.png')]
        bgr = cv2.imread(str(p))
        d8 = cv2.imread(str(DEV / f'{name}_depth.png'), cv2.IMREAD_GRAYSCALE)
        gt = cv2.imread(str(DEV / f'{name}_gt.png'), cv2.IMREAD_GRAYSCALE)
        assert bgr is not None and d8 is not None and gt is not None
        depth = d8.astype(np.float32) + 1.0
        for v, cfg in variants.items():
            pairs[v].append((compute_saliency(bgr, depth, cfg).saliency, gt))
    res = {v: evaluate_dataset(p) for v, p in pairs.items()}
    # docs/results/saliency.md has the measured figures
    for other in ('rs_only', 'bd_only', 'paper'):
        assert res['full']['mae'] < res[other]['mae'], other
        assert res['full']['f_adaptive'] > res[other]['f_adaptive'], other
    assert res['full']['f_adaptive'] >= 0.70 and res['full']['mae'] <= 0.12
