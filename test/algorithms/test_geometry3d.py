"""Region geometry on synthetic scenes of known metric geometry (a box on a far plane)."""
from __future__ import annotations

import numpy as np
import pytest

from sdp_ros.algorithms.camera import Intrinsics
from sdp_ros.algorithms.geometry3d import (
    Geometry3dConfig,
    depth_edges,
    region_geometry,
    region_points,
    robust_box,
)

W, H = 160, 120
K = Intrinsics(100.0, 110.0, 79.5, 59.5, W, H, 'cam_optical')


def box_scene(z_front: float = 1.0, z_back: float = 2.0,
              rect: tuple[int, int, int, int] = (50, 40, 40, 30)
              ) -> tuple[np.ndarray, np.ndarray]:
    """Fronto-parallel square at ``z_front`` (pixels ``rect`` = x, y, w, h) before a wall."""
    depth = np.full((H, W), z_back, np.float32)
    x, y, w, h = rect
    depth[y:y + h, x:x + w] = z_front
    mask = np.zeros((H, W), bool)
    mask[y:y + h, x:x + w] = True
    return depth, mask


def test_backprojection_is_the_pinhole_model() -> None:
    depth = np.full((H, W), 2.0, np.float32)
    mask = np.zeros((H, W), bool)
    mask[10, 30] = True
    pts = region_points(mask, depth, K, Geometry3dConfig(edge_px=0))
    np.testing.assert_allclose(pts, [[(30 - 79.5) * 2.0 / 100.0, (10 - 59.5) * 2.0 / 110.0,
                                      2.0]], rtol=1e-6)


