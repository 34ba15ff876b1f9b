"""Tests of saliency-based object discovery (sdp_ros.algorithms.discovery, segmentation3d,
discovery_svm, discovery_eval)."""
from __future__ import annotations

import json
from pathlib import Path
import warnings

import numpy as np
import pytest

from sdp_ros.algorithms.discovery import (
    R2_UNMEASURABLE,
    DiscoveryConfig,
    candidates_from_regions,
    default_svm_model_path,
    discover_objects,
    local_maxima,
    nms_masks,
    salient_regions,
    score_r1,
    score_r2,
    select_segments,
)
from sdp_ros.algorithms.discovery_ranking import FEATURE_NAMES, SvmModel, candidate_features
from sdp_ros.algorithms.segmentation3d import (
    SurfaceClusterConfig,
    backproject,
    convexity_3d,
    normals_and_curvature,
    supervoxels,
    surface_patches,
)
from sdp_ros.evaluation.discovery_metrics import (
    box_iou_matrix,
    mask_iou_matrix,
    precision_recall_at,
    recall_auc,
    recall_curve,
)
from sdp_ros.evaluation.discovery_training import train

K = (300.0, 300.0, 159.5, 119.5)
DATA = Path(__file__).resolve().parents[3] / 'shared' / 'data' / 'mosd_dev'


def scene(seed: int = 0) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """320x240: grey wall at 1.2 m. A = red flat "paper" on the wall (colour only);
    B = box at 0.8 m whose left 38 % is blue and the rest grey close to the wall colour
    (so colour segmentation recovers only the blue part, depth the whole box)."""
    rng = np.random.default_rng(seed)
    h, w = 240, 320
    img = np.clip(rng.normal(150, 3, (h, w, 3)), 0, 255).astype(np.uint8)
    depth = (np.full((h, w), 1.2) + rng.normal(0, 0.001, (h, w))).astype(np.float32)
    a = np.zeros((h, w), bool)
    a[40:90, 30:90] = True
    img[a] = (40, 40, 210)
    b = np.zeros((h, w), bool)
    b[120:200, 180:280] = True
    img[b] = (138, 138, 138)
    img[120:200, 180:218] = (220, 80, 30)
    depth[b] = (0.8 + rng.normal(0, 0.001, int(b.sum()))).astype(np.float32)
    return img, depth, [a, b]


def cfg_small(**kw: object) -> DiscoveryConfig:
    args: dict[str, object] = dict(ranking='R1', top_n=100, felz_scale=0.5, work_scale=0.5,
                                   surface=SurfaceClusterConfig(grid=2))
    args.update(kw)
    return DiscoveryConfig(**args)  # type: ignore[arg-type]


# ----------------------------------------------------------------------------- blobs

def _bumps() -> np.ndarray:
    yy, xx = np.mgrid[0:60, 0:80].astype(np.float32)
    s = (np.exp(-((yy - 20) ** 2 + (xx - 20) ** 2) / (2 * 6.0 ** 2))
         + 0.6 * np.exp(-((yy - 40) ** 2 + (xx - 60) ** 2) / (2 * 8.0 ** 2)))
    return (s / s.max()).astype(np.float32)


def test_local_maxima_sorted_and_plateaus() -> None:
    s = _bumps()
    m = local_maxima(s, 0.1)
    assert m.shape == (2, 2)
    assert tuple(m[0]) == (20, 20) and tuple(m[1]) == (40, 60)
    # a plateau is one maximum; a plateau touching a higher pixel is none
    p = np.zeros((20, 20), np.float32)
    p[5:8, 5:8] = 0.5
    p[12:15, 12:15] = 0.4
    p[14, 15] = 0.9  # higher neighbour of the second plateau
    m2 = local_maxima(p, 0.1)
    assert [tuple(x) for x in m2] == [(14, 15), (5, 5)]


def test_region_growing_thresholds() -> None:
    s = _bumps()
    regs = salient_regions(s, (0.6, 0.7), min_seed_saliency=0.1)
    assert len(regs) == 4  # 2 maxima x 2 thresholds
    r06, r07 = regs[0], regs[1]
    assert r07.sum() < r06.sum()
    assert not np.any(r07 & ~r06)  # 0.7 region is a subset of the 0.6 region
    assert r06[20, 20] and r07[20, 20]
    # every pixel satisfies sal(l) >= sal(p) >= t * sal(l)
    assert np.all(s[r06] >= 0.6 * 1.0 - 1e-6) and np.all(s[r07] >= 0.7 - 1e-6)
    # the second bump's regions do not contain the first maximum
    assert not regs[2][20, 20] and regs[2][40, 60]
    # growing stops at pixels brighter than the seed: second region excludes bump 1
    assert not np.any(regs[3] & r06)


