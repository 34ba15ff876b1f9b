"""Tests of sdp_ros.evaluation.saliency_baselines (FT, SR, RC, centre prior) and
sdp_ros.evaluation.saliency_metrics."""
from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from sdp_ros.evaluation import saliency_baselines as sb
from sdp_ros.evaluation import saliency_metrics as sm

BASELINES: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    'FT': sb.frequency_tuned,
    'SR': sb.spectral_residual,
    'RC': sb.region_contrast,
}


def popout_scene(seed: int = 0, h: int = 120, w: int = 160) -> tuple[np.ndarray, np.ndarray]:
    """Grey noisy background with a saturated red square off-centre."""
    rng = np.random.default_rng(seed)
    img = np.clip(128 + rng.normal(0, 6, (h, w, 3)), 0, 255).astype(np.uint8)
    obj = np.zeros((h, w), bool)
    obj[40:70, 80:110] = True
    img[obj] = (30, 30, 220)
    return img, obj


# ------------------------------------------------------------------------------- baselines


@pytest.mark.parametrize('name', list(BASELINES))
@pytest.mark.parametrize('shape', [(120, 160), (97, 131)])
def test_baseline_map_shape_and_range(name: str, shape: tuple[int, int]) -> None:
    img, _ = popout_scene(1, *shape)
    s = BASELINES[name](img)
    assert s.shape == shape and s.dtype == np.float32
    assert np.isfinite(s).all()
    assert s.min() == pytest.approx(0.0) and s.max() == pytest.approx(1.0)


@pytest.mark.parametrize('name', list(BASELINES))
def test_baseline_highlights_popout(name: str) -> None:
    img, obj = popout_scene(2)
    s = BASELINES[name](img)
    far = np.ones_like(obj)
    far[25:85, 65:125] = False  # background farther than 15 px from the square
    assert s[obj].mean() > s[far].mean() + 0.3
    y, x = np.unravel_index(int(np.argmax(s)), s.shape)
    assert 35 <= y < 75 and 75 <= x < 115  # the peak is on (or at the edge of) the square


@pytest.mark.parametrize('name', list(BASELINES))
def test_baseline_constant_image(name: str) -> None:
    s = BASELINES[name](np.full((40, 60, 3), 77, np.uint8))
    assert s.shape == (40, 60) and np.all(s == 0.0)


@pytest.mark.parametrize('name', list(BASELINES))
def test_baseline_rejects_bad_input(name: str) -> None:
    with pytest.raises(ValueError):
        BASELINES[name](np.zeros((10, 10), np.uint8))


def test_rc_large_image_uses_working_resolution() -> None:
    img, obj = popout_scene(3, 240, 640)
    s = sb.region_contrast(img, work_width=160)
    assert s.shape == (240, 640)
    assert sm.mae(s, np.zeros_like(obj)) < 0.5


def test_centre_prior() -> None:
    img, _ = popout_scene(1, 97, 131)
    s = sb.centre_prior(img)
    assert s.shape == (97, 131) and s.dtype == np.float32
    assert s.min() == pytest.approx(0.0) and s.max() == pytest.approx(1.0)
    y, x = np.unravel_index(int(np.argmax(s)), s.shape)
    assert (y, x) == (48, 65)
    np.testing.assert_allclose(s, s[::-1, ::-1], atol=1e-6)  # symmetric about the centre
    np.testing.assert_array_equal(s, sb.centre_prior(np.zeros_like(img)))  # content-blind
    assert sb.centre_prior(img, 0.1)[0, 0] < s[0, 0]
    with pytest.raises(ValueError):
        sb.centre_prior(img, 0.0)
    with pytest.raises(ValueError):
        sb.centre_prior(np.zeros((10, 10), np.uint8))


# ------------------------------------------------------------------------------- metrics


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_evaluate_regions_equals_evaluate_image(seed: int) -> None:
    rng = np.random.default_rng(seed)
    labels = rng.integers(0, 25, (40, 56))
    values = rng.random(25)
    values[rng.integers(0, 25, 3)] = 0.0
    if seed == 2:
        values[:] = 0.0  # degenerate: all-zero map
    gt = rng.random((40, 56)) > 0.6
    want = sm.evaluate_image(values[labels], gt)
    counts = np.bincount(labels.ravel(), minlength=25)
    pos = np.bincount(labels.ravel(), weights=gt.ravel(), minlength=25)
    got = sm.evaluate_regions(values, counts, pos)
    for k in ('p_adaptive', 'r_adaptive', 'f_adaptive', 'mae'):
        assert getattr(got, k) == pytest.approx(getattr(want, k), abs=1e-12), k
    np.testing.assert_allclose(got.precision, want.precision, atol=1e-12)
    np.testing.assert_allclose(got.recall, want.recall, atol=1e-12)
    with pytest.raises(ValueError):
        sm.evaluate_regions(values, np.zeros(25), pos)
    with pytest.raises(ValueError):
        sm.evaluate_regions(values[:3], counts, pos)


