"""R3 candidate features of the ICRA 2015 object-discovery paper (Sec. III-D) and the extras the
shipped model uses instead of the paper's scene-dependent depth feature, computed in one
vectorised pass over all the candidate masks of a frame (one stack of moments, sparse sums,
integral images for the rings), because R3 scores every candidate of every frame; the
features are listed in :func:`pool_features`. Pure: numpy only.
"""
from __future__ import annotations

from collections.abc import Sequence
import math

import numpy as np

from sdp_ros.algorithms.depth_geometry import convexity_3d

__all__ = ['DEFAULT_FEATURE_NAMES', 'EXTRA_FEATURE_NAMES', 'FEATURE_NAMES',
           'NO_DEPTH_CONVEXITY_M', 'PAPER_FEATURE_NAMES', 'candidate_features', 'hu_moments',
           'pool_features']


NO_DEPTH_CONVEXITY_M = 0.05


PAPER_FEATURE_NAMES: tuple[str, ...] = (
    'hu1', 'hu2', 'hu3', 'hu4', 'hu5', 'hu6', 'hu7', 'convexity_m', 'area_norm',
    'mean_saliency', 'perimeter_norm', 'depth_norm',
)


EXTRA_FEATURE_NAMES: tuple[str, ...] = (
    'fill_ratio', 'depth_valid_frac', 'depth_contrast_m', 'saliency_contrast', 'extent_3d_m',
    'depth_std_m', 'n_segments', 'source_m1', 'source_m2', 'source_m3',
)


#: Every feature :func:`candidate_features` computes.
FEATURE_NAMES: tuple[str, ...] = PAPER_FEATURE_NAMES + EXTRA_FEATURE_NAMES


#: Features of the shipped model: the paper's 1-7 and 9-11 and the extras (not ``depth_norm``,
#: see above, and not ``convexity_m``: one convex hull per candidate costs ~0.4 ms, 60-80 ms
#: per cluttered frame, and leaving it out did not lower the cross-validated recall).
DEFAULT_FEATURE_NAMES: tuple[str, ...] = (PAPER_FEATURE_NAMES[:7] + PAPER_FEATURE_NAMES[8:11]
                                          + EXTRA_FEATURE_NAMES)


_INDEX = {n: i for i, n in enumerate(FEATURE_NAMES)}


_HU = set(PAPER_FEATURE_NAMES[:7])


_RING = {'depth_contrast_m', 'saliency_contrast'}


_DEPTH = {'convexity_m', 'depth_norm', 'depth_valid_frac', 'depth_contrast_m', 'extent_3d_m',
          'depth_std_m'}


def _box_sums(integral: np.ndarray, y0: np.ndarray, y1: np.ndarray, x0: np.ndarray,
              x1: np.ndarray) -> np.ndarray:
    """Sums over the half-open boxes ``[y0, y1) x [x0, x1)`` of an ``(h+1, w+1, k)``
    integral image: ``(n, k)``."""
    return (integral[y1, x1] - integral[y0, x1] - integral[y1, x0] + integral[y0, x0])


def hu_moments(m: np.ndarray) -> np.ndarray:
    """Hu's 7 invariants [12] from the raw moments of binary masks (``cv2.HuMoments`` of
    ``cv2.moments(mask, binaryImage=True)``, vectorised).

    Parameters
    ----------
    m : (n, 10) float64
        Raw moments ``m00, m10, m01, m20, m11, m02, m30, m21, m12, m03`` (``x`` = column,
        ``y`` = row, pixel units); rows with ``m00 = 0`` give zeros.

    Returns
    -------
    (n, 7) float64
    """
    m00, m10, m01, m20, m11, m02, m30, m21, m12, m03 = (m[:, k] for k in range(10))
    ok = m00 > 0
    a = np.where(ok, m00, 1.0)
    xb, yb = m10 / a, m01 / a
    mu20 = m20 - xb * m10
    mu11 = m11 - xb * m01
    mu02 = m02 - yb * m01
    mu30 = m30 - 3 * xb * m20 + 2 * xb * xb * m10
    mu21 = m21 - 2 * xb * m11 - yb * m20 + 2 * xb * xb * m01
    mu12 = m12 - 2 * yb * m11 - xb * m02 + 2 * yb * yb * m10
    mu03 = m03 - 3 * yb * m02 + 2 * yb * yb * m01
    s2, s3 = a ** 2, a ** 2.5
    n20, n11, n02 = mu20 / s2, mu11 / s2, mu02 / s2
    n30, n21, n12, n03 = mu30 / s3, mu21 / s3, mu12 / s3, mu03 / s3
    t0, t1 = n30 + n12, n21 + n03
    q0, q1 = n30 - 3 * n12, 3 * n21 - n03
    hu = np.stack([
        n20 + n02,
        (n20 - n02) ** 2 + 4 * n11 ** 2,
        q0 ** 2 + q1 ** 2,
        t0 ** 2 + t1 ** 2,
        q0 * t0 * (t0 ** 2 - 3 * t1 ** 2) + q1 * t1 * (3 * t0 ** 2 - t1 ** 2),
        (n20 - n02) * (t0 ** 2 - t1 ** 2) + 4 * n11 * t0 * t1,
        q1 * t0 * (t0 ** 2 - 3 * t1 ** 2) - q0 * t1 * (3 * t0 ** 2 - t1 ** 2),
    ], axis=1)
    hu[~ok] = 0.0
    return hu