def test_thirty_percent_overlap_rule() -> None:
    labels = np.zeros((10, 40), np.int32)
    labels[:, 0:10] = 1   # segment 1: 100 px
    labels[:, 10:20] = 2  # segment 2: 100 px
    labels[:, 20:40] = 3
    region = np.zeros((10, 40), bool)
    region.ravel()[np.flatnonzero(labels.ravel() == 1)[:29]] = True   # 29 % of segment 1
    region.ravel()[np.flatnonzero(labels.ravel() == 2)[:31]] = True   # 31 % of segment 2
    sel = select_segments(labels, region, 0.3)
    assert not sel[1] and sel[2] and not sel[3] and not sel[0]
    cands = candidates_from_regions(labels, [region, region], 0.3)
    assert len(cands) == 1  # duplicates merged
    assert np.array_equal(cands[0], labels == 2)
    # label 0 (no segment) is never selected
    sel0 = select_segments(np.zeros((4, 4), np.int32), np.ones((4, 4), bool))
    assert not sel0.any()


def test_r1_formula() -> None:
    sal = np.zeros((10, 10), np.float32)
    sal[2:6, 2:6] = 0.5
    sal[2:4, 2:4] = 1.0
    m = np.zeros((10, 10), bool)
    m[2:6, 2:6] = True
    expect = (4 * 1.0 + 12 * 0.5) / 16 * np.sqrt(16)
    assert score_r1(m, sal) == pytest.approx(expect)
    assert score_r1(m, sal, area_scale=4.0) == pytest.approx(expect * 2)
    assert score_r1(np.zeros((10, 10), bool), sal) == 0.0


# ----------------------------------------------------------------------------- 3D

def _box_points(n: int = 20) -> np.ndarray:
    """Visible faces (front, top, side) of a 0.2 m cube centred 1 m in front of the camera,
    seen from above-left."""
    g = np.linspace(-0.1, 0.1, n)
    a, b = np.meshgrid(g, g)
    a, b = a.ravel(), b.ravel()
    c = np.full_like(a, -0.1)
    pts = np.concatenate([
        np.stack([a, b, c], 1),           # front face (z = -0.1)
        np.stack([a, c, b], 1),           # top face (y = -0.1, camera is above: y up = -y)
        np.stack([c, a, b], 1),           # left face
    ])
    return pts + np.array([0.3, 0.3, 1.0])


def _l_points(n: int = 20) -> np.ndarray:
    """Concave L / step profile facing the camera: a floor and a back wall meeting in an
    inner corner (both visible), plus a front lip."""
    g = np.linspace(-0.1, 0.1, n)
    a, b = np.meshgrid(g, g)
    a, b = a.ravel(), b.ravel()
    back = np.stack([a, b, np.full_like(a, 0.1)], 1)             # back wall, z = +0.1
    floor = np.stack([a, np.full_like(a, 0.1), b], 1)            # floor, y = +0.1 (below)
    lip = np.stack([a, -0.1 + 0.1 * (b + 0.1), np.full_like(a, -0.1)], 1)  # front lip top
    return np.concatenate([back, floor, lip[lip[:, 1] > 0.0]]) + np.array([0.0, 0.0, 1.0])


def test_convexity_box_lower_than_l_shape() -> None:
    k_box = convexity_3d(_box_points())
    k_l = convexity_3d(_l_points())
    assert k_box < 0.005          # a convex surface lies on its visible hull faces
    assert k_l > 0.02             # the inner corner is far from the visible hull faces
    assert k_box < k_l            # paper: the lower kappa, the more convex
    assert np.isnan(convexity_3d(np.zeros((3, 3))))
    # R2 score = -kappa ranks the box first
    h, w = 2, 600
    xyz_box = np.full((h, w, 3), np.nan, np.float32)
    pb = _box_points()
    xyz_box.reshape(-1, 3)[:pb.shape[0]] = pb
    xyz_l = np.full((h, w, 3), np.nan, np.float32)
    pl = _l_points()
    xyz_l.reshape(-1, 3)[:pl.shape[0]] = pl
    mask = np.ones((h, w), bool)
    assert score_r2(mask, xyz_box) > score_r2(mask, xyz_l)
    unmeasurable = score_r2(mask, np.full((h, w, 3), np.nan, np.float32))
    assert unmeasurable == R2_UNMEASURABLE and np.isfinite(unmeasurable)
    assert unmeasurable < score_r2(mask, xyz_l)  # ranks below every measurable candidate


