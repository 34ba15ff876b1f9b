"""Tests of saliency-based object discovery (sdp_ros.algorithms.discovery, segmentation3d,
discovery_svm, discovery_eval)."""
from __future__ import annotations

import json
from pathlib import Path
import warnings

import numpy as np
import pytest

from sdp_ros.algorithms.camera import Intrinsics
from sdp_ros.algorithms.depth_geometry import (
    backproject,
    convexity_3d,
    normals_and_curvature,
    upsample_labels,
)
from sdp_ros.algorithms.discovery import (
    DiscoveryConfig,
    default_svm_model_path,
    discover_objects,
    generate_candidates,
    rank_candidates,
)
from sdp_ros.algorithms.discovery_candidates import CandidatePool
from sdp_ros.algorithms.discovery_features import (
    DEFAULT_FEATURE_NAMES,
    FEATURE_NAMES,
    PAPER_FEATURE_NAMES,
    candidate_features,
    hu_moments,
    pool_features,
)
from sdp_ros.algorithms.discovery_fusion import fuse_ranking, nms_masks
from sdp_ros.algorithms.discovery_ranking import R2_UNMEASURABLE, SvmModel, score_r1, score_r2
from sdp_ros.algorithms.salient_regions import local_maxima, salient_regions
from sdp_ros.algorithms.segment_selection import candidates_from_regions, select_segments
from sdp_ros.algorithms.segmentation3d import (
    SurfaceClusterConfig,
    convex_groups,
    fill_gaps,
    surface_patches,
    surface_segmentation,
)
from sdp_ros.algorithms.supervoxels import supervoxel_segmentation, supervoxels
from sdp_ros.evaluation.discovery_metrics import (
    box_iou_matrix,
    mask_iou_matrix,
    precision_recall_at,
    recall_auc,
    recall_curve,
)
from sdp_ros.evaluation.discovery_training import train

K = Intrinsics(300.0, 300.0, 159.5, 119.5)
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

def _toy_data(seed: int = 0, d: int = 12) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(200, d))
    y = (x[:, 0] + 0.7 * x[:, 8] + 0.4 * rng.normal(size=200) > 0.2).astype(int)
    return x, y, rng.normal(size=(300, d)) * 1.5


def test_numpy_svm_equals_sklearn_libsvm_v1(tmp_path: Path) -> None:
    """Version-1 models (libsvm Platt scaling of SVC(probability=True)) are reproduced."""
    from sklearn.preprocessing import StandardScaler
    from sklearn.svm import SVC

    x, y, xt = _toy_data()
    scaler = StandardScaler().fit(x)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')  # probability=True is deprecated in scikit-learn 1.9
        svc = SVC(kernel='rbf', gamma='scale', probability=True, random_state=0).fit(
            scaler.transform(x), y)
        p_sk = svc.predict_proba(scaler.transform(xt))[:, 1]
    d_sk = svc.decision_function(scaler.transform(xt))
    model = SvmModel.from_sklearn(scaler, svc)
    # the kernel matrix is evaluated in single precision: decisions agree to ~1e-6
    np.testing.assert_allclose(model.decision_function(xt), d_sk, atol=1e-5)
    np.testing.assert_allclose(model.predict_proba(xt), p_sk, atol=1e-5)
    v1 = dict(model.to_json(), version=1)
    v1.pop('probability')
    v1.pop('source_offsets')
    m1 = SvmModel.from_json(v1)
    assert m1.probability == 'libsvm'
    np.testing.assert_allclose(m1.predict_proba(xt), p_sk, atol=1e-5)
    with pytest.raises(ValueError):  # version 1 means the paper's 12 features
        SvmModel.from_json(dict(v1, feature_names=list(DEFAULT_FEATURE_NAMES[:12])))


