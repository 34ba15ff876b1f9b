"""Every R3 feature against a slow reference written from its definition (one candidate at a
time, plain loops and OpenCV's own moments), on masks with holes, at the image border, with
missing depth, and at a working resolution (``px_scale``)."""
from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from sdp_ros.algorithms.depth_geometry import convexity_3d
from sdp_ros.algorithms.discovery_features import (
    FEATURE_NAMES,
    NO_DEPTH_CONVEXITY_M,
    pool_features,
)

H, W = 36, 48


def scene(seed: int = 0) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    sal = rng.random((H, W)).astype(np.float32)
    ys, xs = np.mgrid[0:H, 0:W].astype(np.float32)
    z = (1.0 + 0.02 * xs + 0.01 * ys + 0.05 * rng.random((H, W))).astype(np.float32)
    z[rng.random((H, W)) < 0.15] = np.nan
    xyz = np.dstack([(xs - W / 2) * z / 40.0, (ys - H / 2) * z / 40.0, z]).astype(np.float32)
    xyz[~np.isfinite(z)] = np.nan
    masks = []
    m = np.zeros((H, W), bool)
    m[5:20, 8:30] = True
    m[10:14, 15:20] = False  # a hole
    masks.append(m)
    m = np.zeros((H, W), bool)
    m[0:10, 0:6] = True  # at the corner (ring clipped)
    masks.append(m)
    m = np.zeros((H, W), bool)
    cv2.circle(m.view(np.uint8), (34, 24), 7, 1, -1)
    masks.append(m.astype(bool))
    m = np.zeros((H, W), bool)
    m[30:34, 40:44] = True
    xyz[30:34, 40:44] = np.nan  # no depth at all
    masks.append(m)
    masks.append(np.zeros((H, W), bool))  # empty
    return masks, sal, xyz


def reference(m: np.ndarray, sal: np.ndarray, xyz: np.ndarray, max_depth: float,
              image_area: float, px: float, source: str, n_seg: int) -> dict[str, float]:
    f: dict[str, float] = {}
    area = float(m.sum())
    hu = cv2.HuMoments(cv2.moments(m.astype(np.uint8), binaryImage=True)).ravel()
    for j in range(7):
        f[f'hu{j + 1}'] = float(-np.sign(hu[j]) * math.log10(max(abs(hu[j]), 1e-30)))
    f['area_norm'] = area * px * px / image_area
    f['mean_saliency'] = float(sal[m].mean())
    crack = 0  # pixel edges between the mask and its outside (the image border counts)
    for r, c in zip(*np.nonzero(m), strict=True):
        for dr, dc in ((0, 1), (0, -1), (1, 0), (-1, 0)):
            rr, cc = r + dr, c + dc
            crack += not (0 <= rr < H and 0 <= cc < W and m[rr, cc])
    f['perimeter_norm'] = crack * px / image_area
    pts = xyz[m]
    pts = pts[np.isfinite(pts[:, 2])].astype(np.float64)
    has = pts.shape[0] > 0
    f['depth_norm'] = float(pts[:, 2].mean() / max_depth) if has else 1.0
    if pts.shape[0] >= 4 and math.isfinite(convexity_3d(pts.astype(np.float32))):
        f['convexity_m'] = float(convexity_3d(pts.astype(np.float32)))
    else:
        f['convexity_m'] = NO_DEPTH_CONVEXITY_M
    ys, xs = np.nonzero(m)
    y0, y1, x0, x1 = ys.min(), ys.max() + 1, xs.min(), xs.max() + 1
    f['fill_ratio'] = area / ((y1 - y0) * (x1 - x0))
    f['depth_valid_frac'] = pts.shape[0] / area
    f['depth_std_m'] = float(pts[:, 2].std()) if has else 0.0
    f['extent_3d_m'] = float(math.sqrt(12 * pts.var(axis=0).sum())) if has else 0.0
    pad = max(2, int(np.rint(0.25 * math.sqrt(area))))
    ring = np.zeros((H, W), bool)
    ring[max(0, y0 - pad):min(H, y1 + pad), max(0, x0 - pad):min(W, x1 + pad)] = True
    ring &= ~m
    f['saliency_contrast'] = float(sal[m].mean() - sal[ring].mean())
    rz = xyz[ring][:, 2]
    rz = rz[np.isfinite(rz)]
    f['depth_contrast_m'] = float(rz.mean() - pts[:, 2].mean()) if has and rz.size else 0.0
    f['n_segments'] = float(n_seg)
    for s in ('M1', 'M2', 'M3'):
        f[f'source_{s.lower()}'] = float(source == s)
    return f


@pytest.mark.parametrize('px', [1.0, 4.0])
def test_every_feature_equals_its_reference(px: float) -> None:
    masks, sal, xyz = scene()
    sources, n_seg = ['M1', 'M2', 'M3', 'M2', 'M1'], [1, 3, 2, 1, 1]
    image_area = H * W * px * px
    max_depth = float(np.nanmax(xyz[..., 2]))
    got = pool_features(masks, sal, xyz, max_depth, image_area, px, FEATURE_NAMES, sources,
                        n_seg)
    assert got.shape == (len(masks), len(FEATURE_NAMES))
    for i, m in enumerate(masks):
        if not m.any():
            assert (got[i] == 0).all()
            continue
        ref = reference(m, sal, xyz, max_depth, image_area, px, sources[i], n_seg[i])
        for j, name in enumerate(FEATURE_NAMES):
            tol = 1e-3 if name == 'convexity_m' else 1e-6
            assert got[i, j] == pytest.approx(ref[name], rel=1e-5, abs=tol), (i, name)


def test_feature_order_follows_names_and_no_depth() -> None:
    masks, sal, _ = scene(1)
    names = ('source_m2', 'mean_saliency', 'hu1', 'depth_contrast_m', 'depth_norm')
    got = pool_features(masks[:3], sal, None, 5.0, H * W, 1.0, names, ['M2', 'M1', 'M2'])
    full = pool_features(masks[:3], sal, None, 5.0, H * W, 1.0, FEATURE_NAMES,
                         ['M2', 'M1', 'M2'])
    for j, name in enumerate(names):
        np.testing.assert_array_equal(got[:, j], full[:, FEATURE_NAMES.index(name)])
    assert got[:, 0].tolist() == [1.0, 0.0, 1.0]
    assert (got[:, 3] == 0).all() and (got[:, 4] == 1).all()  # without depth
    with pytest.raises(ValueError, match='unknown'):
        pool_features(masks, sal, None, 5.0, H * W, names=('nope',))
