"""Method M3 of the ICRA 2015 object-discovery paper (Sec. III-B.3): RGB-D early fusion by
supervoxels and their colour-aware convex groups.

A VCCS-like (Papon et al. [22]) clustering of colour (CIELab), 3D position and normal,
implemented with scikit-image SLIC on a stacked, weighted feature image of the coarse depth
grid: VCCS itself works on a voxel octree, this is a 2.5D stand-in that needs no point-cloud
library. The supervoxels are a few centimetres across, far smaller than an object, so their
convex groups (:func:`sdp_ros.algorithms.segmentation3d.convex_groups` with a colour
condition) are the object hypotheses. Pure: numpy, OpenCV and scikit-image.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np

from sdp_ros.algorithms.camera import Intrinsics
from sdp_ros.algorithms.depth_geometry import grid_geometry, mask_invalid, upsample_labels
from sdp_ros.algorithms.segmentation3d import (
    SurfaceClusterConfig,
    SurfaceSegmentation,
    convex_groups,
)

__all__ = ['SupervoxelConfig', 'supervoxel_segmentation', 'supervoxels']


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
        Approximate number of supervoxels (skimage SLIC ``n_segments``; 400: a few per
        tabletop object at 640x480, so that few straddle an object's outline).
    compactness : float
        SLIC image-plane compactness (0.05: weak, so that colour, position and normal
        edges, not the image grid, shape the supervoxels; with 0.5 they were nearly regular
        cells that ignored the objects' outlines).
    color_scale, spatial_scale_m, normal_scale : float
        Feature normalisers (see above).
    normal_win : int
        Normal window on the grid, cells (odd).
    convex_groups : bool
        Also build object-sized groups of the supervoxels (:func:`convex_groups` with the
        colour condition; default True). The supervoxels alone are a few centimetres across,
        far smaller than an object, so gluing them with the salient regions recovers few
        objects (M3 covered 0.67 of the cluttered mOSD objects with any candidate).
    max_colour_dist : float
        Largest CIELab distance of two supervoxels' mean colours for a merge.
    """

    grid: int = 4
    n_segments: int = 400
    compactness: float = 0.05
    color_scale: float = 10.0
    spatial_scale_m: float = 0.03
    normal_scale: float = 0.5
    normal_win: int = 5
    convex_groups: bool = True
    max_colour_dist: float = 20.0

    def __post_init__(self) -> None:
        if self.grid < 1 or self.n_segments < 1:
            raise ValueError('grid and n_segments must be >= 1')
        if min(self.compactness, self.color_scale, self.spatial_scale_m,
               self.normal_scale) <= 0:
            raise ValueError('compactness and feature scales must be > 0')
        if self.normal_win < 3 or self.normal_win % 2 == 0:
            raise ValueError(f'normal_win must be odd and >= 3, got {self.normal_win}')
        if not self.max_colour_dist > 0:
            raise ValueError(f'max_colour_dist must be > 0, got {self.max_colour_dist}')


def supervoxel_segmentation(bgr: np.ndarray, depth_m: np.ndarray, intrinsics: Intrinsics,
                            cfg: SupervoxelConfig | None = None,
                            out_shape: tuple[int, int] | None = None
                            ) -> SurfaceSegmentation:
    """Method M3 in one pass: RGB-D supervoxels (Sec. III-B.3) and their convex groups.

    Parameters
    ----------
    bgr : (H, W, 3) uint8
    depth_m : (H, W) float32
        Metres, NaN invalid; registered to ``bgr``.
    intrinsics : Intrinsics
    cfg : SupervoxelConfig, optional
    out_shape : (h, w), optional

    Returns
    -------
    SurfaceSegmentation
        ``patches`` = the supervoxels (labels 1..K, 0 where there is no depth), ``groups`` =
        their colour-aware convex groups (None with ``convex_groups=False``).
    """
    from skimage.segmentation import slic

    cfg = cfg or SupervoxelConfig()
    out_shape = out_shape or (int(depth_m.shape[0]), int(depth_m.shape[1]))
    xyz, normals, _ = grid_geometry(depth_m, intrinsics, cfg.grid, cfg.normal_win)
    gh, gw = xyz.shape[:2]
    valid = np.isfinite(xyz[..., 2])
    if not valid.any():
        empty = np.zeros(out_shape, np.int32)
        return SurfaceSegmentation(empty, empty.copy() if cfg.convex_groups else None)
    off = cfg.grid // 2
    col = np.ascontiguousarray(bgr[off::cfg.grid, off::cfg.grid][:gh, :gw])
    lab = cv2.cvtColor(col.astype(np.float32) / 255.0, cv2.COLOR_BGR2Lab)
    nrm = np.where(np.isfinite(normals), normals, 0.0)
    feat = np.dstack([
        lab / cfg.color_scale,
        np.where(valid[..., None], xyz, 0.0) / cfg.spatial_scale_m,
        nrm / cfg.normal_scale,
    ]).astype(np.float64)
    labels = np.asarray(slic(feat, n_segments=cfg.n_segments, compactness=cfg.compactness,
                             channel_axis=-1, convert2lab=False, start_label=1, mask=valid,
                             enforce_connectivity=True), dtype=np.int32)
    groups = None
    if cfg.convex_groups:
        dflt = SurfaceClusterConfig()
        g = convex_groups(labels, xyz, normals, dflt.concavity_tol_deg, dflt.min_boundary_px,
                          dflt.jump_a_m, dflt.jump_b_per_m, colour=lab,
                          max_colour_dist=cfg.max_colour_dist)
        groups = mask_invalid(upsample_labels(g, out_shape, cfg.grid), depth_m, out_shape)
    patches = mask_invalid(upsample_labels(labels, out_shape, cfg.grid), depth_m, out_shape)
    return SurfaceSegmentation(patches, groups)


def supervoxels(bgr: np.ndarray, depth_m: np.ndarray, intrinsics: Intrinsics,
                cfg: SupervoxelConfig | None = None,
                out_shape: tuple[int, int] | None = None) -> np.ndarray:
    """Method M3: RGB-D supervoxel-style early fusion (paper Sec. III-B.3).

    Parameters
    ----------
    bgr : (H, W, 3) uint8
    depth_m : (H, W) float32
        Metres, NaN invalid; registered to ``bgr``.
    intrinsics : Intrinsics
    cfg : SupervoxelConfig, optional
    out_shape : (h, w), optional

    Returns
    -------
    (h, w) int32
        Supervoxel labels 1..K, 0 where there is no depth.
    """
    cfg = cfg or SupervoxelConfig()
    return supervoxel_segmentation(bgr, depth_m, intrinsics, replace(cfg, convex_groups=False),
                                   out_shape).patches
