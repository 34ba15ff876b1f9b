"""Method M2 of the ICRA 2015 object-discovery paper (Sec. III-B.2): planar surface patches of
the depth and their convex groups (object hypotheses).

:func:`surface_segmentation` clusters the points of a coarse depth grid greedily into planar
patches in the spirit of Richtsfeld et al. [26] (seed at the lowest curvature, grow over the
points that fit the seed's plane by normal angle and point-plane distance, refit once, regrow;
small patches are noise), lets noise points join the neighbouring patch they continue smoothly
(:func:`fill_gaps`, not in the paper: the planar model covers a cup, can or bowl only in narrow
strips) and merges adjacent patches across convex connections while concave ones (an object
standing on the table) separate (:func:`convex_groups`, after the local-convexity criterion of
LCCP, Stein et al. CVPR 2014; with a colour term for M3, :mod:`sdp_ros.algorithms.supervoxels`).
``fill_gaps=False`` and ``convex_groups=False`` give the paper's patches. Labels are up-sampled
by nearest neighbour to the requested shape; pixels without depth get label 0 (no segment).
Pure: numpy and OpenCV.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
import math

import cv2
import numpy as np

from sdp_ros.algorithms.camera import Intrinsics
from sdp_ros.algorithms.depth_geometry import grid_geometry, mask_invalid, upsample_labels
from sdp_ros.algorithms.params import param

__all__ = [
    'SurfaceClusterConfig',
    'SurfaceSegmentation',
    'convex_groups',
    'fill_gaps',
    'surface_patches',
    'surface_segmentation',
]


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
    fill_gaps : bool
        Let noise points join a surface-continuous neighbouring patch (:func:`fill_gaps`;
        default True; False = the paper's patches, curved surfaces partly unlabelled).
    fill_iters : int
        Grid cells a patch may grow into the noise by :func:`fill_gaps`.
    jump_a_m, jump_b_per_m : float
        Surface continuity tolerance ``a + b * Z**2`` metres between neighbouring cells,
        measured along the surface normal (a step larger than this is an occlusion edge);
        used by :func:`fill_gaps` and :func:`convex_groups`.
    convex_groups : bool
        Also build the convex groups of the patches (object hypotheses, :func:`convex_groups`;
        M2 then glues both the patches and the groups with the salient regions, and every
        group is a candidate of its own).
    concavity_tol_deg : float
        Connections between patches whose normals differ by less than this are treated as
        convex even if slightly concave (sensor noise; LCCP's concavity tolerance).
    min_boundary_px : int
        Adjacent cell pairs (4-neighbours at distance 1 and 2) a connection needs.
    """

    grid: int = 4
    normal_win: int = 5
    max_angle_deg: float = param(20.0, 'M2 (Sec. III-B.2): max angle between a point normal '
                                 'and its patch plane normal, degrees, (0, 90)',
                                 min=0.0, max=90.0)
    dist_a_m: float = param(0.004, 'M2 max point-to-plane distance a + b Z^2 (depth-'
                            'dependent noise): constant a, metres, > 0', min=0.0, max=1.0)
    dist_b_per_m: float = param(0.006, 'M2 point-to-plane distance a + b Z^2: quadratic '
                                'coefficient b, 1/metres, >= 0', min=0.0, max=1.0)
    max_seed_curvature: float = 0.05
    min_patch_px: int = 6
    max_patches: int = 400
    fill_gaps: bool = True
    fill_iters: int = 4
    jump_a_m: float = 0.01
    jump_b_per_m: float = 0.01
    convex_groups: bool = True
    concavity_tol_deg: float = 10.0
    min_boundary_px: int = 3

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
        if self.fill_iters < 0 or self.min_boundary_px < 1:
            raise ValueError('fill_iters must be >= 0 and min_boundary_px >= 1')
        if self.jump_a_m <= 0 or self.jump_b_per_m < 0:
            raise ValueError('jump_a_m must be > 0 and jump_b_per_m >= 0')
        if not 0 <= self.concavity_tol_deg < 90:
            raise ValueError(f'concavity_tol_deg must be in [0, 90), got '
                             f'{self.concavity_tol_deg}')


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