def test_svm_model_json_round_trip_v2(tmp_path: Path) -> None:
    x, y, xt = _toy_data(1, len(DEFAULT_FEATURE_NAMES))
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        model = train(x, y, feature_names=DEFAULT_FEATURE_NAMES)
    assert model.probability == 'sigmoid'
    f = model.decision_function(xt)
    np.testing.assert_allclose(model.predict_proba(xt),
                               1.0 / (1.0 + np.exp(model.prob_a * f + model.prob_b)))
    path = tmp_path / 'm.json'
    model.save(path)
    d = json.loads(path.read_text())
    assert d['format'] == 'sdp_ros.discovery_svm' and d['version'] == 2
    assert d['feature_names'] == list(DEFAULT_FEATURE_NAMES)
    m2 = SvmModel.load(path)
    np.testing.assert_array_equal(m2.predict_proba(xt), model.predict_proba(xt))
    # source offsets shift the decision of that source's candidates only
    m3 = SvmModel.from_json(dict(d, source_offsets={'M1': -2.0}))
    srcs = ['M1', 'M2'] * 150
    np.testing.assert_allclose(m3.decision_function(xt, srcs) - f,
                               [-2.0 if s == 'M1' else 0.0 for s in srcs])
    np.testing.assert_allclose(m3.decision_function(xt), f)  # no sources: plain decision
    for bad in (dict(d, version=99), dict(d, format='pickle'), dict(d, kernel='linear'),
                dict(d, feature_names=['hu1'] * len(DEFAULT_FEATURE_NAMES)),
                dict(d, source_offsets={'M9': 1.0})):
        with pytest.raises(ValueError):
            SvmModel.from_json(bad)


def test_candidate_features() -> None:
    img, depth, gt = scene()
    xyz = backproject(depth, K)
    sal = np.full(depth.shape, 0.25, np.float32)
    f = candidate_features(gt[1], sal, xyz, 1.2, float(depth.size))
    assert f.shape == (12,) and np.all(np.isfinite(f))
    assert f[8] == pytest.approx(gt[1].sum() / depth.size)        # area / image area
    assert f[9] == pytest.approx(0.25)                            # mean saliency
    assert f[10] == pytest.approx(2 * (100 + 80) / depth.size)    # crack perimeter / area
    assert f[11] == pytest.approx(0.8 / 1.2, abs=0.01)            # mean depth / max depth
    assert f[7] < 0.005                                           # flat face: convex
    f2 = candidate_features(gt[1], sal, xyz, 1.2, float(depth.size) * 4, px_scale=2.0)
    assert f2[8] == pytest.approx(f[8]) and f2[10] == pytest.approx(f[10] / 2)


def test_pool_features_equal_single_and_cv2_hu() -> None:
    import cv2

    img, depth, gt = scene()
    xyz = backproject(depth, K)
    rng = np.random.default_rng(3)
    sal = rng.random(depth.shape).astype(np.float32)
    masks = [gt[0], gt[1], gt[0] | gt[1], np.zeros(depth.shape, bool)]
    ell = np.zeros(depth.shape, bool)
    ell[30:90, 40:60] = True
    ell[70:90, 40:120] = True
    masks.append(ell)
    srcs = ['M1', 'M2', 'M3', 'M1', 'M2']
    f = pool_features(masks, sal, xyz, 1.2, float(depth.size), 1.0, FEATURE_NAMES, srcs,
                      [1, 2, 3, 4, 5])
    assert f.shape == (5, len(FEATURE_NAMES)) and np.all(np.isfinite(f))
    assert not f[3].any()  # empty mask: zeros
    for i, m in enumerate(masks):
        one = candidate_features(m, sal, xyz, 1.2, float(depth.size), 1.0, FEATURE_NAMES,
                                 srcs[i], i + 1)
        np.testing.assert_allclose(one, f[i], rtol=1e-9, atol=1e-12)
    # Hu moments equal OpenCV's
    raw_hu = hu_moments(np.array([[float(m.sum())] + [0.0] * 9 for m in masks[:1]]))
    assert raw_hu.shape == (1, 7)
    for i in (0, 1, 4):
        hu = cv2.HuMoments(cv2.moments(masks[i].astype(np.uint8), binaryImage=True)).ravel()
        want = -np.sign(hu) * np.log10(np.maximum(np.abs(hu), 1e-30))
        np.testing.assert_allclose(f[i, :6], want[:6], atol=1e-6)
    col = {n: j for j, n in enumerate(FEATURE_NAMES)}
    assert f[4, col['fill_ratio']] == pytest.approx(ell.sum() / (60 * 80))
    assert f[1, col['source_m2']] == 1.0 and f[1, col['source_m1']] == 0.0
    assert f[2, col['n_segments']] == 3.0
    # the box stands 0.4 m in front of the wall around it; its extent is ~its size
    assert f[1, col['depth_contrast_m']] == pytest.approx(0.4, abs=0.02)
    assert f[1, col['depth_std_m']] < 0.005
    xs = xyz[gt[1]]
    size = np.sqrt(12 * xs.var(axis=0).sum())
    assert f[1, col['extent_3d_m']] == pytest.approx(size, rel=1e-6)
    assert f[0, col['depth_valid_frac']] == 1.0
    with pytest.raises(ValueError, match='unknown'):
        pool_features(masks, sal, xyz, 1.2, 1.0, names=('bogus',))


