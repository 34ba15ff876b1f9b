"""Depth geometry for saliency-based object discovery (ICRA 2015 paper, Sec. III-B/III-D).

Pure module (no rclpy):

* :func:`backproject`, :func:`normals_and_curvature`: organised point cloud, PCA normals and
  surface curvature ``lambda_min / (lambda_0 + lambda_1 + lambda_2)`` from depth + intrinsics;
* :func:`surface_patches` -- method **M2**: greedy planar surface-patch clustering in the
  spirit of Richtsfeld et al. [26]: start at the unassigned point with the lowest curvature,
  grow over neighbouring points that fit the seed's plane model (normal angle and point-plane
  distance), refit the plane once and regrow, repeat until every point is in a patch or noise
  (patches smaller than ``min_patch_px`` grid cells are noise);
* :func:`supervoxels` -- method **M3**: RGB-D early fusion, a VCCS-like (Papon et al. [22])
  clustering of colour (CIELab), 3D position and normal, implemented with ``skimage`` SLIC on
  a stacked, weighted feature image (VCCS itself works on a voxel octree; this is a 2.5D
  stand-in, see the config for the weights);
* :func:`convexity_3d` -- the 3D convexity measure of Eqs. (1)-(2) (after Potapova et al. [23]).

Both segmentations run on a coarse grid (``grid`` x downsampled depth, nearest sampling, so
no depth is averaged across discontinuities) and the labels are up-sampled by nearest
neighbour to the requested output shape; pixels without depth get label 0 (= no segment).
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import cv2
import numpy as np
from scipy.spatial import ConvexHull, QhullError

__all__ = [
    'SupervoxelConfig',
    'SurfaceClusterConfig',
    'backproject',
    'convexity_3d',
    'normals_and_curvature',
    'subsample_depth',
    'supervoxels',
    'surface_patches',
    'upsample_labels',
]

Intrinsics = tuple[float, float, float, float]


def subsample_depth(depth_m: np.ndarray, intrinsics: Intrinsics,
                    factor: int) -> tuple[np.ndarray, Intrinsics]:
    """Nearest (block-centre) subsampling of a depth image and the matching intrinsics.

    Parameters
    ----------
    depth_m : (H, W) float32
        Depth in metres, NaN (or <= 0) invalid.
    intrinsics : (fx, fy, cx, cy)
        Pinhole intrinsics of ``depth_m`` in pixels.
    factor : int
        Integer subsampling factor (>= 1).

    Returns
    -------
    depth : (ceil(H / factor'), ...) float32
        Sampled depth (invalid -> NaN).
    intrinsics : (fx, fy, cx, cy)
        Intrinsics of the sampled grid: pixel ``(u, v)`` of the grid is pixel
        ``(off + factor * u, off + factor * v)`` of the input, ``off = factor // 2``.
    """
    if factor < 1:
        raise ValueError(f'factor must be >= 1, got {factor}')
    fx, fy, cx, cy = (float(v) for v in intrinsics)
    off = factor // 2
    d = np.asarray(depth_m, dtype=np.float32)[off::factor, off::factor].copy()
    d[~(d > 0)] = np.nan
    return d, (fx / factor, fy / factor, (cx - off) / factor, (cy - off) / factor)


def backproject(depth_m: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
    """Organised point cloud ``X = (u - cx) Z / fx``, ``Y = (v - cy) Z / fy``, ``Z``.

    Returns
    -------
    (H, W, 3) float32
        Camera-frame points in metres; NaN where the depth is invalid.
    """
    fx, fy, cx, cy = (float(v) for v in intrinsics)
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
    # input (depth) size is approximately grid * factor; map output pixel centres to grid
    iy = np.minimum((np.arange(oh) + 0.5) * (gh / oh), gh - 1).astype(np.intp)
    ix = np.minimum((np.arange(ow) + 0.5) * (gw / ow), gw - 1).astype(np.intp)
    return labels[iy[:, None], ix[None, :]]


@dataclass(frozen=True)
class SurfaceClusterConfig:
    """Parameters of the M2 surface-patch clustering (not given in the paper; chosen for
    Kinect-class depth).

    Attributes
    ----------
    grid : int
        Depth subsampling factor (4: 640x480 -> 160x120).
    normal_win : int
        PCA window on the grid, cells (odd).
    max_angle_deg : float
        Max angle between a point's normal and the patch plane normal.
    dist_a_m, dist_b_per_m : float
        Max point-to-plane distance ``a + b * Z**2`` metres (depth-dependent noise).
    max_seed_curvature : float
        Points above this curvature never seed a patch (they may still join one).
    min_patch_px : int
        Patches with fewer grid cells are noise.
    max_patches : int
        Safety cap on seeding iterations.
    """

    grid: int = 4
    normal_win: int = 5
    max_angle_deg: float = 20.0
    dist_a_m: float = 0.004
    dist_b_per_m: float = 0.006
    max_seed_curvature: float = 0.05
    min_patch_px: int = 6
    max_patches: int = 400

    def __post_init__(self) -> None:
        if self.grid < 1:
            raise ValueError(f'grid must be >= 1, got {self.grid}')
        if self.normal_win < 3 or self.normal_win % 2 == 0:
            raise ValueError(f'normal_win must be odd and >= 3, got {self.normal_win}')
        if not 0 < self.max_angle_deg < 90:
            raise ValueError(f'max_angle_deg must be in (0, 90), got {self.max_angle_deg}')
        if self.dist_a_m <= 0 or self.dist_b_per_m < 0:
            raise ValueError('dist_a_m must be > 0 and dist_b_per_m >= 0')
        if self.min_patch_px < 1 or self.max_patches < 1:
            raise ValueError('min_patch_px and max_patches must be >= 1')


def _flood(ok: np.ndarray, seed: tuple[int, int]) -> np.ndarray:
    """4-connected component of ``ok`` (uint8 0/1) containing ``seed = (row, col)``."""
    img = ok.copy()
    cv2.floodFill(img, None, (int(seed[1]), int(seed[0])), 2, 0, 0,
                  4 | cv2.FLOODFILL_FIXED_RANGE)
    return img == 2


def _grow_patches(xyz: np.ndarray, normals: np.ndarray, curv: np.ndarray,
                  eligible: np.ndarray, labels: np.ndarray, cfg: SurfaceClusterConfig) -> None:
    """Greedy planar patch growing (in place on ``labels``), lowest curvature first."""
    gh, gw = labels.shape
    cos_t = np.float32(math.cos(math.radians(cfg.max_angle_deg)))
    pts = np.where(eligible[..., None], xyz, 0.0).astype(np.float32)
    nrm = np.where(eligible[..., None], normals, 0.0).astype(np.float32)
    z = pts[..., 2]
    dist_thr = (cfg.dist_a_m + cfg.dist_b_per_m * z * z).astype(np.float32)
    px, py, pz = pts[..., 0], pts[..., 1], pts[..., 2]
    nx, ny, nz = nrm[..., 0], nrm[..., 1], nrm[..., 2]
    flat_idx = np.flatnonzero(eligible)
    curv_flat = curv.ravel()
    order = flat_idx[np.argsort(curv_flat[flat_idx], kind='stable')]
    free = eligible.copy()
    free_flat = free.ravel()
    half = 12  # first try to grow inside a (2 * half + 1)^2 window around the seed
    next_id = 1
    iters = 0

    def grow(r: int, c: int, n0: np.ndarray, p0: np.ndarray,
             win: tuple[int, int, int, int]) -> np.ndarray:
        y0, y1, x0, x1 = win
        a, b, cc = (np.float32(v) for v in n0)
        off = np.float32(p0 @ n0)
        sl = (slice(y0, y1), slice(x0, x1))
        dn = np.abs(nx[sl] * a + ny[sl] * b + nz[sl] * cc)
        dp = np.abs(px[sl] * a + py[sl] * b + pz[sl] * cc - off)
        ok = free[sl] & (dn >= cos_t) & (dp <= dist_thr[sl])
        ok[r - y0, c - x0] = True
        return _flood(ok.astype(np.uint8), (r - y0, c - x0))

    for fi in order:
        if not free_flat[fi]:
            continue
        if curv_flat[fi] > cfg.max_seed_curvature or iters >= cfg.max_patches:
            break
        iters += 1
        r, c = divmod(int(fi), gw)
        n0 = nrm[r, c].astype(np.float64)
        p0 = pts[r, c].astype(np.float64)
        full = (0, gh, 0, gw)
        region = np.zeros((gh, gw), bool)
        for it in range(2):  # grow, refit the plane on the patch, regrow
            win = (max(0, r - half), min(gh, r + half + 1),
                   max(0, c - half), min(gw, c + half + 1))
            sub = grow(r, c, n0, p0, win)
            y0, y1, x0, x1 = win
            touches = ((sub[0].any() and y0 > 0) or (sub[-1].any() and y1 < gh)
                       or (sub[:, 0].any() and x0 > 0) or (sub[:, -1].any() and x1 < gw))
            if touches:
                win = full
                sub = grow(r, c, n0, p0, win)
                y0, y1, x0, x1 = win
            region[:] = False
            region[y0:y1, x0:x1] = sub
            npx = int(sub.sum())
            if it == 1 or npx < max(3, cfg.min_patch_px):
                break
            q = pts[region].astype(np.float64)
            p0 = q.mean(axis=0)
            _, evec = np.linalg.eigh(np.cov((q - p0).T))
            n_new = evec[:, 0]
            n0 = -n_new if n_new @ n0 < 0 else n_new
        free &= ~region
        if int(region.sum()) >= cfg.min_patch_px:
            labels[region] = next_id
            next_id += 1
        # else: the points are identified as noise (label 0, never reseeded)


def surface_patches(depth_m: np.ndarray, intrinsics: Intrinsics,
                    cfg: SurfaceClusterConfig | None = None,
                    out_shape: tuple[int, int] | None = None) -> np.ndarray:
    """Method M2: planar surface patches from depth (paper Sec. III-B.2).

    Parameters
    ----------
    depth_m : (H, W) float32
        Depth in metres, NaN invalid.
    intrinsics : (fx, fy, cx, cy)
        Of ``depth_m``.
    cfg : SurfaceClusterConfig, optional
    out_shape : (h, w), optional
        Shape of the returned label image (default ``depth_m.shape``).

    Returns
    -------
    (h, w) int32
        Patch labels 1..K; 0 = no depth or noise.
    """
    cfg = cfg or SurfaceClusterConfig()
    out_shape = out_shape or (int(depth_m.shape[0]), int(depth_m.shape[1]))
    d, intr = subsample_depth(depth_m, intrinsics, cfg.grid)
    xyz = backproject(d, intr)
    normals, curv = normals_and_curvature(xyz, cfg.normal_win)
    eligible = np.isfinite(curv)
    gh, gw = d.shape
    labels = np.zeros((gh, gw), np.int32)
    if eligible.any():
        _grow_patches(xyz, normals, curv, eligible, labels, cfg)
    out = upsample_labels(labels, out_shape, cfg.grid)
    return _mask_invalid(out, depth_m, out_shape)


def _mask_invalid(labels: np.ndarray, depth_m: np.ndarray,
                  out_shape: tuple[int, int]) -> np.ndarray:
    """Zero the labels where the full-resolution depth is invalid."""
    dv: np.ndarray = (np.asarray(depth_m) > 0).astype(np.uint8)
    if dv.shape != out_shape:
        dv = np.asarray(cv2.resize(dv, (out_shape[1], out_shape[0]),
                                   interpolation=cv2.INTER_NEAREST))
    return np.where(dv > 0, labels, 0).astype(np.int32)


@dataclass(frozen=True)
class SupervoxelConfig:
    """Parameters of the M3 RGB-D supervoxels (SLIC on weighted Lab + XYZ + normal features).

    Feature scaling makes a unit difference correspond to ``color_scale`` Lab units,
    ``spatial_scale_m`` metres, or ``normal_scale`` in normal components (VCCS weights its
    colour / spatial / normal terms similarly, default importances 0.2 / 0.4 / 1.0).

    Attributes
    ----------
    grid : int
        Subsampling factor of the feature image.
    n_segments : int
        Approximate number of supervoxels (skimage SLIC ``n_segments``).
    compactness : float
        SLIC image-plane compactness.
    color_scale, spatial_scale_m, normal_scale : float
        Feature normalisers (see above).
    """

    grid: int = 4
    n_segments: int = 200
    compactness: float = 0.5
    color_scale: float = 10.0
    spatial_scale_m: float = 0.03
    normal_scale: float = 0.5
    normal_win: int = 5

    def __post_init__(self) -> None:
        if self.grid < 1 or self.n_segments < 1:
            raise ValueError('grid and n_segments must be >= 1')
        if min(self.compactness, self.color_scale, self.spatial_scale_m,
               self.normal_scale) <= 0:
            raise ValueError('compactness and feature scales must be > 0')


def supervoxels(bgr: np.ndarray, depth_m: np.ndarray, intrinsics: Intrinsics,
                cfg: SupervoxelConfig | None = None,
                out_shape: tuple[int, int] | None = None) -> np.ndarray:
    """Method M3: RGB-D supervoxel-style early fusion (paper Sec. III-B.3).

    Parameters
    ----------
    bgr : (H, W, 3) uint8
    depth_m : (H, W) float32
        Metres, NaN invalid; registered to ``bgr``.
    intrinsics : (fx, fy, cx, cy)
    cfg : SupervoxelConfig, optional
    out_shape : (h, w), optional

    Returns
    -------
    (h, w) int32
        Supervoxel labels 1..K, 0 where there is no depth.
    """
    from skimage.segmentation import slic

    cfg = cfg or SupervoxelConfig()
    out_shape = out_shape or (int(depth_m.shape[0]), int(depth_m.shape[1]))
    d, intr = subsample_depth(depth_m, intrinsics, cfg.grid)
    gh, gw = d.shape
    off = cfg.grid // 2
    col = np.ascontiguousarray(bgr[off::cfg.grid, off::cfg.grid][:gh, :gw])
    lab = cv2.cvtColor(col.astype(np.float32) / 255.0, cv2.COLOR_BGR2Lab)
    xyz = backproject(d, intr)
    normals, _ = normals_and_curvature(xyz, cfg.normal_win)
    valid = np.isfinite(xyz[..., 2])
    if not valid.any():
        return np.zeros(out_shape, np.int32)
    nrm = np.where(np.isfinite(normals), normals, 0.0)
    feat = np.dstack([
        lab / cfg.color_scale,
        np.where(valid[..., None], xyz, 0.0) / cfg.spatial_scale_m,
        nrm / cfg.normal_scale,
    ]).astype(np.float64)
    labels = slic(feat, n_segments=cfg.n_segments, compactness=cfg.compactness,
                  channel_axis=-1, convert2lab=False, start_label=1, mask=valid,
                  enforce_connectivity=True)
    labels = np.asarray(labels, dtype=np.int32)
    out = upsample_labels(labels, out_shape, cfg.grid)
    return _mask_invalid(out, depth_m, out_shape)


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
