"""M2 patch growing against its rules, each on both sides of its tolerance.

:func:`_grow_patches` on hand-made grids (points on planes, their normals and curvatures):
a point joins the seed's patch when its distance to the patch plane is at most
``dist_a_m + dist_b_per_m * Z**2`` (checked at two depths, so the Z**2 term counts) and its
normal is within ``max_angle_deg`` of the plane's; patches grow 4-connected; fewer than
``min_patch_px`` cells are noise (label 0); points curved more than ``max_seed_curvature``
never seed a patch.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from sdp_ros.algorithms.segmentation3d import SurfaceClusterConfig, _grow_patches

GH, GW = 30, 40
CFG = SurfaceClusterConfig()


def plane(z: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``xyz, normals, curvature, eligible`` of a fronto-parallel plane at depth ``z``."""
    ys, xs = np.mgrid[0:GH, 0:GW].astype(np.float32)
    xyz = np.stack([(xs - GW / 2) * 0.01 * z, (ys - GH / 2) * 0.01 * z,
                    np.full((GH, GW), z, np.float32)], -1).astype(np.float32)
    normals = np.zeros((GH, GW, 3), np.float32)
    normals[..., 2] = 1.0
    curv = np.full((GH, GW), 0.01, np.float32)
    curv[GH // 2, 5] = 0.0  # the seed: lowest curvature, in the main plane
    return xyz, normals, curv, np.ones((GH, GW), bool)


def grow(xyz: np.ndarray, normals: np.ndarray, curv: np.ndarray, eligible: np.ndarray,
         cfg: SurfaceClusterConfig = CFG) -> np.ndarray:
    labels = np.zeros((GH, GW), np.int32)
    _grow_patches(xyz, normals, curv, eligible, labels, cfg)
    return labels


STEP = (slice(10, 14), slice(28, 32))  # a 4 x 4 region away from the seed


@pytest.mark.parametrize('z', [1.0, 2.0])
def test_plane_distance_tolerance_on_both_sides(z: float) -> None:
    thr = CFG.dist_a_m + CFG.dist_b_per_m * z * z
    for offset, joins in ((0.9 * thr, True), (1.1 * thr, False)):
        xyz, normals, curv, ok = plane(z)
        xyz[STEP + (2,)] += offset  # moved along the plane normal
        lab = grow(xyz, normals, curv, ok)
        seed = lab[GH // 2, 5]
        assert seed > 0
        assert bool((lab[STEP] == seed).all()) is joins, (z, offset, thr)
        if not joins:  # the step is a patch of its own (16 cells)
            assert (lab[STEP] > 0).all() and len(np.unique(lab[STEP])) == 1


def test_normal_angle_tolerance_on_both_sides() -> None:
    for deg, joins in ((CFG.max_angle_deg - 1.0, True), (CFG.max_angle_deg + 1.0, False)):
        xyz, normals, curv, ok = plane(1.0)
        t = math.radians(deg)
        normals[STEP] = (math.sin(t), 0.0, math.cos(t))
        lab = grow(xyz, normals, curv, ok)
        assert bool((lab[STEP] == lab[GH // 2, 5]).all()) is joins, deg


def test_patches_grow_four_connected() -> None:
    xyz, normals, curv, ok = plane(1.0)
    ok[:, 20] = False  # a wall of missing cells splits the plane
    lab = grow(xyz, normals, curv, ok)
    left, right = lab[GH // 2, 5], lab[GH // 2, 30]
    assert left > 0 and right > 0 and left != right
    ok[GH // 2, 20] = True  # a one-cell (4-connected) bridge joins them
    lab = grow(xyz, normals, curv, ok)
    assert lab[GH // 2, 5] == lab[GH // 2, 30]
    ok[GH // 2, 20] = False  # diagonal neighbours only: no bridge
    ok[:, 21] = False
    ok[GH // 2, 20] = ok[GH // 2 + 1, 21] = True
    ok[GH // 2 + 1, 20] = ok[GH // 2, 21] = False
    lab = grow(xyz, normals, curv, ok)
    assert lab[GH // 2, 5] != lab[GH // 2, 30]


@pytest.mark.parametrize('cells, labelled', [(CFG.min_patch_px - 1, False),
                                             (CFG.min_patch_px, True)])
def test_min_patch_size_on_both_sides(cells: int, labelled: bool) -> None:
    xyz, normals, curv, ok = plane(1.0)
    ok[:, 25:] = False
    island = np.zeros_like(ok)
    island[2:4, 30:33] = True  # an isolated 2 x 3 block (not collinear: a plane fits)
    if cells < 6:
        island[3, 32] = False
    assert island.sum() == cells
    ok |= island
    lab = grow(xyz, normals, curv, ok)
    assert bool((lab[island] > 0).all()) is labelled
    assert bool((lab[island] == 0).all()) is not labelled


@pytest.mark.parametrize('curvature, seeds', [(CFG.max_seed_curvature * 0.9, True),
                                              (CFG.max_seed_curvature * 1.1, False)])
def test_curved_points_never_seed(curvature: float, seeds: bool) -> None:
    xyz, normals, curv, ok = plane(1.0)
    ok[:, 20] = False
    curv[:, 21:] = curvature  # the right part can only be reached by its own seed
    lab = grow(xyz, normals, curv, ok)
    assert lab[GH // 2, 5] > 0
    assert bool((lab[:, 21:] > 0).all()) is seeds