def pool_features(masks: Sequence[np.ndarray], saliency: np.ndarray, xyz: np.ndarray | None,
                  max_depth_m: float, image_area_px: float, px_scale: float = 1.0,
                  names: Sequence[str] = PAPER_FEATURE_NAMES,
                  sources: Sequence[str] | None = None,
                  n_segments: Sequence[int] | None = None) -> np.ndarray:
    """R3 features of many candidates of one frame, vectorised over the candidates.

    **Paper features** per candidate mask (paper's numbering,
    :data:`PAPER_FEATURE_NAMES`):

    1-7. Hu's image moments [12] (``cv2.HuMoments``), log-compressed as
         ``-sign(h) * log10(|h|)`` (monotone; raw Hu moments span ~30 decades);
    8.   3D convexity ``kappa`` (Eqs. 1-2, metres;
         :func:`sdp_ros.algorithms.depth_geometry.convexity_3d`), ``NO_DEPTH_CONVEXITY_M`` if the
         candidate has < 4 depth points;
    9.   area / image area;
    10.  mean saliency;
    11.  perimeter (pixels) / image area (as the paper says);
    12.  ``depth_norm``: mean depth of the candidate / maximum valid depth of the frame (1.0
         without depth).

    **Extra features** (:data:`EXTRA_FEATURE_NAMES`; not in the paper). Feature 12 is a poor cue
    on real data: its normaliser, the frame's largest valid depth, is wherever the sensor or the
    dataset stopped (in mOSD the far edge of the table, since floor and walls were cropped away),
    so the same object gets a different value in every scene. The default model
    (:data:`DEFAULT_FEATURE_NAMES`) replaces it by features that do not depend on what lies
    outside the candidate's neighbourhood:

    * ``fill_ratio``: mask area / bounding-box area (objects are compact);
    * ``depth_valid_frac``: share of the mask with a depth value;
    * ``depth_contrast_m``: mean depth of the ring around the candidate (its bounding box grown
      by a quarter of ``sqrt(area)`` on each side, minus the mask; valid pixels only) minus its
      own mean depth, metres (> 0: it stands out in front of its surroundings; 0 without depth);
    * ``saliency_contrast``: mean saliency inside minus in that ring;
    * ``extent_3d_m``: ``sqrt(12 (var X + var Y + var Z))`` of its 3D points, metres (the
      diagonal of a uniformly filled box of that spread: the physical size; tabletop objects
      are 5-40 cm, table and wall far larger);
    * ``depth_std_m``: standard deviation of its depth, metres;
    * ``n_segments``: segments glued into the candidate;
    * ``source_m1``, ``source_m2``, ``source_m3``: one-hot segmentation that produced it (the
      SVM learns how far each source's candidates can be trusted; one model ranks all sources,
      so the scores of the late fusion M4 are comparable).

    Sums over each mask (area, saliency, depth moments, image moments) are one sparse product
    of the masks (candidates x pixels) with the per-pixel values. The perimeter is the
    4-connected crack length (pixel edges between the mask and its outside: ``4 area - 2
    (horizontal + vertical inner neighbour pairs)``; for a digital disc it is ~1.2x the
    contour length ``cv2.arcLength``, the definition of the version-1 model). The ring
    around a candidate (for the contrasts) is its bounding box grown by a quarter of
    ``sqrt(area)`` on each side, minus the mask, summed with integral images. Only the
    convexity needs a loop (one convex hull per candidate) and is computed only when asked
    for.

    Parameters
    ----------
    masks : sequence of (h, w) bool
        Candidate masks (possibly at a reduced working resolution).
    saliency : (h, w) float32
        Saliency map at the same resolution.
    xyz : (h, w, 3) float32 or None
        Organised cloud at the same resolution (NaN invalid), metres.
    max_depth_m : float
        Largest valid depth of the frame (normaliser of ``depth_norm`` only).
    image_area_px : float
        Full-resolution image area in pixels (normaliser of features 9 and 11).
    px_scale : float
        Full-resolution pixels per working pixel; areas scale with its square, perimeters
        linearly.
    names : sequence of str
        Features, in this order (each one of :data:`FEATURE_NAMES`; default the paper's 12).
    sources : sequence of str, optional
        Segmentation of each candidate ('M1', 'M2', 'M3') for ``source_*``.
    n_segments : sequence of int, optional
        Segments glued into each candidate (default 1).

    Returns
    -------
    (n, len(names)) float64
        Rows of empty masks are all zeros.
    """
    unknown = [n for n in names if n not in _INDEX]
    if unknown:
        raise ValueError(f'unknown R3 features {unknown}; known: {FEATURE_NAMES}')
    n = len(masks)
    out = np.zeros((n, len(names)), np.float64)
    if n == 0 or not names:
        return out
    from scipy import sparse

    want = set(names)
    h, w = saliency.shape
    stack = np.stack([np.asarray(m, dtype=bool) for m in masks])
    flat = stack.reshape(n, h * w)
    idx_list = [np.flatnonzero(r) for r in flat]
    counts = np.array([a.size for a in idx_list], np.int64)
    nz = counts > 0
    if not nz.any():
        return out
    # per-pixel values; one sparse product (masks x pixels) @ (pixels x values) sums them all
    yy, xx = np.mgrid[0:h, 0:w]
    xf, yf = xx.ravel().astype(np.float64), yy.ravel().astype(np.float64)
    if xyz is not None:
        pts = xyz.reshape(-1, 3).astype(np.float64)
        valid = np.isfinite(pts[:, 2])
        zref = float(np.median(pts[valid, 2])) if valid.any() else 0.0
        pts[~valid] = 0.0
        pts[valid, 2] -= zref  # centred on the frame's median: no cancellation in var z
    else:
        valid = np.zeros(h * w, bool)
        zref = 0.0
        pts = np.zeros((h * w, 3))
    v = valid.astype(np.float64)
    sal = np.asarray(saliency, np.float64).ravel()
    cols = [np.ones(h * w), sal, v, pts[:, 0], pts[:, 1], pts[:, 2], pts[:, 0] ** 2,
            pts[:, 1] ** 2, pts[:, 2] ** 2]
    if want & _HU:
        cols += [xf, yf, xf * xf, xf * yf, yf * yf, xf ** 3, xf * xf * yf, xf * yf * yf,
                 yf ** 3]
    indptr = np.concatenate([[0], np.cumsum(counts)])
    smat = sparse.csr_matrix((np.ones(int(indptr[-1])), np.concatenate(idx_list), indptr),
                             shape=(n, h * w))
    sums = np.asarray(smat @ np.column_stack(cols))
    area = sums[:, 0]
    safe = np.where(nz, area, 1.0)
    f: dict[str, np.ndarray] = {}
    f['area_norm'] = area * px_scale * px_scale / image_area_px
    f['mean_saliency'] = sums[:, 1] / safe
    nv = sums[:, 2]
    has_d = nv > 0
    nv_safe = np.where(has_d, nv, 1.0)
    mean = sums[:, 3:6] / nv_safe[:, None]
    var = np.maximum(sums[:, 6:9] / nv_safe[:, None] - mean * mean, 0.0)
    mean_z = mean[:, 2] + zref
    f['depth_valid_frac'] = nv / safe
    f['depth_std_m'] = np.where(has_d, np.sqrt(var[:, 2]), 0.0)
    f['extent_3d_m'] = np.where(has_d, np.sqrt(12.0 * var.sum(axis=1)), 0.0)
    f['depth_norm'] = np.where(has_d & (max_depth_m > 0), mean_z / max(max_depth_m, 1e-12),
                               1.0)
    rows_any: np.ndarray = np.asarray(stack.any(axis=2))
    cols_any: np.ndarray = np.asarray(stack.any(axis=1))
    y0 = np.argmax(rows_any, axis=1)
    y1 = h - np.argmax(rows_any[:, ::-1], axis=1)
    x0 = np.argmax(cols_any, axis=1)
    x1 = w - np.argmax(cols_any[:, ::-1], axis=1)
    f['fill_ratio'] = area / np.maximum((y1 - y0) * (x1 - x0), 1)
    f['n_segments'] = (np.ones(n) if n_segments is None
                       else np.asarray(n_segments, np.float64))
    src = list(sources) if sources is not None else [''] * n
    for s_ in ('M1', 'M2', 'M3'):
        f[f'source_{s_.lower()}'] = np.array([1.0 if x == s_ else 0.0 for x in src])
    if want & _RING:
        pad = np.maximum(2, np.rint(0.25 * np.sqrt(area))).astype(np.intp)
        ry0, ry1 = np.maximum(0, y0 - pad), np.minimum(h, y1 + pad)
        rx0, rx1 = np.maximum(0, x0 - pad), np.minimum(w, x1 + pad)
        zv = np.where(valid, pts[:, 2] + zref, 0.0)
        planes = np.dstack([np.ones((h, w)), v.reshape(h, w), zv.reshape(h, w),
                            sal.reshape(h, w)])
        integral = np.zeros((h + 1, w + 1, 4))
        integral[1:, 1:] = planes.cumsum(axis=0).cumsum(axis=1)
        ring = _box_sums(integral, ry0, ry1, rx0, rx1) - np.column_stack(
            [area, nv, mean_z * nv, sums[:, 1]])
        f['saliency_contrast'] = np.where(
            nz, f['mean_saliency'] - ring[:, 3] / np.maximum(ring[:, 0], 1.0), 0.0)
        ok = has_d & (ring[:, 1] > 0.5)
        f['depth_contrast_m'] = np.where(
            ok, ring[:, 2] / np.maximum(ring[:, 1], 1.0) - mean_z, 0.0)
    if 'perimeter_norm' in want:
        pairs = ((stack[:, 1:, :] & stack[:, :-1, :]).sum(axis=(1, 2))
                 + (stack[:, :, 1:] & stack[:, :, :-1]).sum(axis=(1, 2)))
        f['perimeter_norm'] = (4.0 * area - 2.0 * pairs) * px_scale / image_area_px
    if want & _HU:
        raw = np.column_stack([area, sums[:, 9:18]])
        hu = hu_moments(raw)
        logs = -np.sign(hu) * np.log10(np.maximum(np.abs(hu), 1e-30))
        for j in range(7):
            f[f'hu{j + 1}'] = logs[:, j]
    if 'convexity_m' in want:
        kappa = np.full(n, NO_DEPTH_CONVEXITY_M)
        if xyz is not None:
            cloud = xyz.reshape(-1, 3)
            for i in np.flatnonzero(nz):
                # a regular subsample of ~500 points suffices (<= 128 are used)
                st = max(1, int(math.sqrt(area[i] / 512.0)))
                p3 = cloud[idx_list[i][::st]]
                p3 = p3[np.isfinite(p3[:, 2])]
                if p3.shape[0] >= 4:
                    k = convexity_3d(p3)
                    if math.isfinite(k):
                        kappa[i] = k
        f['convexity_m'] = kappa
    for j, name in enumerate(names):
        out[:, j] = f[name]
    out[~nz] = 0.0
    return out


