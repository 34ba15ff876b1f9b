"""Tests of the metric height check of person boxes (sdp_ros.algorithms.person_height)."""
from __future__ import annotations

import numpy as np
import pytest

from sdp_ros.algorithms.detectors import DetectorConfig
from sdp_ros.algorithms.person_height import (
    DEFAULT_MAX_PERSON_HEIGHT_M,
    DEFAULT_MIN_PERSON_HEIGHT_M,
    metric_heights_m,
    plausible_person_mask,
    torso_depths_m,
)

FY = 500.0


def scene(z_box: float, box: tuple[int, int, int, int], z_bg: float = 8.0,
          shape: tuple[int, int] = (480, 640)) -> np.ndarray:
    """Background at ``z_bg`` with the box's central half at ``z_box`` (a person's torso)."""
    d = np.full(shape, z_bg, np.float32)
    x, y, w, h = box
    d[y + h // 4:y + 3 * h // 4, x + w // 4:x + 3 * w // 4] = z_box
    return d


def test_torso_depth_is_the_central_half_and_ignores_invalid() -> None:
    box = (100, 100, 40, 160)
    d = scene(3.0, box)
    d[100:140, 100:140] = np.nan  # invalid outside the torso region changes nothing
    d[140, 115] = np.nan          # an invalid torso pixel is skipped, not propagated
    assert torso_depths_m([box], d)[0] == pytest.approx(3.0)
    # the whole box (center_frac 1) mixes in the background: the median moves to it
    assert torso_depths_m([box], d, center_frac=1.0)[0] == pytest.approx(8.0)


def test_height_is_pixels_times_depth_over_fy() -> None:
    box = (200, 100, 50, 200)
    h = metric_heights_m([box], scene(4.0, box), FY)
    assert h[0] == pytest.approx(200 * 4.0 / FY)
    with pytest.raises(ValueError):
        metric_heights_m([box], scene(4.0, box), 0.0)


@pytest.mark.parametrize(('z', 'keep'), [
    (4.0, True),    # 200 px at 4 m = 1.6 m: an adult
    (2.2, True),    # 0.88 m: just above the lower limit
    (1.6, False),   # 0.64 m: a box on a desk
    (6.0, True),    # 2.4 m: just below the upper limit
    (7.0, False),   # 2.8 m: a facade feature
])
def test_plausible_heights_are_kept_and_implausible_ones_rejected(z: float, keep: bool) -> None:
    box = (200, 100, 50, 200)
    mask = plausible_person_mask([box], scene(z, box), FY)
    assert mask.tolist() == [keep]


def test_zero_turns_each_limit_off() -> None:
    box = (200, 100, 50, 200)
    assert plausible_person_mask([box], scene(1.0, box), FY, 0.0, 2.5).tolist() == [True]
    assert plausible_person_mask([box], scene(9.0, box), FY, 0.8, 0.0).tolist() == [True]
    assert plausible_person_mask([box], scene(9.0, box), FY, 0.8, 2.5).tolist() == [False]


def test_boxes_without_valid_depth_are_kept() -> None:
    box = (200, 100, 50, 200)
    d = scene(1.0, box)
    d[100 + 50:100 + 150, 200 + 12:200 + 38] = np.nan
    assert np.isnan(metric_heights_m([box], d, FY)[0])
    assert plausible_person_mask([box], d, FY).tolist() == [True]


def test_a_box_clipped_by_the_top_or_bottom_border_is_not_too_short() -> None:
    d_shape = (480, 640)
    for box in [(200, 0, 50, 120), (200, 360, 50, 120)]:  # 120 px at 2 m = 0.48 m visible
        d = scene(2.0, box, shape=d_shape)
        assert plausible_person_mask([box], d, FY).tolist() == [True]
        # one pixel away from the border it is judged whole, and too short
        inner = (box[0], 1 if box[1] == 0 else box[1] - 1, box[2], box[3])
        assert plausible_person_mask([inner], scene(2.0, inner, shape=d_shape),
                                     FY).tolist() == [False]
    # the upper limit still applies at the border
    tall = (200, 0, 50, 400)
    assert plausible_person_mask([tall], scene(4.0, tall), FY).tolist() == [False]


def test_several_boxes_are_judged_each_on_its_own_depth() -> None:
    a, b = (50, 100, 50, 200), (400, 100, 50, 200)
    d = scene(4.0, a)
    d[b[1] + 50:b[1] + 150, b[0] + 12:b[0] + 38] = 1.0
    assert plausible_person_mask([a, b], d, FY).tolist() == [True, False]
    assert plausible_person_mask(np.zeros((0, 4)), d, FY).shape == (0,)


def test_invalid_limits_raise() -> None:
    d = np.ones((10, 10), np.float32)
    with pytest.raises(ValueError):
        plausible_person_mask([(0, 0, 2, 2)], d, FY, 2.0, 1.0)
    with pytest.raises(ValueError):
        plausible_person_mask([(0, 0, 2, 2)], d, FY, -1.0, 1.0)
    with pytest.raises(ValueError):
        DetectorConfig(min_person_height_m=2.0, max_person_height_m=1.5)
    assert DetectorConfig(min_person_height_m=2.0, max_person_height_m=0.0).min_person_height_m \
        == 2.0


def test_detector_config_defaults_are_the_module_limits() -> None:
    cfg = DetectorConfig()
    assert (cfg.min_person_height_m, cfg.max_person_height_m) == (
        DEFAULT_MIN_PERSON_HEIGHT_M, DEFAULT_MAX_PERSON_HEIGHT_M)
