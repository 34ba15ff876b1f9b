"""Tests of the depth-trust self-assessment of the BD saliency model (sdp_ros.algorithms.bd_depth:
far_plateau, without_far_plateau, depth_trust; BdConfig.fg_trust), on synthetic frames."""
from __future__ import annotations

import numpy as np
import pytest

from sdp_ros.algorithms import bd_saliency as bd
from sdp_ros.algorithms.bd_saliency import BdConfig, compute_saliency

H, W = 120, 160
BOX = (slice(50, 80), slice(60, 95))


def kinect_scene(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A table plane seen from above the front edge (inverse depth linear in the row) with a
    box that protrudes by 15 %; metric depth with a few NaN holes, like a Kinect frame."""
    rng = np.random.default_rng(seed)
    yy = np.mgrid[:H, :W][0]
    depth = (1.0 / (0.4 + 0.004 * yy)).astype(np.float32)
    depth[BOX] *= 0.85
    depth += rng.normal(0.0, 0.002, depth.shape).astype(np.float32)
    depth[rng.random(depth.shape) < 0.01] = np.nan
    img = np.clip(110 + rng.normal(0, 6, (H, W, 3)), 0, 255).astype(np.uint8)
    img[BOX] = (60, 90, 170)
    img[5:20, 10:60] = (40, 190, 40)  # a distinctive flat patch: colour alone likes it
    return img, depth


def to_8bit(depth: np.ndarray, holes_far: np.ndarray | None = None) -> np.ndarray:
    """The 8-bit relative format (min-max to 0..254, ``(d8 + 1) / 256``); ``holes_far`` and
    NaN pixels become 255, the far end (that format has no invalid value)."""
    valid = np.isfinite(depth)
    lo, hi = np.nanmin(depth), np.nanmax(depth)
    d8 = np.full(depth.shape, 255.0, np.float32)
    d8[valid] = np.round(254.0 * (depth[valid] - lo) / (hi - lo))
    if holes_far is not None:
        d8[holes_far] = 255.0
    return (d8 + 1.0) / 256.0


def dotted_holes(step: int = 12, size: int = 3) -> np.ndarray:
    """Stereo-like holes closer together than the opening's disc: a grid of small blobs."""
    mask = np.zeros((H, W), bool)
    for y in range(2, H, step):
        for x in range(2, W, step):
            mask[y:y + size, x:x + size] = True
    return mask


def pixel_df(depth: np.ndarray, cfg: BdConfig) -> tuple[np.ndarray, np.ndarray]:
    inv, vf = bd.inverse_depth(depth, depth.shape)
    return bd.depth_foreground(inv, vf, int(round(cfg.fg_radius_frac * H)), cfg.fg_tau,
                               cfg.fg_sigma, cfg.fg_min_valid, cfg.fg_line_factor)


# --------------------------------------------------------------------------- far plateau


def test_far_plateau_is_the_hole_fill_of_an_8bit_frame() -> None:
    _, depth = kinect_scene()
    holes = dotted_holes()
    d8 = to_8bit(np.where(np.isnan(depth), np.nanmedian(depth), depth), holes)
    mask = bd.far_plateau(d8)
    assert mask is not None
    # the holes and only they (the farthest real level is a row or two of the plane, far fewer
    # pixels than the holes, and it is a different value)
    assert np.array_equal(mask, d8 == d8.max())
    assert mask[holes].all() and mask.mean() == pytest.approx(holes.mean(), abs=0.01)
    repaired = bd.without_far_plateau(d8)
    assert np.isnan(repaired[holes]).all() and np.isfinite(repaired[~mask]).all()
    assert np.isfinite(d8).all()  # a copy: the input is left alone


def test_no_far_plateau_in_clean_or_metric_depth() -> None:
    _, depth = kinect_scene()
    # metric depth with NaN holes: the format has an invalid value, nothing is a fill
    assert bd.far_plateau(depth) is None
    assert bd.without_far_plateau(depth) is depth
    # 8-bit depth of a clean frame: the farthest level is a sliver, not the modal level
    clean8 = to_8bit(np.where(np.isnan(depth), np.nanmedian(depth), depth))
    assert bd.far_plateau(clean8) is None
    # a single far pixel, or a far level that is common but not the most common one
    d = np.full((10, 10), 0.5, np.float32)
    d[0, 0] = 1.0
    assert bd.far_plateau(d) is None
    d[:4] = 1.0  # 40 far pixels, 60 at 0.5
    assert bd.far_plateau(d) is None
    d[:6] = 1.0  # 60 far: the most frequent value
    mask = bd.far_plateau(d)
    assert mask is not None and int(mask.sum()) == 60


def test_no_far_plateau_in_float_depth_of_a_frontal_wall() -> None:
    """A simulator's exact depth: a constant frontal wall (the farthest and most frequent
    value) above a floor with many depth values is real, not a hole fill."""
    yy, xx = np.mgrid[:H, :W]
    depth = np.full((H, W), 3.0, np.float32)
    floor = yy >= 60  # seen with a slight roll: its depth varies along the rows too
    depth[floor] = 1.0 / (0.34 + 0.004 * (yy[floor] - 60) + 0.0002 * xx[floor])
    depth[BOX] = 2.0
    assert np.unique(depth).size > 256 and np.mean(depth == 3.0) > 0.3
    assert bd.far_plateau(depth) is None
    # its 8-bit copy is ambiguous and is treated as a hole plateau (documented limitation)
    assert bd.far_plateau(to_8bit(depth)) is not None


# --------------------------------------------------------------------------- frame trust


def test_trust_is_high_on_clean_kinect_like_depth() -> None:
    cfg = BdConfig()
    _, depth = kinect_scene()
    df, conf = pixel_df(depth, cfg)
    assert 0.03 < float(np.mean(df * conf)) < 0.2  # the box and little else
    assert bd.depth_trust(df, conf) == 1.0
    # its 8-bit copy is trusted too
    d8 = to_8bit(np.where(np.isnan(depth), np.nanmedian(depth), depth))
    assert bd.depth_trust(*pixel_df(d8, cfg)) == 1.0


def test_trust_goes_to_zero_on_hole_plateau_depth_and_back_once_repaired() -> None:
    cfg = BdConfig()
    _, depth = kinect_scene()
    d8 = to_8bit(np.where(np.isnan(depth), np.nanmedian(depth), depth), dotted_holes())
    df, conf = pixel_df(d8, cfg)
    assert float(np.mean(df * conf)) > 0.6  # most of what lies between the holes protrudes
    assert bd.depth_trust(df, conf) == 0.0
    # with the plateau invalid the box is the foreground again
    df2, conf2 = pixel_df(bd.without_far_plateau(d8), cfg)
    assert bd.depth_trust(df2, conf2) == 1.0
    assert df2[BOX].mean() > 0.8 and float(np.mean(df2 * conf2)) < 0.2


def test_trust_threshold_is_half_the_image() -> None:
    df = np.zeros((10, 10), np.float32)
    conf = np.ones((10, 10), np.float32)
    df[:5] = 1.0  # exactly half
    assert bd.depth_trust(df, conf) == 1.0
    df[5, 0] = 1.0
    assert bd.depth_trust(df, conf) == 0.0
    conf[5, 0] = 0.0  # pixels without valid depth count as background
    assert bd.depth_trust(df, conf) == 1.0
    assert bd.MAX_FOREGROUND_SHARE == 0.5


# --------------------------------------------------------------------------- the model


def noisy_far_holes(depth: np.ndarray, seed: int = 1) -> np.ndarray:
    """Holes filled with a far value plus noise (no single plateau value): only the frame
    self-assessment can reject this depth."""
    rng = np.random.default_rng(seed)
    d = np.where(np.isnan(depth), np.nanmedian(depth), depth).astype(np.float32)
    holes = dotted_holes()
    d[holes] = 10.0 + rng.uniform(0.0, 0.5, int(holes.sum())).astype(np.float32)
    return d


def test_untrusted_depth_gives_exactly_the_colour_only_map() -> None:
    img, depth = kinect_scene()
    bad = noisy_far_holes(depth)
    assert bd.far_plateau(bad) is None
    cfg = BdConfig()
    res = compute_saliency(img, bad, cfg)
    colour = compute_saliency(img, None, cfg)
    off = compute_saliency(img, bad, BdConfig(fg_weight=0.0, fg_bd_gate=0.0))
    assert res.fg_conf is not None and not res.fg_conf.any()
    np.testing.assert_array_equal(res.saliency, colour.saliency)
    np.testing.assert_array_equal(res.saliency, off.saliency)
    # without the check the same depth changes the map (so the equality above is not vacuous)
    trusting = compute_saliency(img, bad, BdConfig(fg_trust=False))
    assert trusting.fg_conf is not None and trusting.fg_conf.any()
    assert np.abs(trusting.saliency - colour.saliency).max() > 0.1


def test_trusted_depth_keeps_its_output_and_finds_the_box() -> None:
    img, depth = kinect_scene()
    res = compute_saliency(img, depth, BdConfig())
    np.testing.assert_array_equal(res.saliency,
                                  compute_saliency(img, depth, BdConfig(fg_trust=False)).saliency)
    colour = compute_saliency(img, None, BdConfig())
    assert res.saliency[BOX].mean() > colour.saliency[BOX].mean()


def test_hole_plateau_depth_with_trust_beats_trusting_it() -> None:
    """The 8-bit frame with far-plateau holes: trusting it marks the table salient; with the
    plateau invalid the map is the clean frame's, to within the holes."""
    img, depth = kinect_scene()
    d8 = to_8bit(np.where(np.isnan(depth), np.nanmedian(depth), depth), dotted_holes())
    gt = np.zeros((H, W), bool)
    gt[BOX] = True
    good = compute_saliency(img, d8, BdConfig()).saliency
    naive = compute_saliency(img, d8, BdConfig(fg_trust=False)).saliency
    assert np.abs(good - gt).mean() < np.abs(naive - gt).mean() - 0.05
    assert good[BOX].mean() > 0.7 and good[~gt].mean() < 0.2


def test_paper_model_ignores_the_trust_switch() -> None:
    img, depth = kinect_scene()
    d8 = to_8bit(np.where(np.isnan(depth), np.nanmedian(depth), depth), dotted_holes())
    a = compute_saliency(img, d8, BdConfig.paper())
    b = compute_saliency(img, d8, BdConfig.paper(fg_trust=False))
    np.testing.assert_array_equal(a.saliency, b.saliency)