def test_normals_and_surface_patches() -> None:
    img, depth, gt = scene()
    xyz = backproject(depth, K)
    n, c = normals_and_curvature(xyz, 5)
    inner = n[20:100, 150:300]
    assert np.nanmean(np.abs(inner[..., 2])) > 0.99  # fronto-parallel wall: n = (0, 0, -1)
    assert np.nanmean(inner[..., 2]) < 0             # oriented towards the camera
    lab = surface_patches(depth, K, SurfaceClusterConfig(grid=2))
    assert lab.shape == depth.shape and lab.dtype == np.int32
    box_lab = np.bincount(lab[gt[1]]).argmax()
    wall_lab = np.bincount(lab[~gt[1]]).argmax()
    assert box_lab > 0 and wall_lab > 0 and box_lab != wall_lab
    assert np.mean(lab[gt[1]] == box_lab) > 0.85
    # the flat paper is part of the wall patch (depth cannot see it)
    assert np.mean(lab[gt[0]] == wall_lab) > 0.9
    # no depth -> label 0
    d2 = depth.copy()
    d2[:, :40] = np.nan
    lab2 = surface_patches(d2, K, SurfaceClusterConfig(grid=2))
    assert np.all(lab2[:, :40] == 0)
    # output shape option
    assert surface_patches(depth, K, out_shape=(120, 160)).shape == (120, 160)


def test_supervoxels_labels() -> None:
    img, depth, gt = scene()
    d2 = depth.copy()
    d2[:, :20] = np.nan
    lab = supervoxels(img, d2, K, out_shape=(120, 160))
    assert lab.shape == (120, 160) and lab.dtype == np.int32
    assert np.all(lab[:, :10] == 0)
    assert lab.max() > 10


# ----------------------------------------------------------------------------- pipeline

def test_m4_recall_beats_m1_and_m2() -> None:
    for seed in (0, 1):
        img, depth, gt = scene(seed)
        rec = {}
        for meth in ('M1', 'M2', 'M4'):
            res = discover_objects(img, depth, K, cfg_small(method=meth))
            rec[meth] = precision_recall_at([res.candidates], [gt], ks=(100,),
                                            use_boxes=False)[100][1]
        assert rec['M1'] == pytest.approx(0.5) and rec['M2'] == pytest.approx(0.5), rec
        assert rec['M4'] == pytest.approx(1.0), rec
        assert rec['M4'] >= max(rec['M1'], rec['M2'])


def test_discover_objects_outputs_and_determinism() -> None:
    img, depth, gt = scene()
    cfg = cfg_small(method='M4', top_n=5)
    a = discover_objects(img, depth, K, cfg)
    b = discover_objects(img.copy(), depth.copy(), K, cfg)
    assert a.saliency.shape == (240, 320) and a.saliency.dtype == np.float32
    assert 1 <= len(a.candidates) <= 5
    assert [c.rank for c in a.candidates] == list(range(1, len(a.candidates) + 1))
    scores = [c.score for c in a.candidates]
    assert scores == sorted(scores, reverse=True)
    for c in a.candidates:
        assert c.mask.shape == (240, 320) and c.mask.dtype == bool and c.mask.any()
        ys, xs = np.nonzero(c.mask)
        assert c.bbox_xywh == (xs.min(), ys.min(), xs.max() - xs.min() + 1,
                               ys.max() - ys.min() + 1)
        assert c.source in ('M1', 'M2')
    assert len(a.candidates) == len(b.candidates)
    for ca, cb in zip(a.candidates, b.candidates, strict=True):
        assert np.array_equal(ca.mask, cb.mask) and ca.score == cb.score
    # the best R1 candidate is one of the two objects
    assert mask_iou_matrix([a.candidates[0]], gt).max() > 0.5
    # M3 and R2 run too
    r3 = discover_objects(img, depth, K, cfg_small(method='M3', ranking='R2', top_n=10))
    assert r3.candidates and all(c.source == 'M3' for c in r3.candidates)