def test_r3_ranking_with_trained_model(tmp_path: Path) -> None:
    img, depth, gt = scene()
    res = discover_objects(img, depth, K, cfg_small(method='M4', return_features=True))
    x = np.stack([c.features for c in res.candidates if c.features is not None])
    y = (mask_iou_matrix(res.candidates, gt).max(axis=1) > 0.5).astype(int)
    assert 0 < y.sum() < y.size
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        model = train(np.vstack([x, x]), np.concatenate([y, y]), feature_names=FEATURE_NAMES)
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
    assert m.feature_names == DEFAULT_FEATURE_NAMES
    assert m.support_vectors.shape[1] == len(DEFAULT_FEATURE_NAMES)
    # the model records how it was trained (command, frames, scene groups, labels)
    assert m.meta['command'].startswith('python -m sdp_ros.evaluation.discovery_training train')
    assert m.meta['label'].startswith('box IoU > 0.5') and m.meta['frames']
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
    from sdp_ros.algorithms.salient_regions import _grow_regions
    from sdp_ros.algorithms.segment_selection import _candidates_multi

    rng = np.random.default_rng(4)
    l1 = rng.integers(0, 7, (30, 40)).astype(np.int32)
    l1 = np.kron(l1[::5, ::5], np.ones((5, 5), np.int32))[:30, :40]
    l2 = (np.arange(40)[None, :] // 9 + 1).repeat(30, axis=0).astype(np.int32)
    sal = rng.random((30, 40)).astype(np.float32)
    regs = _grow_regions(sal, (0.6, 0.7), 0.2, 50)
    full = [r.full((30, 40)) for r in regs]
    joint, _ = _candidates_multi([l1, l2], regs, 0.3, 1)
    for lab, got in zip((l1, l2), joint, strict=True):
        ref = candidates_from_regions(lab, full, 0.3, 1)
        assert len(ref) == len(got) > 0
        assert all(np.array_equal(a, b) for a, b in zip(ref, got, strict=True))


# ----------------------------------------------------------------------------- tabletop scene

KINECT = Intrinsics(525.0, 525.0, 319.5, 239.5)


def tabletop(h: int = 480, w: int = 640, seed: int = 0
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ray-cast Kinect-like tabletop: a camera 0.45 m above a table looking down at 45 deg,
    a cup-sized cylinder (r 4 cm, 12 cm tall, label 1) and a box (10 x 8 x 12 cm, turned
    30 deg, label 2). Returns colour (BGR), depth (m, 1 mm noise) and labels (0 = table)."""
    rng = np.random.default_rng(seed)
    fx, fy, cx, cy = KINECT.fx * w / 640, KINECT.fy * h / 480, (w - 1) / 2, (h - 1) / 2
    cam = np.array([0.0, -0.45, 0.45])
    f = -cam / np.linalg.norm(cam)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    rot = np.stack([r, np.cross(f, r), f])  # rows: camera x (right), y (down), z (forward)
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    d = np.stack([(u - cx) / fx, (v - cy) / fy, np.ones_like(u)], -1) @ rot  # world dirs
    t = np.full((h, w), np.inf)
    lab = np.full((h, w), -1, np.int32)
    tp = -cam[2] / np.minimum(d[..., 2], -1e-9)
    hit = tp > 0
    t[hit], lab[hit] = tp[hit], 0
    # cylinder side and top
    c0, rad, hc = np.array([-0.05, 0.0]), 0.04, 0.12
    ox, oy = cam[0] - c0[0], cam[1] - c0[1]
    a = d[..., 0] ** 2 + d[..., 1] ** 2
    b = 2 * (ox * d[..., 0] + oy * d[..., 1])
    disc = b * b - 4 * a * (ox * ox + oy * oy - rad * rad)
    ts = (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a)
    z = cam[2] + ts * d[..., 2]
    ok = (disc > 0) & (ts > 0) & (z >= 0) & (z <= hc) & (ts < t)
    t[ok], lab[ok] = ts[ok], 1
    tt = (hc - cam[2]) / np.minimum(d[..., 2], -1e-9)
    px, py = cam[0] + tt * d[..., 0] - c0[0], cam[1] + tt * d[..., 1] - c0[1]
    ok = (tt > 0) & (px * px + py * py <= rad * rad) & (tt < t)
    t[ok], lab[ok] = tt[ok], 1
    # box: slabs in its own frame (turned 30 deg about the vertical)
    ang = np.radians(30.0)
    rz = np.array([[np.cos(ang), np.sin(ang), 0], [-np.sin(ang), np.cos(ang), 0], [0, 0, 1]])
    bc, half = np.array([0.12, 0.05, 0.06]), np.array([0.05, 0.04, 0.06])
    o = rz @ (cam - bc)
    dl = d @ rz.T
    with np.errstate(divide='ignore', invalid='ignore'):
        t1 = (-half - o) / dl
        t2 = (half - o) / dl
    tn = np.nanmax(np.minimum(t1, t2), axis=-1)
    tf = np.nanmin(np.maximum(t1, t2), axis=-1)
    ok = (tn < tf) & (tn > 0) & (tn < t)
    t[ok], lab[ok] = tn[ok], 2
    depth = (t + rng.normal(0, 0.001, t.shape)).astype(np.float32)
    depth[~np.isfinite(t)] = np.nan
    img = np.zeros((h, w, 3), np.uint8)
    img[lab == 0] = (150, 170, 190)
    img[lab == 1] = (235, 235, 240)
    img[lab == 2] = (40, 40, 200)
    img = np.clip(img.astype(np.int16) + rng.integers(-4, 5, img.shape), 0, 255).astype(np.uint8)
    return img, depth, lab


def test_m2_covers_curved_objects_and_groups_objects() -> None:
    """The planar patches of the paper leave much of a cup unlabelled; filling the gaps
    covers it, and the convex groups join each object's surfaces and keep it apart from the
    table (a concave connection)."""
    img, depth, lab = tabletop()
    cup, box = lab == 1, lab == 2
    paper = surface_patches(depth, KINECT, SurfaceClusterConfig(fill_gaps=False))
    seg = surface_segmentation(depth, KINECT)
    assert seg.groups is not None
    cov_paper = float((paper[cup] > 0).mean())
    cov = float((seg.patches[cup] > 0).mean())
    assert cov >= 0.95 and cov > cov_paper + 0.1, (cov, cov_paper)
    for obj in (cup, box):
        g = np.bincount(seg.groups[obj]).argmax()
        assert g > 0 and np.mean(seg.groups[obj] == g) > 0.85
        assert np.mean(seg.groups[lab == 0] == g) < 0.01  # not merged with the table
    assert np.bincount(seg.groups[cup]).argmax() != np.bincount(seg.groups[box]).argmax()
    # the box's visible faces are separate planar patches but one group
    assert len(np.unique(seg.patches[box & (seg.patches > 0)])) >= 2
    # M2 with object hypotheses finds both objects with a single candidate each
    res = discover_objects(img, depth, KINECT, DiscoveryConfig(method='M2', ranking='R1'))
    ious = mask_iou_matrix(res.candidates, [cup, box])
    assert ious.max(axis=0).min() > 0.8


def test_m3_groups_are_object_sized() -> None:
    img, depth, lab = tabletop()
    seg = supervoxel_segmentation(img, depth, KINECT)
    assert seg.groups is not None
    n_sv = len(np.unique(seg.patches)) - 1
    n_g = len(np.unique(seg.groups)) - 1
    assert n_g < n_sv / 3
    for k in (1, 2):
        obj = lab == k
        g = np.bincount(seg.groups[obj]).argmax()
        assert np.mean(seg.groups[obj] == g) > 0.8
        # a group holding the object is not the table
        assert np.mean(seg.groups[lab == 0] == g) < 0.05


def test_convex_groups_and_fill_gaps_units() -> None:
    # two planes meeting in a convex edge (a roof seen from above) merge; a concave
    # valley does not; label 0 is never merged
    h, w = 20, 40
    x = (np.arange(w) - w / 2) * 0.01
    for sign, merged in ((1.0, True), (-1.0, False)):
        z = 1.0 + sign * np.abs(x)[None, :].repeat(h, 0)
        xyz = np.dstack([np.broadcast_to(x, (h, w)), np.zeros((h, w)) +
                         np.arange(h)[:, None] * 0.01, z]).astype(np.float32)
        n = np.zeros((h, w, 3), np.float32)
        left = np.arange(w) < w // 2
        for cols, s in ((left, 1.0), (~left, -1.0)):
            v = np.array([-sign * s, 0.0, -1.0])  # (dz/dx, 0, -1): towards the camera
            n[:, cols] = v / np.linalg.norm(v)
        labels = np.where(left[None, :], 1, 2).repeat(h, 0).astype(np.int32)
        labels[0, 0] = 0
        g = convex_groups(labels, xyz, n)
        assert g[0, 0] == 0
        assert (g[5, 5] == g[5, -5]) == merged, sign
    # a gap between two patches on one plane is filled; across a depth step it is not
    z = np.full((10, 30), 1.0, np.float32)
    z[:, 20:] = 1.3
    xyz = np.dstack([np.zeros_like(z), np.zeros_like(z), z])
    n = np.zeros((10, 30, 3), np.float32)
    n[..., 2] = -1.0
    lab = np.zeros((10, 30), np.int32)
    lab[:, :10] = 1
    lab[:, 22:] = 2
    out = fill_gaps(lab, xyz, n, iters=12)
    assert np.all(out[:, 10:20] == 1) and np.all(out[:, 20:22] == 2)
    assert np.array_equal(fill_gaps(lab, xyz, n, iters=0), lab)


# ----------------------------------------------------------------------------- fusion rule

def _pool(boxes: list[tuple[int, int, int, int]], sources: list[str]) -> CandidatePool:
    h, w = 60, 80
    masks = []
    for x0, y0, x1, y1 in boxes:
        m = np.zeros((h, w), bool)
        m[y0:y1 + 1, x0:x1 + 1] = True
        masks.append(m)
    return CandidatePool((h, w), np.zeros((h, w), np.float32), np.zeros((h, w), np.float32),
                         None, masks, sources, [1] * len(masks),
                         np.asarray(boxes, np.float64), None)


def test_fusion_duplicate_never_takes_a_slot_from_a_distinct_object() -> None:
    """Object A is found by colour and depth, twice by depth, all scored above object B; the
    late fusion puts B second, the copies of A after it. The paper's pool merge does not."""
    a = (10, 10, 29, 29)
    pool = _pool([a, (11, 10, 29, 30), (10, 11, 30, 29), (50, 30, 69, 49), (9, 9, 28, 29)],
                 ['M1', 'M2', 'M2', 'M2', 'M1'])
    scores = [0.95, 0.9, 0.85, 0.6, 0.8]
    cfg = DiscoveryConfig(ranking='R3', fusion='nms', top_n=5)
    res = rank_candidates(pool, cfg, scores=scores)
    assert [c.bbox_xywh for c in res.candidates[:2]] == [(10, 10, 20, 20), (50, 30, 20, 20)]
    assert [c.raw_score for c in res.candidates] == [0.95, 0.6, 0.9, 0.85, 0.8]
    assert [c.score for c in res.candidates] == [0.95, 0.6, 0.6, 0.6, 0.6]  # non-increasing
    paper = rank_candidates(pool, DiscoveryConfig(ranking='R3', fusion='pool', top_n=5,
                                                  dedup_iou=1.0), scores=scores)
    assert paper.candidates[4].bbox_xywh == (50, 30, 20, 20)  # B only last
    # a distinct candidate below the plausibility floor competes with the duplicates
    low = rank_candidates(pool, DiscoveryConfig(ranking='R3', fusion='nms', min_score=0.7,
                                                top_n=5), scores=scores)
    assert [c.raw_score for c in low.candidates] == [0.95, 0.9, 0.85, 0.8, 0.6]


def test_fuse_ranking_invariants() -> None:
    from hypothesis import given, settings
    from hypothesis import strategies as st

    box = st.tuples(st.integers(0, 40), st.integers(0, 40), st.integers(1, 30),
                    st.integers(1, 30)).map(lambda b: (b[0], b[1], b[0] + b[2], b[1] + b[3]))

    @settings(max_examples=150, deadline=None)
    @given(st.lists(st.tuples(box, st.floats(0.0, 1.0)), min_size=0, max_size=25),
           st.sampled_from([0.3, 0.5, 0.7]))
    def check(items: list, thr: float) -> None:
        boxes = np.array([b for b, _ in items], np.float64).reshape(-1, 4)
        sc = np.array([s for _, s in items])
        first, rest = fuse_ranking(boxes, sc, thr)
        assert sorted(first + rest) == list(range(len(items)))
        from sdp_ros.algorithms.discovery_fusion import box_iou
        iou = box_iou(boxes, boxes)
        for j, i in enumerate(first):  # kept: distinct from every better kept one
            assert all(iou[i, k] <= thr for k in first[:j])
            assert j == 0 or sc[first[j - 1]] >= sc[i]
        for i in rest:  # every duplicate overlaps a better kept candidate
            assert any(iou[i, k] > thr and (sc[k] > sc[i] or (sc[k] == sc[i] and k < i))
                       for k in first)

    check()


# ----------------------------------------------------------------------------- any frame shape

@pytest.mark.parametrize('shape', [(1, 40), (2, 40), (3, 3), (40, 1), (40, 2), (7, 5),
                                   (2, 700), (9, 9)])
def test_small_frames_give_empty_or_valid_results(shape: tuple[int, int]) -> None:
    rng = np.random.default_rng(0)
    img = rng.integers(0, 255, shape + (3,), dtype=np.uint8)
    depth = rng.uniform(0.5, 2.0, shape).astype(np.float32)
    k = Intrinsics(100.0, 100.0, shape[1] / 2, shape[0] / 2)
    for method in ('M1', 'M2', 'M3', 'M4'):
        for ranking in ('R1', 'R2', 'R3'):
            res = discover_objects(img, depth, k, DiscoveryConfig(method=method,
                                                                  ranking=ranking))
            assert res.saliency.shape == shape
            for c in res.candidates:
                assert c.mask.shape == shape and c.mask.any()
    assert upsample_labels(np.zeros((0, 5), np.int32), shape, 4).shape == shape
    assert surface_patches(depth, k).shape == shape


def test_empty_frames_are_value_errors() -> None:
    for shape in ((0, 10), (10, 0)):
        with pytest.raises(ValueError, match='empty'):
            discover_objects(np.zeros(shape + (3,), np.uint8), np.zeros(shape, np.float32), K)


# ----------------------------------------------------------------------------- resolution

def test_working_resolution_maps_masks_back() -> None:
    img, depth, lab = tabletop(360, 640)
    big = np.repeat(np.repeat(img, 2, 0), 2, 1)
    dbig = np.repeat(np.repeat(depth, 2, 0), 2, 1)
    k_small = Intrinsics(KINECT.fx, KINECT.fy, 319.5, 179.5)
    k_big = Intrinsics(2 * KINECT.fx, 2 * KINECT.fy, 639.5, 359.5)
    cfg = DiscoveryConfig(method='M2', ranking='R1', top_n=10)
    small = discover_objects(img, depth, k_small, cfg)
    res = discover_objects(big, dbig, k_big, cfg)  # 1280x720 -> processed at 640x360
    assert res.saliency.shape == (720, 1280)
    assert len(res.candidates) == len(small.candidates) > 0
    for cb, cs in zip(res.candidates, small.candidates, strict=True):
        m = cb.mask
        assert m.shape == (720, 1280)
        assert np.array_equal(m[::2, ::2], cs.mask)
        ys, xs = np.nonzero(m)
        assert cb.bbox_xywh == (xs.min(), ys.min(), xs.max() - xs.min() + 1,
                                ys.max() - ys.min() + 1)
        assert cb.area_px == ys.size
    with pytest.raises(ValueError, match='work_width'):
        DiscoveryConfig(work_width=8)


def test_lazy_candidate_box_and_area_equal_the_upsampled_mask() -> None:
    from sdp_ros.algorithms.discovery_candidates import Candidate, upsample_counts

    rng = np.random.default_rng(2)
    for full in ((333, 500), (480, 640), (121, 161)):
        maps = (upsample_counts(120, full[0]), upsample_counts(160, full[1]))
        for _ in range(5):
            work = np.zeros((120, 160), bool)
            y0, x0 = rng.integers(0, 100), rng.integers(0, 140)
            work[y0:y0 + rng.integers(1, 20), x0:x0 + rng.integers(1, 20)] = True
            lazy = Candidate(work_mask=work, maps=maps)
            eager = Candidate(mask=lazy.mask)
            assert lazy.mask.shape == full
            assert lazy.bbox_xywh == eager.bbox_xywh and lazy.area_px == eager.area_px
    with pytest.raises(ValueError):
        Candidate()


def test_generate_then_rank_equals_discover() -> None:
    img, depth, gt = scene()
    cfg = cfg_small(method='M4', top_n=20)
    pool = generate_candidates(img, depth, K, cfg)
    a = rank_candidates(pool, cfg)
    b = discover_objects(img, depth, K, cfg)
    assert [c.bbox_xywh for c in a.candidates] == [c.bbox_xywh for c in b.candidates]
    m1 = pool.subset(('M1',))
    assert set(m1.sources) == {'M1'} and len(m1) == pool.sources.count('M1')
    r1 = rank_candidates(m1, cfg_small(method='M1', top_n=20))
    ref = discover_objects(img, depth, K, cfg_small(method='M1', top_n=20))
    assert [c.bbox_xywh for c in r1.candidates] == [c.bbox_xywh for c in ref.candidates]
    # the default features: the paper's without convexity and depth_norm, plus the extras
    assert 'convexity_m' not in DEFAULT_FEATURE_NAMES and 'depth_norm' not in \
        DEFAULT_FEATURE_NAMES
    assert set(DEFAULT_FEATURE_NAMES) - set(PAPER_FEATURE_NAMES) and \
        set(PAPER_FEATURE_NAMES) - set(DEFAULT_FEATURE_NAMES) == {'convexity_m', 'depth_norm'}