def _patch_normals(labels: np.ndarray, normals: np.ndarray, n_labels: int) -> np.ndarray:
    """Mean unit normal per label, ``(n_labels, 3)`` (row 0 and empty labels: zeros)."""
    lab = labels.ravel()
    nrm = np.where(np.isfinite(normals), normals, 0.0).reshape(-1, 3).astype(np.float64)
    pn = np.stack([np.bincount(lab, nrm[:, k], n_labels) for k in range(3)], axis=1)
    mag = np.linalg.norm(pn, axis=1, keepdims=True)
    return np.where(mag > 0, pn / np.maximum(mag, 1e-12), 0.0)


def _neighbour_pairs(shape: tuple[int, int],
                     shifts: tuple[int, ...]) -> list[tuple[tuple[slice, slice],
                                                         tuple[slice, slice]]]:
    """Slices ``(a, b)`` selecting every pair of cells ``shift`` apart along rows and
    columns (``b`` is below / right of ``a``)."""
    h, w = shape
    out = []
    for sh in shifts:
        if h > sh:
            out.append(((slice(0, h - sh), slice(None)), (slice(sh, None), slice(None))))
        if w > sh:
            out.append(((slice(None), slice(0, w - sh)), (slice(None), slice(sh, None))))
    return out


def fill_gaps(labels: np.ndarray, xyz: np.ndarray, normals: np.ndarray, iters: int = 4,
              jump_a_m: float = 0.01, jump_b_per_m: float = 0.01) -> np.ndarray:
    """Unlabelled valid cells join a surface-continuous labelled 4-neighbour.

    In each of ``iters`` rounds, a cell with label 0 and a valid point takes the label of a
    4-neighbour when the step between them along that patch's mean normal is below
    ``jump_a_m + jump_b_per_m * Z**2`` (so occlusion edges are not crossed). This covers the
    curved parts of cups, cans and bowls that the planar model of [26] leaves as noise.

    Parameters
    ----------
    labels : (h, w) int
        Patch labels on the grid, 0 = none.
    xyz : (h, w, 3) float32
        Grid cloud (NaN invalid), metres.
    normals : (h, w, 3) float32
        Cell normals (NaN undefined), used for the patches' mean normals.
    iters : int
        Rounds (cells a patch can grow by).
    jump_a_m, jump_b_per_m : float
        Continuity tolerance, metres and 1/metres.

    Returns
    -------
    (h, w) int32
        Labels with the gaps filled (a copy).
    """
    lab = np.asarray(labels, dtype=np.int32).copy()
    h, w = lab.shape
    if h == 0 or w == 0 or iters <= 0 or lab.max() <= 0:
        return lab
    pn = _patch_normals(lab, normals, int(lab.max()) + 1)
    pts = xyz.reshape(-1, 3)
    z = pts[:, 2]
    valid = np.isfinite(z)
    tol = jump_a_m + jump_b_per_m * np.where(valid, z, 0.0) ** 2
    flat = lab.ravel()
    free = np.flatnonzero(valid & (flat == 0))
    for _ in range(iters):
        if free.size == 0:
            break
        r, c = np.divmod(free, w)
        take = np.zeros(free.size, np.int32)
        for ok, off in ((c > 0, -1), (c < w - 1, 1), (r > 0, -w), (r < h - 1, w)):
            nb = np.where(ok, free + off, free)
            src = flat[nb]
            cand = ok & (take == 0) & (src > 0)
            if not cand.any():
                continue
            ci = np.flatnonzero(cand)
            step = np.abs(((pts[free[ci]] - pts[nb[ci]]) * pn[src[ci]]).sum(axis=1))
            good = step < tol[free[ci]]
            take[ci[good]] = src[ci[good]]
        got = take > 0
        if not got.any():
            break
        flat[free[got]] = take[got]
        free = free[~got]
    return lab