def test_box_of_a_square_has_its_metric_size_and_centre() -> None:
    depth, mask = box_scene()
    g = region_geometry(mask, depth, K, Geometry3dConfig(edge_px=0, trim_percent=0.0))
    assert g is not None and g.n_points == 40 * 30
    # pixel centres 50..89 and 40..69 at z = 1: extent (w - 1) / f
    np.testing.assert_allclose(g.size, [39 / 100.0, 29 / 110.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(g.center, [(69.5 - 79.5) / 100.0, (54.5 - 59.5) / 110.0, 1.0],
                               atol=1e-6)
    np.testing.assert_allclose(g.centroid, g.center, atol=1e-6)


def test_a_mask_one_pixel_too_wide_loses_the_background_at_the_depth_edge() -> None:
    depth, mask = box_scene()
    wide = np.zeros_like(mask)
    wide[39:71, 49:91] = True  # one pixel of wall all round
    g = region_geometry(wide, depth, K, Geometry3dConfig(mad_k=0.0))  # edges only
    assert g is not None
    assert g.size[2] == pytest.approx(0.0, abs=1e-6)  # no wall point left
    assert g.center[2] == pytest.approx(1.0)
    without = region_geometry(wide, depth, K, Geometry3dConfig(edge_px=0, mad_k=0.0))
    assert without is not None and without.size[2] == pytest.approx(1.0)


def test_depth_edges_mark_both_sides_of_a_jump_within_edge_px() -> None:
    depth = np.full((20, 20), 2.0, np.float32)
    depth[:, 10:] = 1.0
    e1 = depth_edges(depth, 1, 0.03)
    assert set(np.nonzero(e1[5])[0]) == {9, 10}
    e2 = depth_edges(depth, 2, 0.03)
    assert set(np.nonzero(e2[5])[0]) == {8, 9, 10, 11}
    depth[:, 10:] = 1.99  # 1 cm step at 2 m: below 3 %
    assert not depth_edges(depth, 1, 0.03).any()
    assert not depth_edges(depth, 0, 0.03).any()


def test_depth_edges_ignore_holes() -> None:
    depth = np.full((20, 20), 1.0, np.float32)
    depth[:, 10:] = np.nan
    assert not depth_edges(depth, 1, 0.03).any()


def test_mad_drops_flying_pixels_but_keeps_a_slanted_surface() -> None:
    # a plane slanted in depth, 1.0 .. 1.2 m across the mask, and a few far outliers
    depth = np.tile(np.linspace(0.9, 1.3, W, dtype=np.float32), (H, 1))
    mask = np.zeros((H, W), bool)
    mask[20:100, 40:120] = True
    clean = region_geometry(mask, depth, K, Geometry3dConfig(trim_percent=0.0))
    depth[50:53, 60:63] = 3.0  # a 3x3 blob of flying pixels
    depth[70, 100] = 0.4
    # edges off: the MAD alone removes them
    noisy = region_geometry(mask, depth, K, Geometry3dConfig(trim_percent=0.0, edge_px=0,
                                                             mad_k=3.0))
    edges = region_geometry(mask, depth, K, Geometry3dConfig(trim_percent=0.0, mad_k=0.0))
    assert clean is not None and noisy is not None
    z_lo, z_hi = depth[0, 40], depth[0, 119]
    assert clean.size[2] == pytest.approx(z_hi - z_lo, rel=1e-5)
    assert noisy.size[2] == pytest.approx(z_hi - z_lo, rel=1e-5)
    assert noisy.n_points == clean.n_points - 10
    # depth edges alone drop the lone pixel and the blob's rim, not the blob's centre pixel
    edge_pts = region_points(mask, depth, K, Geometry3dConfig(mad_k=0.0))
    assert edges is not None and len(edge_pts) == edges.n_points
    assert edge_pts[:, 2].min() > 0.5 and np.count_nonzero(edge_pts[:, 2] == 3.0) == 1
    off = region_geometry(mask, depth, K, Geometry3dConfig(trim_percent=0.0, mad_k=0.0,
                                                           edge_px=0))
    assert off is not None and off.size[2] == pytest.approx(3.0 - 0.4, rel=1e-5)


def test_mad_floor_keeps_a_flat_region_with_noise_below_jump_rel() -> None:
    rng = np.random.default_rng(0)
    depth = (1.0 + rng.normal(0, 0.002, (H, W))).astype(np.float32)
    depth[0, 0] = 1.5
    mask = np.ones((H, W), bool)
    pts = region_points(mask, depth, K, Geometry3dConfig(edge_px=0, mad_k=3.0))
    assert len(pts) == H * W - 1
    assert pts[:, 2].max() < 1.1


def test_crop_with_origin_gives_the_points_of_the_full_mask() -> None:
    depth, mask = box_scene()
    depth[40:45, 50:55] = np.nan
    full = region_points(mask, depth, K)
    crop = region_points(mask[38:72, 48:92], depth, K, origin=(48, 38))
    np.testing.assert_array_equal(np.sort(full, axis=0), np.sort(crop, axis=0))
    with pytest.raises(ValueError, match='not inside'):
        region_points(mask[38:72, 48:92], depth, K, origin=(140, 38))


def test_trimmed_box_ignores_a_stray_point() -> None:
    rng = np.random.default_rng(1)
    pts = rng.uniform(-0.1, 0.1, (1000, 3))
    pts[0] = (5.0, 5.0, 5.0)
    centre, size = robust_box(pts, 2.0)
    assert np.all(size < 0.2) and np.all(size > 0.18)
    np.testing.assert_allclose(centre, 0.0, atol=0.01)
    _, raw = robust_box(pts, 0.0)
    assert raw[0] > 5.0


def test_too_few_points_is_no_geometry() -> None:
    depth, mask = box_scene()
    depth[mask] = np.nan
    depth[45, 60] = 1.0
    assert region_geometry(mask, depth, K) is None
    assert region_geometry(mask, depth, K, Geometry3dConfig(min_points=1, edge_px=0)) \
        is not None


@pytest.mark.parametrize('kw', [{'edge_px': -1}, {'jump_rel': 0.0}, {'mad_k': -1.0},
                                {'trim_percent': 50.0}, {'min_points': 0}])
def test_config_refuses_bad_values(kw: dict) -> None:
    with pytest.raises(ValueError):
        Geometry3dConfig(**kw)