def test_no_depth_and_validation() -> None:
    img, depth, gt = scene()
    nod = np.full_like(depth, np.nan)
    res = discover_objects(img, nod, K, cfg_small(method='M4', ranking='R2'))
    assert res.candidates and all(c.source == 'M1' for c in res.candidates)
    with pytest.raises(ValueError):
        DiscoveryConfig(method='M5')
    with pytest.raises(ValueError):
        DiscoveryConfig(ranking='R4')
    with pytest.raises(ValueError):
        DiscoveryConfig(thresholds=(0.6, 1.2))
    with pytest.raises(ValueError):
        DiscoveryConfig(overlap=0.0)
    with pytest.raises(ValueError):
        discover_objects(img, depth[:10], K, cfg_small())


def test_nms_masks_drops_near_duplicates() -> None:
    a = np.zeros((20, 20), bool)
    a[0:10, 0:10] = True
    b = a.copy()
    b[10, 0:5] = True      # IoU 100/105 = 0.95
    c = np.zeros((20, 20), bool)
    c[0:10, 0:8] = True    # IoU 0.8
    assert nms_masks([a, b, c], 0.9) == [0, 2]
    assert nms_masks([a, b, c], 0.99) == [0, 1, 2]


# ----------------------------------------------------------------------------- R3 / SVM

def _toy_svm(seed: int = 0) -> tuple[SvmModel, object, object, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(200, 12))
    y = (x[:, 0] + 0.7 * x[:, 8] + 0.4 * rng.normal(size=200) > 0.2).astype(int)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        model, scaler, svc = train(x, y, seed=seed)
    xt = rng.normal(size=(300, 12)) * 1.5
    return model, scaler, svc, xt


def test_numpy_svm_equals_sklearn(tmp_path: Path) -> None:
    model, scaler, svc, xt = _toy_svm()
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        p_sk = svc.predict_proba(scaler.transform(xt))[:, 1]  # type: ignore[attr-defined]
        d_sk = svc.decision_function(scaler.transform(xt))  # type: ignore[attr-defined]
    np.testing.assert_allclose(model.decision_function(xt), d_sk, atol=1e-10)
    np.testing.assert_allclose(model.predict_proba(xt), p_sk, atol=1e-9)
    # JSON round trip (no pickle) gives the same predictor
    path = tmp_path / 'm.json'
    model.save(path)
    d = json.loads(path.read_text())
    assert d['format'] == 'sdp_ros.discovery_svm' and d['version'] == 1
    assert d['feature_names'] == list(FEATURE_NAMES)
    m2 = SvmModel.load(path)
    np.testing.assert_allclose(m2.predict_proba(xt), p_sk, atol=1e-9)
    bad = dict(d, version=99)
    with pytest.raises(ValueError):
        SvmModel.from_json(bad)
    with pytest.raises(ValueError):
        SvmModel.from_json(dict(d, format='pickle'))


def test_candidate_features() -> None:
    img, depth, gt = scene()
    xyz = backproject(depth, K)
    sal = np.full(depth.shape, 0.25, np.float32)
    f = candidate_features(gt[1], sal, xyz, 1.2, float(depth.size))
    assert f.shape == (12,) and np.all(np.isfinite(f))
    assert f[8] == pytest.approx(gt[1].sum() / depth.size)        # area / image area
    assert f[9] == pytest.approx(0.25)                            # mean saliency
    assert f[10] == pytest.approx(2 * (99 + 79) / depth.size, rel=0.02)  # perimeter / area
    assert f[11] == pytest.approx(0.8 / 1.2, abs=0.01)            # mean depth / max depth
    assert f[7] < 0.005                                           # flat face: convex
    f2 = candidate_features(gt[1], sal, xyz, 1.2, float(depth.size) * 4, px_scale=2.0)
    assert f2[8] == pytest.approx(f[8]) and f2[10] == pytest.approx(f[10] / 2)


