"""Depth geometry on a pinhole camera: organised point clouds, PCA normals and curvature,
coarse depth grids and the 3D convexity measure of the ICRA 2015 object-discovery paper.

The depth segmentations (M2, M3) and the R2 / R3 rankings all work on an organised cloud of a
nearest-subsampled depth grid (no depth averaged across discontinuities), so the sampling,
back-projection, normal estimation, label up-sampling and convexity ``kappa`` of Eqs. (1)-(2)
(after Potapova et al. [23]) live here once, in the camera model of
:class:`sdp_ros.algorithms.camera.Intrinsics`. Pure: numpy, OpenCV and SciPy.
"""
from __future__ import annotations

import cv2
import numpy as np
from scipy.spatial import ConvexHull, QhullError

from sdp_ros.algorithms.camera import Intrinsics

__all__ = ['backproject', 'convexity_3d', 'grid_geometry', 'mask_invalid',
           'normals_and_curvature', 'subsample_depth', 'upsample_labels']


def subsample_depth(depth_m: np.ndarray, intrinsics: Intrinsics,
                    factor: int) -> tuple[np.ndarray, Intrinsics]:
    """Nearest (block-centre) subsampling of a depth image and the matching intrinsics.

    Parameters
    ----------
    depth_m : (H, W) float32
        Depth in metres, NaN (or <= 0) invalid.
    intrinsics : Intrinsics
        Pinhole intrinsics of ``depth_m`` in pixels.
    factor : int
        Integer subsampling factor (>= 1).

    Returns
    -------
    depth : (ceil(H / factor'), ...) float32
        Sampled depth (invalid -> NaN).
    intrinsics : Intrinsics
        Intrinsics of the sampled grid (its size): pixel ``(u, v)`` of the grid is pixel
        ``(off + factor * u, off + factor * v)`` of the input, ``off = factor // 2``.
    """
    if factor < 1:
        raise ValueError(f'factor must be >= 1, got {factor}')
    fx, fy, cx, cy = (float(v) for v in intrinsics.fxfycxcy)
    off = factor // 2
    d = np.asarray(depth_m, dtype=np.float32)[off::factor, off::factor].copy()
    d[~(d > 0)] = np.nan
    return d, Intrinsics(fx / factor, fy / factor, (cx - off) / factor, (cy - off) / factor,
                         int(d.shape[1]), int(d.shape[0]), intrinsics.frame_id)