def candidate_features(mask: np.ndarray, saliency: np.ndarray, xyz: np.ndarray | None,
                       max_depth_m: float, image_area_px: float,
                       px_scale: float = 1.0, names: Sequence[str] = PAPER_FEATURE_NAMES,
                       source: str = '', n_segments: int = 1) -> np.ndarray:
    """R3 features of one candidate (:func:`pool_features` for a single mask).

    Parameters
    ----------
    mask : (h, w) bool
        Candidate mask (possibly at a reduced working resolution).
    saliency : (h, w) float32
        Saliency map at the same resolution.
    xyz : (h, w, 3) float32 or None
        Organised cloud at the same resolution (NaN invalid), metres.
    max_depth_m : float
        Largest valid depth of the frame (normaliser of ``depth_norm`` only).
    image_area_px : float
        Full-resolution image area in pixels (normaliser of features 9 and 11).
    px_scale : float
        Full-resolution pixels per working pixel (1 / work_scale).
    names : sequence of str
        Features to compute, in this order; default the paper's 12.
    source : str
        Segmentation that produced the candidate ('M1', 'M2', 'M3').
    n_segments : int
        Segments glued into the candidate.

    Returns
    -------
    (len(names),) float64
    """
    return pool_features([mask], saliency, xyz, max_depth_m, image_area_px, px_scale, names,
                         [source], [n_segments])[0]