def test_r3_ranking_with_trained_model(tmp_path: Path) -> None:
    img, depth, gt = scene()
    res = discover_objects(img, depth, K, cfg_small(method='M4', return_features=True))
    x = np.stack([c.features for c in res.candidates if c.features is not None])
    y = (mask_iou_matrix(res.candidates, gt).max(axis=1) > 0.5).astype(int)
    assert 0 < y.sum() < y.size
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        model, _, _ = train(np.vstack([x, x]), np.concatenate([y, y]))
    path = tmp_path / 'svm.json'
    model.save(path)
    r3 = discover_objects(img, depth, K, cfg_small(method='M4', ranking='R3',
                                                   svm_model_path=str(path)))
    assert all(0.0 <= c.score <= 1.0 for c in r3.candidates)
    # the classifier trained on this scene ranks a true object first
    assert mask_iou_matrix([r3.candidates[0]], gt).max() > 0.5


def test_shipped_model_loads() -> None:
    p = default_svm_model_path()
    assert p is not None and p.name == 'discovery_svm.json'
    m = SvmModel.load(p)
    assert m.support_vectors.shape[1] == 12
    img, depth, _ = scene()
    res = discover_objects(img, depth, K, cfg_small(ranking='R3', top_n=3))
    assert res.candidates and all(0.0 <= c.score <= 1.0 for c in res.candidates)


# ----------------------------------------------------------------------------- evaluation

def test_precision_recall_and_auc() -> None:
    gt1 = np.zeros((20, 20), bool)
    gt1[0:10, 0:10] = True
    gt2 = np.zeros((20, 20), bool)
    gt2[12:20, 12:20] = True
    miss = np.zeros((20, 20), bool)
    miss[0:3, 15:20] = True
    frame1 = [miss, gt2, gt1, gt1]  # ranked
    pr = precision_recall_at([frame1], [[gt1, gt2]], ks=(1, 2, 3, 4), use_boxes=False)
    assert pr[1] == (0.0, 0.0)
    assert pr[2] == (0.5, 0.5)
    assert pr[3] == (pytest.approx(2 / 3), 1.0)
    assert pr[4] == (0.75, 1.0)
    curve = recall_curve([frame1], [[gt1, gt2]], max_n=4, use_boxes=False)
    np.testing.assert_allclose(curve, [0, 0.5, 1, 1])
    assert recall_auc([frame1], [[gt1, gt2]], max_n=4, use_boxes=False) == pytest.approx(0.625)
    # boxes: an L-shaped candidate whose box equals gt1's box counts with boxes only
    ell = gt1.copy()
    ell[2:10, 2:10] = False
    ell[9, 9] = True  # keeps gt1's box; mask IoU 0.37
    assert precision_recall_at([[ell]], [[gt1]], ks=(1,), use_boxes=True)[1] == (1.0, 1.0)
    assert precision_recall_at([[ell]], [[gt1]], ks=(1,), use_boxes=False)[1] == (0.0, 0.0)
    assert box_iou_matrix([(0, 0, 9, 9)], [(0, 0, 4, 9)])[0, 0] == pytest.approx(0.5)


@pytest.mark.skipif(not DATA.is_dir(), reason='shared mOSD dev data not available')
def test_mosd_frame_sanity() -> None:
    from sdp_ros.evaluation.discovery_metrics import load_frames

    fr = load_frames(DATA, names=['learn1'])[0]
    res = discover_objects(fr.bgr, fr.depth_m, fr.intrinsics,
                           DiscoveryConfig(method='M4', ranking='R1', top_n=50))
    pr = precision_recall_at([res.candidates], [fr.gt_masks], ks=(50,))
    assert pr[50][1] >= 0.5


def test_joint_candidate_selection_equals_separate() -> None:
    from sdp_ros.algorithms.discovery import _candidates_multi, _grow_regions

    rng = np.random.default_rng(4)
    l1 = rng.integers(0, 7, (30, 40)).astype(np.int32)
    l1 = np.kron(l1[::5, ::5], np.ones((5, 5), np.int32))[:30, :40]
    l2 = (np.arange(40)[None, :] // 9 + 1).repeat(30, axis=0).astype(np.int32)
    sal = rng.random((30, 40)).astype(np.float32)
    regs = _grow_regions(sal, (0.6, 0.7), 0.2, 50)
    full = [r.full((30, 40)) for r in regs]
    joint = _candidates_multi([l1, l2], regs, 0.3, 1)
    for lab, got in zip((l1, l2), joint, strict=True):
        ref = candidates_from_regions(lab, full, 0.3, 1)
        assert len(ref) == len(got) > 0
        assert all(np.array_equal(a, b) for a, b in zip(ref, got, strict=True))