def backproject(depth_m: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
    """Organised point cloud ``X = (u - cx) Z / fx``, ``Y = (v - cy) Z / fy``, ``Z``.

    Returns
    -------
    (H, W, 3) float32
        Camera-frame points in metres; NaN where the depth is invalid.
    """
    fx, fy, cx, cy = (float(v) for v in intrinsics.fxfycxcy)
    h, w = depth_m.shape
    z = np.asarray(depth_m, dtype=np.float32).copy()
    z[~(z > 0)] = np.nan
    u = (np.arange(w, dtype=np.float32) - np.float32(cx)) / np.float32(fx)
    v = (np.arange(h, dtype=np.float32) - np.float32(cy)) / np.float32(fy)
    xyz = np.empty((h, w, 3), np.float32)
    xyz[..., 0] = z * u[None, :]
    xyz[..., 1] = z * v[:, None]
    xyz[..., 2] = z
    return xyz


def normals_and_curvature(xyz: np.ndarray, win: int = 5, min_valid_frac: float = 0.5,
                          max_jump_rel: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """Normals and a curvature (surface-variation) proxy from an organised cloud (vectorised).

    Per-pixel normals are the cross product of the central differences along the image
    axes (PCL's "average 3D gradient" idea); they are averaged over a ``win x win``
    window. The curvature proxy is ``1 - |mean of unit normals|`` in the window: 0 on a
    plane, growing with the spread of normal directions (edges, curved surfaces, noise).

    Parameters
    ----------
    xyz : (H, W, 3) float32
        Organised cloud (NaN invalid).
    win : int
        Odd window size in pixels.
    min_valid_frac : float
        Minimum share of pixels with a defined raw normal in the window; else NaN.
    max_jump_rel : float
        A raw normal is undefined where a central difference jumps by more than
        ``max_jump_rel * Z`` in depth (depth discontinuity), so edges do not bend the
        normals of the surfaces next to them.

    Returns
    -------
    normals : (H, W, 3) float32
        Unit normals oriented towards the camera (``n . p < 0``); NaN where undefined.
    curvature : (H, W) float32
        Curvature proxy in [0, 1]; NaN where undefined.
    """
    h, w = xyz.shape[:2]
    normals = np.full((h, w, 3), np.nan, np.float32)
    curv = np.full((h, w), np.nan, np.float32)
    if h < 3 or w < 3:
        return normals, curv
    du = np.full((h, w, 3), np.nan, np.float32)
    dv = np.full((h, w, 3), np.nan, np.float32)
    du[:, 1:-1] = xyz[:, 2:] - xyz[:, :-2]
    dv[1:-1, :] = xyz[2:, :] - xyz[:-2, :]
    n = np.cross(du, dv).astype(np.float32)
    norm = np.sqrt((n * n).sum(axis=2))
    good = np.isfinite(norm) & (norm > 0)
    zc = xyz[..., 2]
    with np.errstate(invalid='ignore'):
        jump = np.maximum(np.abs(du[..., 2]), np.abs(dv[..., 2])) > max_jump_rel * zc
    good &= ~jump
    n = np.where(good[..., None], n / np.where(good, norm, 1.0)[..., None], 0.0)
    # orient towards the camera
    flip = (n * np.where(np.isfinite(xyz), xyz, 0.0)).sum(axis=2) > 0
    n[flip] *= -1.0
    n = n.astype(np.float32)
    k = (win, win)
    sn = cv2.boxFilter(n, -1, k, normalize=False, borderType=cv2.BORDER_CONSTANT)
    cnt = cv2.boxFilter(good.astype(np.float32), -1, k, normalize=False,
                        borderType=cv2.BORDER_CONSTANT)
    ok = good & (cnt >= max(1.0, min_valid_frac * win * win))
    mag = np.sqrt((sn * sn).sum(axis=2))
    ok &= mag > 0
    safe = np.where(ok, mag, 1.0)
    normals[ok] = (sn / safe[..., None])[ok]
    curv[ok] = np.clip(1.0 - mag / np.maximum(cnt, 1.0), 0.0, 1.0)[ok]
    return normals, curv


def upsample_labels(labels: np.ndarray, out_shape: tuple[int, int], factor: int) -> np.ndarray:
    """Nearest-neighbour up-sampling of grid labels made by :func:`subsample_depth`.

    Output pixel ``(x, y)`` of an image of ``out_shape`` that has ``scale = out_w /
    (grid_w * factor)`` relative to the depth input takes the label of the grid cell that
    contains it.
    """
    gh, gw = labels.shape
    oh, ow = out_shape
    if gh == 0 or gw == 0 or oh == 0 or ow == 0:  # nothing to sample (frames under a cell)
        return np.zeros((oh, ow), np.int32)
    # input (depth) size is approximately grid * factor; map output pixel centres to grid
    iy = np.minimum((np.arange(oh) + 0.5) * (gh / oh), gh - 1).astype(np.intp)
    ix = np.minimum((np.arange(ow) + 0.5) * (gw / ow), gw - 1).astype(np.intp)
    return labels[iy[:, None], ix[None, :]]


def mask_invalid(labels: np.ndarray, depth_m: np.ndarray,
                  out_shape: tuple[int, int]) -> np.ndarray:
    """Zero the labels where the full-resolution depth is invalid."""
    dv: np.ndarray = (np.asarray(depth_m) > 0).astype(np.uint8)
    if dv.shape != out_shape:
        dv = np.asarray(cv2.resize(dv, (out_shape[1], out_shape[0]),
                                   interpolation=cv2.INTER_NEAREST))
    return np.where(dv > 0, labels, 0).astype(np.int32)


def convexity_3d(points: np.ndarray, max_points: int = 128) -> float:
    """3D convexity ``kappa`` of Eqs. (1)-(2) (after Potapova et al. [23]).

    ``kappa = (1/n) sum_i min_{j visible} d(p_i, v_j)``: mean over the object points of the
    shortest distance to the faces of the 3D convex hull that are visible from the camera
    (origin). A face is visible when its outward normal points towards the camera
    (``n . (0 - c_face) > 0``). ``d`` is the distance to the face's plane (points are inside
    the hull, so this is >= 0; it lower-bounds the distance to the face triangle).
    **Lower = more convex**; a convex surface seen from the camera gives ~0.

    Parameters
    ----------
    points : (N, 3) float
        Camera-frame object points, metres (non-finite rows ignored).
    max_points : int
        Deterministic even subsampling to at most this many points (speed).

    Returns
    -------
    float
        ``kappa`` in metres; NaN if fewer than 4 points or a degenerate set.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    p = p[np.isfinite(p).all(axis=1)]
    if p.shape[0] > max_points:
        idx = np.linspace(0, p.shape[0] - 1, max_points).astype(np.intp)
        p = p[idx]
    if p.shape[0] < 4:
        return float('nan')
    try:
        hull = ConvexHull(p, qhull_options='QJ')
    except (QhullError, ValueError):
        return float('nan')
    eq = hull.equations  # (m, 4): n . x + d = 0, outward unit n
    centres = p[hull.simplices].mean(axis=1)
    vis = np.einsum('ij,ij->i', eq[:, :3], centres) < 0
    if not vis.any():
        return float('nan')
    dist = -(p @ eq[vis, :3].T + eq[vis, 3][None, :])
    dmin = np.maximum(dist.min(axis=1), 0.0)
    return float(dmin.mean())


def grid_geometry(depth_m: np.ndarray, intrinsics: Intrinsics, grid: int,
                  normal_win: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Organised cloud, normals and curvature of the ``grid`` x subsampled depth
    (:func:`subsample_depth`, :func:`backproject`, :func:`normals_and_curvature`)."""
    d, intr = subsample_depth(depth_m, intrinsics, grid)
    xyz = backproject(d, intr)
    normals, curv = normals_and_curvature(xyz, normal_win)
    return xyz, normals, curv