def convex_groups(labels: np.ndarray, xyz: np.ndarray, normals: np.ndarray,
                  concavity_tol_deg: float = 10.0, min_boundary_px: int = 3,
                  jump_a_m: float = 0.01, jump_b_per_m: float = 0.01,
                  colour: np.ndarray | None = None,
                  max_colour_dist: float = float('inf')) -> np.ndarray:
    """Merge adjacent segments connected convexly: object hypotheses (local convexity).

    Two segments A, B are *adjacent* where cells of A and B are 1 or 2 cells apart along a
    row or column and their step along the mean normal is within the continuity tolerance
    (no occlusion edge). Over all such cell pairs ``(a, b)`` the connection's convexity is the
    mean of ``(n_A - n_B) . (p_a - p_b) / |p_a - p_b|`` (mean unit normals ``n``, oriented
    towards the camera): positive for a convex edge (two faces of a box, the strips of a
    cylinder), negative for a concave one (an object standing on the table, a box on a box).
    A connection with at least ``min_boundary_px`` pairs is merged when it is convex or its
    normals differ by less than ``concavity_tol_deg`` (LCCP's tolerance for noisy, nearly flat
    connections), and, with ``colour``, when the segments' mean colours are closer than
    ``max_colour_dist``. Groups are the connected components of the merged connections.

    Parameters
    ----------
    labels : (h, w) int
        Segment labels on the grid, 0 = none (never merged).
    xyz : (h, w, 3) float32
        Grid cloud, metres (NaN invalid).
    normals : (h, w, 3) float32
        Cell normals towards the camera (NaN undefined).
    concavity_tol_deg : float
    min_boundary_px : int
    jump_a_m, jump_b_per_m : float
        Continuity tolerance ``a + b Z^2`` along the normal, metres.
    colour : (h, w, 3) float, optional
        Per-cell colour (e.g. CIELab) for the colour condition (M3).
    max_colour_dist : float
        Largest Euclidean distance of the segments' mean colours for a merge.

    Returns
    -------
    (h, w) int32
        Group labels 1..G (0 where ``labels`` is 0).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    lab = np.asarray(labels, dtype=np.int32)
    h, w = lab.shape
    nl = int(lab.max()) + 1 if lab.size else 1
    if nl <= 2:
        return (lab > 0).astype(np.int32) if nl == 2 else np.zeros((h, w), np.int32)
    pn = _patch_normals(lab, normals, nl)
    z = xyz[..., 2]
    tol = jump_a_m + jump_b_per_m * np.where(np.isfinite(z), z, 0.0) ** 2
    keys: list[np.ndarray] = []
    vals: list[np.ndarray] = []
    for a, b in _neighbour_pairs((h, w), (1, 2)):
        la, lb = lab[a], lab[b]
        ok = (la != lb) & (la > 0) & (lb > 0)
        if not ok.any():
            continue
        A, B = la[ok], lb[ok]
        d = (xyz[a][ok] - xyz[b][ok]).astype(np.float64)
        nm = pn[A] + pn[B]
        nm /= np.maximum(np.linalg.norm(nm, axis=1, keepdims=True), 1e-12)
        cont = np.abs((d * nm).sum(axis=1)) < np.minimum(tol[a][ok], tol[b][ok])
        dn = np.linalg.norm(d, axis=1)
        good = cont & (dn > 0)
        if not good.any():
            continue
        A, B, d, dn = A[good], B[good], d[good], dn[good]
        conv = ((pn[A] - pn[B]) * d).sum(axis=1) / dn
        lo, hi = np.minimum(A, B), np.maximum(A, B)
        keys.append(lo.astype(np.int64) * nl + hi)
        vals.append(conv)
    if not keys:
        _, out = np.unique(lab, return_inverse=True)
        return out.reshape(h, w).astype(np.int32)
    key = np.concatenate(keys)
    uk, inv = np.unique(key, return_inverse=True)
    cnt = np.bincount(inv)
    mean_conv = np.bincount(inv, np.concatenate(vals)) / cnt
    A, B = uk // nl, uk % nl
    flat = (pn[A] * pn[B]).sum(axis=1) > math.cos(math.radians(concavity_tol_deg))
    merge = (cnt >= min_boundary_px) & ((mean_conv > 0) | flat)
    if colour is not None and math.isfinite(max_colour_dist):
        c = np.asarray(colour, dtype=np.float64).reshape(-1, colour.shape[-1])
        area = np.maximum(np.bincount(lab.ravel(), minlength=nl), 1)
        mc = np.stack([np.bincount(lab.ravel(), c[:, k], nl) for k in range(c.shape[1])],
                      axis=1) / area[:, None]
        merge &= np.linalg.norm(mc[A] - mc[B], axis=1) < max_colour_dist
    graph = coo_matrix((np.ones(int(merge.sum())), (A[merge], B[merge])), shape=(nl, nl))
    _, comp = connected_components(graph, directed=False)
    grp = comp[lab] + 1
    grp[lab == 0] = 0
    _, dense = np.unique(grp, return_inverse=True)
    dense = dense.reshape(h, w).astype(np.int32)
    return dense if (grp == 0).any() else dense + 1


@dataclass(frozen=True)
class SurfaceSegmentation:
    """M2 output of :func:`surface_segmentation`.

    Attributes
    ----------
    patches : (h, w) int32
        Planar patches (gaps filled with ``fill_gaps``), 0 = no depth / noise.
    groups : (h, w) int32 or None
        Their convex groups (``convex_groups``), 0 where ``patches`` is 0.
    """

    patches: np.ndarray
    groups: np.ndarray | None


def surface_segmentation(depth_m: np.ndarray, intrinsics: Intrinsics,
                         cfg: SurfaceClusterConfig | None = None,
                         out_shape: tuple[int, int] | None = None) -> SurfaceSegmentation:
    """Method M2 in one pass: planar patches (paper Sec. III-B.2) and their convex groups.

    Parameters
    ----------
    depth_m : (H, W) float32
        Depth in metres, NaN invalid.
    intrinsics : Intrinsics
        Of ``depth_m``.
    cfg : SurfaceClusterConfig, optional
    out_shape : (h, w), optional
        Shape of the returned label images (default ``depth_m.shape``).

    Returns
    -------
    SurfaceSegmentation
        Patches (and groups unless ``cfg.convex_groups`` is False) at ``out_shape``.
    """
    cfg = cfg or SurfaceClusterConfig()
    out_shape = out_shape or (int(depth_m.shape[0]), int(depth_m.shape[1]))
    xyz, normals, curv = grid_geometry(depth_m, intrinsics, cfg.grid, cfg.normal_win)
    eligible = np.isfinite(curv)
    labels = np.zeros(curv.shape, np.int32)
    if eligible.any():
        _grow_patches(xyz, normals, curv, eligible, labels, cfg)
    if cfg.fill_gaps:
        labels = fill_gaps(labels, xyz, normals, cfg.fill_iters, cfg.jump_a_m, cfg.jump_b_per_m)
    groups = None
    if cfg.convex_groups:
        g = convex_groups(labels, xyz, normals, cfg.concavity_tol_deg, cfg.min_boundary_px,
                          cfg.jump_a_m, cfg.jump_b_per_m)
        groups = mask_invalid(upsample_labels(g, out_shape, cfg.grid), depth_m, out_shape)
    patches = mask_invalid(upsample_labels(labels, out_shape, cfg.grid), depth_m, out_shape)
    return SurfaceSegmentation(patches, groups)


def surface_patches(depth_m: np.ndarray, intrinsics: Intrinsics,
                    cfg: SurfaceClusterConfig | None = None,
                    out_shape: tuple[int, int] | None = None) -> np.ndarray:
    """Method M2: planar surface patches from depth (paper Sec. III-B.2).

    Parameters
    ----------
    depth_m : (H, W) float32
        Depth in metres, NaN invalid.
    intrinsics : Intrinsics
        Of ``depth_m``.
    cfg : SurfaceClusterConfig, optional
        (``fill_gaps`` applies; the convex groups are :func:`surface_segmentation`'s.)
    out_shape : (h, w), optional
        Shape of the returned label image (default ``depth_m.shape``).

    Returns
    -------
    (h, w) int32
        Patch labels 1..K; 0 = no depth or noise.
    """
    cfg = cfg or SurfaceClusterConfig()
    return surface_segmentation(depth_m, intrinsics,
                                replace(cfg, convex_groups=False), out_shape).patches


