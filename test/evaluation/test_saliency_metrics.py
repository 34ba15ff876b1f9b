"""Exact values and thresholds of sdp_ros.evaluation.saliency_metrics (PLOS ONE 2017, Eqs. 9-13).

Written against the mutations that survived the metric tests of test_saliency_baselines.py
(tools/mutation.py saliency_metrics, docs/results/mutation.md): every threshold at, just below
and just above its value, and the PR curve against a per-threshold loop.
"""
from __future__ import annotations

import numpy as np
import pytest

from sdp_ros.evaluation import saliency_metrics as sm


def ref_pr(sal: np.ndarray, gt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eqs. 9-10 by brute force: M = round(255 S) >= t for every t = 0..255."""
    s255 = np.rint(np.clip(sal, 0, 1) * 255)
    prec, rec = np.zeros(256), np.zeros(256)
    for t in range(256):
        m = s255 >= t
        tp = np.count_nonzero(m & gt)
        prec[t] = tp / np.count_nonzero(m) if m.any() else 0.0
        rec[t] = tp / np.count_nonzero(gt) if gt.any() else 0.0
    return prec, rec


def test_binarize_gt_thresholds() -> None:
    assert sm.binarize_gt(np.array([127, 128], np.uint8)).tolist() == [False, True]
    assert sm.binarize_gt(np.array([127, 128, 300], np.int32)).tolist() == [False, True, True]
    f = np.array([0.5, np.nextafter(0.5, 1.0), 1.0])
    assert sm.binarize_gt(f).tolist() == [False, True, True]
    b = np.array([True, False])
    assert sm.binarize_gt(b) is b or sm.binarize_gt(b).tolist() == [True, False]


@pytest.mark.parametrize('seed', range(3))
def test_pr_curve_matches_per_threshold_loop(seed: int) -> None:
    rng = np.random.default_rng(seed)
    sal = rng.random((12, 17))
    sal[0, :3] = [0.0, 1.0, 1.7]  # the ends and a value clipped to 1
    gt = rng.random((12, 17)) < 0.3
    prec, rec = sm.pr_curve(sal, gt)
    want_p, want_r = ref_pr(sal, gt)
    np.testing.assert_allclose(prec, want_p, rtol=1e-12)
    np.testing.assert_allclose(rec, want_r, rtol=1e-12)
    assert prec.shape == rec.shape == (256,)


def test_pr_curve_threshold_boundary_on_the_255_scale() -> None:
    # S = 128/255 is level 128: kept at t = 128, dropped at t = 129.
    sal = np.array([[128 / 255, 0.0]])
    gt = np.array([[True, False]])
    prec, rec = sm.pr_curve(sal, gt)
    assert (prec[128], rec[128]) == (1.0, 1.0)
    assert (prec[129], rec[129]) == (0.0, 0.0)  # empty mask: precision 0 by convention
    assert (prec[0], rec[0]) == (0.5, 1.0)  # t = 0 keeps everything
    # No ground truth: recall 0 everywhere (precision still defined).
    prec0, rec0 = sm.pr_curve(sal, np.zeros((1, 2), bool))
    assert rec0.shape == (256,) and not rec0.any() and prec0[0] == 0.0
    # Same conventions at the adaptive threshold: no ground truth -> recall 0 (and F 0).
    assert sm.adaptive_prf(sal, np.zeros((1, 2), bool)) == (0.0, 0.0, 0.0)


def test_adaptive_threshold_boundary_and_clip() -> None:
    sal = np.array([[0.0, 0.0, 0.2, 0.4]])  # mean 0.15: T_a = 0.3
    assert sm.adaptive_threshold(sal) == pytest.approx(0.3)
    gt = np.array([[False, False, False, True]])
    assert sm.adaptive_prf(sal, gt)[:2] == (1.0, 1.0)
    at = np.array([[0.0, 0.0, 0.0, 0.25, 0.25]])  # mean 0.1: T_a = 0.2 <= max
    assert sm.adaptive_threshold(at) == pytest.approx(0.2)
    one = np.array([[0.0, 0.0, 0.0, 1.0]])  # 2 * mean = 0.5 < max = 1: not clipped
    assert sm.adaptive_threshold(one) == pytest.approx(0.5)
    flat = np.full((2, 2), 0.6)  # 2 * mean = 1.2 > max: clipped to max, mask = all
    assert sm.adaptive_threshold(flat) == pytest.approx(0.6)
    assert sm.adaptive_prf(flat, np.array([[True, False], [False, False]]))[:2] == (0.25, 1.0)
    # A pixel exactly at T_a is in the mask (S >= T_a).
    exact = np.array([[0.0, 0.0, 0.0, 0.5, 0.5, 0.5]])  # mean 0.25 -> T_a = 0.5
    p, r, _ = sm.adaptive_prf(exact, exact > 0)
    assert (p, r) == (1.0, 1.0)
    assert sm.adaptive_prf(np.zeros((2, 2)), np.ones((2, 2), bool)) == (0.0, 0.0, 0.0)


def test_f_measure_eq12_values() -> None:
    assert float(sm.f_measure(1.0, 1.0)) == pytest.approx(1.0)
    assert float(sm.f_measure(0.5, 1.0)) == pytest.approx(1.3 * 0.5 / (0.3 * 0.5 + 1.0))
    with np.errstate(all='raise'):  # P + R = 0 gives 0 without evaluating 0 / 0
        assert float(sm.f_measure(0.0, 0.0)) == 0.0
    assert float(sm.f_measure(0.0, 0.5)) == 0.0
    assert float(sm.f_measure(0.5, 0.5, zeta2=1.0)) == pytest.approx(0.5)
    np.testing.assert_allclose(sm.f_measure(np.array([0.2, 0.0]), np.array([0.4, 0.0])),
                               [1.3 * 0.08 / (0.06 + 0.4), 0.0])
    assert sm.ZETA2 == 0.3


def test_mae_eq13_and_input_checks() -> None:
    sal = np.array([[0.25, 1.5], [-0.5, 0.75]])  # clipped to [0, 1] first
    gt = np.array([[False, True], [False, True]])
    assert sm.mae(sal, gt) == pytest.approx((0.25 + 0.0 + 0.0 + 0.25) / 4)
    with pytest.raises(ValueError, match=r'saliency shape \(2, 2\) != ground truth shape'):
        sm.mae(sal, gt[:1])
    with pytest.raises(ValueError, match='^empty saliency map$'):
        sm.mae(np.zeros((0, 3)), np.zeros((0, 3), bool))
    with pytest.raises(ValueError, match='^saliency map has non-finite values$'):
        sm.mae(np.array([[np.inf]]), np.array([[True]]))


def test_evaluate_image_and_dataset_exact() -> None:
    gt = np.array([[True, True, False, False]])
    good = np.array([[1.0, 1.0, 0.0, 0.0]])  # T_a = 2 * 0.5, clipped to 1
    bad = np.array([[0.0, 0.0, 1.0, 0.6]])
    a, b = sm.evaluate_image(good, gt), sm.evaluate_image(bad, gt)
    assert (a.p_adaptive, a.r_adaptive, a.f_adaptive) == (1.0, 1.0, pytest.approx(1.0))
    assert (b.p_adaptive, b.r_adaptive, b.f_adaptive) == (0.0, 0.0, 0.0)
    assert a.mae == 0.0 and b.mae == pytest.approx((1 + 1 + 1 + 0.6) / 4)
    res = sm.evaluate_dataset([(good, gt), (bad, gt)])
    assert res['n_images'] == 2
    assert (res['p_adaptive'], res['r_adaptive']) == (0.5, 0.5)
    assert res['f_adaptive'] == pytest.approx(float(sm.f_measure(0.5, 0.5)))  # of the means
    assert res['f_adaptive_per_image'] == pytest.approx(0.5)  # mean of 1 and 0
    assert res['mae'] == pytest.approx(0.9 / 2)
    np.testing.assert_allclose(res['precision'], (a.precision + b.precision) / 2)
    np.testing.assert_allclose(res['recall'], (a.recall + b.recall) / 2)
    assert res['f_max'] == pytest.approx(float(sm.f_measure(res['precision'],
                                                            res['recall']).max()))
    z1 = sm.evaluate_dataset([(good, gt), (bad, gt)], zeta2=1.0)
    assert z1['f_adaptive'] == pytest.approx(0.5)
    with pytest.raises(ValueError, match='^no images to evaluate$'):
        sm.aggregate_scores([])


def test_zeta2_reaches_every_f_measure() -> None:
    gt = np.array([[True, True, True, True, False, False, False, False]])
    sal = np.array([[1.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]])  # T_a = 0.75: P 2/3, R 1/2
    p, r, f = sm.adaptive_prf(sal, gt, zeta2=1.0)
    assert (p, r) == (pytest.approx(2 / 3), 0.5) and f == pytest.approx(2 * p * r / (p + r))
    assert sm.evaluate_image(sal, gt, zeta2=1.0).f_adaptive == pytest.approx(f)
    res = sm.evaluate_dataset([(sal, gt)], zeta2=1.0)
    assert res['f_adaptive'] == pytest.approx(f) and res['f_adaptive_per_image'] == \
        pytest.approx(f)
    assert res['f_max'] == pytest.approx(float(sm.f_measure(res['precision'], res['recall'],
                                                            1.0).max()))
    assert res['f_max'] != pytest.approx(float(sm.f_measure(res['precision'],
                                                            res['recall']).max()))
