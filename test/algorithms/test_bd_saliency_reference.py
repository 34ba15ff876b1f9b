"""Eqs. 1-8 of the background-distribution model against slow, obvious reference code.

The references below loop over pixels and regions and follow the paper's formulas (PLOS ONE
2017, Eqs. 1-8) and the implementation choices written in ``sdp_ros.algorithms.bd_saliency``'s
module docstring (normalised centroids, Cauchy-Crofton contour length, delta_BC / delta_DC =
the maxima over the image, min-max normalisation before Eq. 8). The fast code is compared with
them on random label images, and through :func:`compute_saliency` on the labels it produced, so
a change of any equation (e.g. dropping Eq. 6's normalisation) fails here. Fast: images of at
most 24 x 32 pixels.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from sdp_ros.algorithms.bd_saliency import (
    BdConfig,
    background_distribution,
    color_delegation,
    color_distance_matrix,
    compute_saliency,
    primary_saliency,
    region_stats,
)

H, W = 24, 32


# --------------------------------------------------------------------------- references


def ref_geometry(labels: np.ndarray) -> dict[str, list[float]]:
    """Area A, normalised centroid (x/W, y/H), border pixels L_b and contour length L_c."""
    h, w = labels.shape
    r = int(labels.max()) + 1
    area, sx, sy, border = [0] * r, [0.0] * r, [0.0] * r, [0] * r
    for y in range(h):
        for x in range(w):
            k = int(labels[y, x])
            area[k] += 1
            sx[k] += (x + 0.5) / w
            sy[k] += (y + 0.5) / h
            if y in (0, h - 1) or x in (0, w - 1):
                border[k] += 1

    def lab(y: int, x: int) -> int:
        return int(labels[y, x]) if 0 <= y < h and 0 <= x < w else -1
    # Cauchy-Crofton, 4 directions: every adjacent pixel pair (outside = background) with one
    # pixel in the region is a crossing; lines 1 apart on the axes, 1/sqrt(2) on diagonals.
    per = [0.0] * r
    for y in range(-1, h + 1):
        for x in range(-1, w + 1):
            a = lab(y, x)
            for dy, dx, spacing in ((0, 1, 1.0), (1, 0, 1.0), (1, 1, 1 / math.sqrt(2)),
                                    (1, -1, 1 / math.sqrt(2))):
                b = lab(y + dy, x + dx)
                if a != b:
                    for k in (a, b):
                        if k >= 0:
                            per[k] += spacing
    return {'area': [float(a) for a in area], 'cx': [sx[k] / area[k] for k in range(r)],
            'cy': [sy[k] / area[k] for k in range(r)], 'border': [float(b) for b in border],
            'perimeter': [math.pi / 8 * p for p in per]}


def ref_bd(labels: np.ndarray, beta: float) -> list[float]:
    """BD = omega_BD * exp(-beta * rd) (Eq. 4), rd = 4 pi A / L_c^2 (Eq. 5, clipped to 1),
    omega_BD = 1 - exp(-(BC / delta_BC + DC / delta_DC)) (Eq. 6), BC = L_b / sqrt(A) (Eq. 7),
    DC = distance of the centroid to the image centre, delta = maximum over the regions."""
    g = ref_geometry(labels)
    r = len(g['area'])
    bc = [g['border'][k] / math.sqrt(g['area'][k]) for k in range(r)]
    dc = [math.hypot(g['cx'][k] - 0.5, g['cy'][k] - 0.5) for k in range(r)]
    d_bc = max(bc) if max(bc) > 0 else 1.0
    d_dc = max(dc) if max(dc) > 0 else 1.0
    out = []
    for k in range(r):
        p = g['perimeter'][k]
        rd = min(1.0, 4 * math.pi * g['area'][k] / p ** 2) if p > 0 else 1.0
        omega = 1.0 - math.exp(-(bc[k] / d_bc + dc[k] / d_dc))
        out.append(omega * math.exp(-beta * rd))
    return out


def ref_delegation(rgb01: np.ndarray, labels: np.ndarray, n_bins: int, phi: float
                   ) -> list[list[tuple[tuple[float, float, float], float]]]:
    """Per region: (mean colour, frequency) of the most frequent N^3 bins covering phi."""
    r = int(labels.max()) + 1
    pixels: list[dict[int, list[tuple[float, float, float]]]] = [{} for _ in range(r)]
    for y in range(labels.shape[0]):
        for x in range(labels.shape[1]):
            c = tuple(float(v) for v in rgb01[y, x])
            q = [min(int(v * n_bins), n_bins - 1) for v in c]
            b = (q[0] * n_bins + q[1]) * n_bins + q[2]
            pixels[int(labels[y, x])].setdefault(b, []).append(c)  # type: ignore[arg-type]
    out = []
    for k in range(r):
        area = sum(len(v) for v in pixels[k].values())
        kept, covered = [], 0
        for b in sorted(pixels[k], key=lambda b: (-len(pixels[k][b]), b)):
            if covered >= phi * area:
                break
            px = pixels[k][b]
            mean = tuple(sum(p[ch] for p in px) / len(px) for ch in range(3))
            kept.append((mean, len(px) / area))
            covered += len(px)
        out.append(kept)
    return out


def ref_rs(rgb01: np.ndarray, labels: np.ndarray, n_bins: int, phi: float,
           alpha: float) -> list[float]:
    """RS(r_i) = sum_{j != i} AR(r_j) exp(-alpha D_s(r_i, r_j)) D_c(i, j) (Eqs. 1-3)."""
    deleg = ref_delegation(rgb01, labels, n_bins, phi)
    g = ref_geometry(labels)
    r = len(deleg)
    total = float(labels.size)
    out = []
    for i in range(r):
        s = 0.0
        for j in range(r):
            if j == i:
                continue
            d_c = sum(fp * fq * math.dist(cp, cq) for cp, fp in deleg[i] for cq, fq in deleg[j])
            d_s = math.hypot(g['cx'][i] - g['cx'][j], g['cy'][i] - g['cy'][j])
            s += g['area'][j] / total * math.exp(-alpha * d_s) * d_c
        out.append(s)
    return out


def minmax(v: list[float] | np.ndarray) -> np.ndarray:
    a = np.asarray(v, np.float64)
    return np.zeros_like(a) if a.max() - a.min() <= 1e-12 else (a - a.min()) / (a.max() - a.min())


# --------------------------------------------------------------------------- inputs


def random_labels(seed: int) -> np.ndarray:
    """A background and 3-5 rectangles / discs (some touching the border), ids 0..R-1."""
    rng = np.random.default_rng(seed)
    lab = np.zeros((H, W), np.int64)
    yy, xx = np.mgrid[0:H, 0:W]
    for k in range(1, int(rng.integers(4, 7))):
        if rng.random() < 0.5:
            y0, x0 = int(rng.integers(-3, H - 4)), int(rng.integers(-3, W - 4))
            lab[max(y0, 0):y0 + int(rng.integers(3, 12)),
                max(x0, 0):x0 + int(rng.integers(3, 14))] = k
        else:
            cy, cx, rad = rng.uniform(0, H), rng.uniform(0, W), rng.uniform(2, 7)
            lab[(yy - cy) ** 2 + (xx - cx) ** 2 <= rad ** 2] = k
    _, lab = np.unique(lab, return_inverse=True)
    return lab.reshape(H, W)


def random_colours(labels: np.ndarray, seed: int) -> np.ndarray:
    """RGB in [0, 1]: one base colour per region plus noise (several bins per region)."""
    rng = np.random.default_rng(seed)
    base = rng.uniform(0.1, 0.9, (int(labels.max()) + 1, 3))
    return np.clip(base[labels] + rng.normal(0, 0.06, labels.shape + (3,)), 0.0, 1.0)


# --------------------------------------------------------------------------- the tests


@pytest.mark.parametrize('seed', range(4))
def test_region_stats_match_pixel_loops(seed: int) -> None:
    labels = random_labels(seed)
    st = region_stats(labels)
    g = ref_geometry(labels)
    np.testing.assert_array_equal(st.area, g['area'])
    np.testing.assert_allclose(st.centroid[:, 0], g['cx'], rtol=1e-12)
    np.testing.assert_allclose(st.centroid[:, 1], g['cy'], rtol=1e-12)
    np.testing.assert_array_equal(st.boundary_px, g['border'])
    np.testing.assert_allclose(st.perimeter, g['perimeter'], rtol=1e-12)


@pytest.mark.parametrize('beta', [0.0, 1.5, 4.0])
@pytest.mark.parametrize('seed', range(4))
def test_background_distribution_eqs_4_to_7_match_reference(seed: int, beta: float) -> None:
    labels = random_labels(seed)
    got = background_distribution(region_stats(labels), beta)
    np.testing.assert_allclose(got, ref_bd(labels, beta), rtol=1e-12, atol=1e-15)


def test_eq6_normalisation_region_with_both_maxima_gets_one_minus_e_minus_two() -> None:
    # The paper's own extreme case (Sec. "Parameter settings"): a region with the largest BC
    # and the largest DC of the image has omega_BD = 1 - e^-(1 + 1) ~ 0.865 whatever the image
    # size; without the normalisation by delta_BC, delta_DC it would not.
    labels = np.zeros((H, W), np.int64)
    labels[8:16, 12:20] = 1  # centred square: BC = 0, DC ~ 0
    labels[:, :3] = 2  # left strip: the most border pixels per sqrt(area), the farthest
    st = region_stats(labels)
    bc = st.boundary_px / np.sqrt(st.area)
    dc = np.hypot(st.centroid[:, 0] - 0.5, st.centroid[:, 1] - 0.5)
    assert np.argmax(bc) == np.argmax(dc) == 2
    rd = min(1.0, 4 * np.pi * st.area[2] / st.perimeter[2] ** 2)
    bd = background_distribution(st, beta=1.5)
    assert bd[2] == pytest.approx((1 - math.exp(-2.0)) * math.exp(-1.5 * rd), rel=1e-12)
    # The centred square: BC = 0, so omega_BD = 1 - exp(-DC / delta_DC) exactly.
    rd1 = min(1.0, 4 * np.pi * st.area[1] / st.perimeter[1] ** 2)
    assert st.boundary_px[1] == 0
    assert bd[1] == pytest.approx((1 - math.exp(-dc[1] / dc.max())) * math.exp(-1.5 * rd1),
                                  rel=1e-12)
    # Scaling all distances (a bigger image, same layout) leaves BD unchanged (BC scales with
    # sqrt(area) / border length ratios: both normalised).
    big = np.kron(labels, np.ones((2, 2), np.int64))
    np.testing.assert_allclose(background_distribution(region_stats(big), 1.5)[2],
                               bd[2], rtol=0.02)


@pytest.mark.parametrize('seed', range(3))
def test_color_distance_eq2_matches_reference(seed: int) -> None:
    labels = random_labels(seed)
    rgb = random_colours(labels, seed)
    r = int(labels.max()) + 1
    got = color_distance_matrix(color_delegation(rgb, labels, 8, 0.75, r), r)
    deleg = ref_delegation(rgb, labels, 8, 0.75)
    want = np.array([[sum(fp * fq * math.dist(cp, cq) for cp, fp in deleg[i]
                          for cq, fq in deleg[j]) for j in range(r)] for i in range(r)])
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-14)


@pytest.mark.parametrize('alpha', [0.0, 3.0])
@pytest.mark.parametrize('seed', range(3))
def test_primary_saliency_eqs_1_to_3_match_reference(seed: int, alpha: float) -> None:
    labels = random_labels(seed)
    rgb = random_colours(labels, seed + 10)
    r = int(labels.max()) + 1
    st = region_stats(labels)
    dcm = color_distance_matrix(color_delegation(rgb, labels, 8, 0.75, r), r)
    got = primary_saliency(dcm, st.area / labels.size, st.centroid, alpha)
    np.testing.assert_allclose(got, ref_rs(rgb, labels, 8, 0.75, alpha), rtol=1e-10)


@pytest.mark.parametrize('variant', ['full', 'rs_only', 'bd_only'])
def test_compute_saliency_region_scores_match_reference_on_its_labels(variant: str) -> None:
    # Through the whole paper model (BdConfig.paper(): Eqs. 1-8 only; the default 'rgbd'
    # model adds the depth foreground): given the segmentation it made, RS, BD and the Eq. 8
    # combination (min-max normalised) equal the references.
    rng = np.random.default_rng(7)
    labels0 = random_labels(3)
    rgb = random_colours(labels0, 3)
    bgr = np.ascontiguousarray((rgb[..., ::-1] * 255).round().astype(np.uint8))
    depth = (1.0 + labels0 + rng.uniform(0, 0.01, labels0.shape)).astype(np.float32)
    cfg = BdConfig.paper(variant, seg_min_size=5)
    res = compute_saliency(bgr, depth, cfg)
    labels = res.labels
    assert labels.shape == (H, W) and int(labels.max()) >= 2  # no resizing, several regions
    rgb01 = bgr[..., ::-1].astype(np.float64) / 255.0
    rs = minmax(ref_rs(rgb01, labels, cfg.n_bins, cfg.phi, cfg.alpha))
    bd = minmax(ref_bd(labels, cfg.beta))
    if variant == 'full':
        want = minmax(rs * np.exp(-cfg.gamma * bd))
    elif variant == 'rs_only':
        want = rs
    else:
        want = minmax(np.exp(-cfg.gamma * bd))
    if cfg.use_rs:
        np.testing.assert_allclose(res.rs, rs, atol=1e-6)
    if cfg.use_bd:
        np.testing.assert_allclose(res.bd, bd, atol=1e-6)
    np.testing.assert_allclose(res.region_scores, want, atol=1e-6)
    np.testing.assert_allclose(res.saliency, want[labels], atol=1e-6)