def test_perfect_map() -> None:
    gt = np.zeros((20, 30), np.uint8)
    gt[5:10, 5:15] = 255
    sal = (gt > 0).astype(np.float32)
    assert sm.mae(sal, gt) == 0.0
    p, r, f = sm.adaptive_prf(sal, gt)
    assert (p, r, f) == (1.0, 1.0, 1.0)
    prec, rec = sm.pr_curve(sal, gt)
    assert prec.shape == rec.shape == (256,)
    assert np.all(prec[1:] == 1.0) and np.all(rec == 1.0)
    assert prec[0] == pytest.approx(50 / 600)  # t = 0 keeps every pixel
    res = sm.evaluate_dataset([(sal, gt), (sal, gt)])
    assert res['f_adaptive'] == 1.0 and res['mae'] == 0.0 and res['f_max'] == 1.0


def test_inverted_and_zero_maps() -> None:
    gt = np.zeros((10, 10), bool)
    gt[:5] = True
    assert sm.mae(1.0 - gt.astype(np.float64), gt) == 1.0
    assert sm.adaptive_prf(~gt * 1.0, gt)[2] == 0.0
    zero = np.zeros((10, 10))
    assert sm.adaptive_prf(zero, gt) == (0.0, 0.0, 0.0)
    assert sm.mae(zero, gt) == 0.5


def test_hand_made_precision_recall() -> None:
    # GT: 4 pixels. Map: 2 GT pixels at 1.0, 2 non-GT pixels at 1.0, rest 0 -> P = R = 0.5.
    gt = np.zeros((4, 4), bool)
    gt[0, :4] = True
    sal = np.zeros((4, 4))
    sal[0, :2] = 1.0
    sal[3, :2] = 1.0
    assert sm.adaptive_threshold(sal) == pytest.approx(0.5)  # 2 * 4/16
    p, r, f = sm.adaptive_prf(sal, gt)
    assert (p, r) == (0.5, 0.5) and f == pytest.approx(0.5)
    assert sm.mae(sal, gt) == pytest.approx(4 / 16)
    # F-measure formula, zeta^2 = 0.3 (Eq. 12).
    assert float(sm.f_measure(1.0, 0.5)) == pytest.approx(1.3 * 0.5 / (0.3 + 0.5))


def test_adaptive_threshold_clipped_to_max() -> None:
    sal = np.full((10, 10), 0.6)
    assert sm.adaptive_threshold(sal) == pytest.approx(0.6)
    gt = np.ones((10, 10), bool)
    assert sm.adaptive_prf(sal, gt) == (1.0, 1.0, 1.0)


def test_pr_curve_thresholds_on_255_scale() -> None:
    gt = np.array([[True, True, False, False]])
    sal = np.array([[1.0, 100 / 255, 50 / 255, 0.0]])
    prec, rec = sm.pr_curve(sal, gt)
    assert rec[100] == 1.0 and prec[100] == 1.0
    assert rec[101] == 0.5 and prec[101] == 1.0
    assert prec[50] == pytest.approx(2 / 3) and rec[50] == 1.0
    assert prec[0] == 0.5 and rec[0] == 1.0
    assert prec[255] == 1.0 and rec[255] == 0.5


def test_dataset_average() -> None:
    gt = np.zeros((4, 4), bool)
    gt[0] = True
    perfect = gt.astype(np.float64)
    half = np.zeros((4, 4))
    half[0, :2] = 1.0
    half[3, :2] = 1.0
    res = sm.evaluate_dataset([(perfect, gt), (half, gt)])
    assert res['n_images'] == 2
    assert res['p_adaptive'] == pytest.approx(0.75) and res['r_adaptive'] == pytest.approx(0.75)
    assert res['f_adaptive'] == pytest.approx(0.75)
    assert res['f_adaptive_per_image'] == pytest.approx(0.75)
    assert res['mae'] == pytest.approx((0 + 4 / 16) / 2)
    np.testing.assert_allclose(res['precision'], (sm.pr_curve(perfect, gt)[0]
                                                  + sm.pr_curve(half, gt)[0]) / 2)
    with pytest.raises(ValueError):
        sm.evaluate_dataset([])


def test_metric_input_validation() -> None:
    with pytest.raises(ValueError):
        sm.mae(np.zeros((3, 3)), np.zeros((3, 4), bool))
    with pytest.raises(ValueError):
        sm.mae(np.full((2, 2), np.nan), np.zeros((2, 2), bool))
    assert sm.binarize_gt(np.array([0, 128, 255], np.uint8)).tolist() == [False, True, True]
    assert sm.binarize_gt(np.array([0.2, 0.7])).tolist() == [False, True]
