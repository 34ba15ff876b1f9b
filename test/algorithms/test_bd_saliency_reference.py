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

from sdp_ros.algorithms import bd_saliency
from sdp_ros.algorithms.bd_saliency import (
    BdConfig,
    RegionStats,
    RegionTerms,
    background_distribution,
    boundary_connectivity,
    color_delegation,
    color_distance_matrix,
    combine_terms,
    compute_saliency,
    primary_saliency,
    region_perimeters,
    region_stats,
    roundness,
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


# --------------------------------------------------------------------------- edge cases


def ref_geometry_n(labels: np.ndarray, n_regions: int) -> dict[str, np.ndarray]:
    """:func:`ref_geometry` for ``n_regions`` >= R regions; regions without pixels have area,
    border, perimeter 0 and centroid (0, 0)."""
    full = {k: np.zeros(n_regions) for k in ('area', 'cx', 'cy', 'border', 'perimeter')}
    present = ref_geometry(labels)
    for k in range(int(labels.max()) + 1):
        if present['area'][k] == 0:
            continue
        for key in full:
            full[key][k] = present[key][k]
    return full


def specked_labels(seed: int) -> np.ndarray:
    """:func:`random_labels` plus single-pixel regions in a corner, in the last row and in the
    second column only (the border rules and the ``max(A, 1)`` guards see 1-pixel regions)."""
    lab = random_labels(seed).copy()
    r = int(lab.max()) + 1
    for k, (y, x) in enumerate(((0, 0), (H - 1, W // 2), (H // 2, 1), (H // 3, W // 3))):
        lab[y, x] = r + k
    _, lab = np.unique(lab, return_inverse=True)
    return lab.reshape(H, W)


@pytest.mark.parametrize('seed', range(3))
def test_region_stats_single_pixel_and_empty_regions_match_pixel_loops(seed: int) -> None:
    labels = specked_labels(seed)
    r = int(labels.max()) + 1
    assert np.bincount(labels.ravel()).min() == 1
    for n in (None, r + 2):  # two trailing regions without pixels
        st = region_stats(labels, n)
        g = ref_geometry_n(labels, r if n is None else n)
        np.testing.assert_array_equal(st.area, g['area'])
        np.testing.assert_allclose(st.centroid, np.stack([g['cx'], g['cy']], 1), rtol=1e-12)
        np.testing.assert_array_equal(st.boundary_px, g['border'])
        np.testing.assert_allclose(st.perimeter, g['perimeter'], rtol=1e-12)
        np.testing.assert_allclose(region_perimeters(labels, n), g['perimeter'], rtol=1e-12)
    # BD (Eqs. 4-7) of 1-pixel regions: BC = L_b / sqrt(1) (not sqrt(2)).
    bc = boundary_connectivity(np.array([1.0, 0.0]), np.array([1.0, 1.0]))
    np.testing.assert_array_equal(bc, [1.0, 0.0])
    np.testing.assert_allclose(background_distribution(region_stats(labels), 1.5),
                               ref_bd(labels, 1.5), rtol=1e-12, atol=1e-15)


def test_roundness_eq5_contour_length_zero_and_just_above() -> None:
    # L_c == 0 (a region without pixels) gives rd = 1, also for A == 0; any L_c > 0, however
    # small, uses 4 pi A / L_c^2 (clipped to 1); integer inputs are fine.
    rd = roundness(np.array([0.0, 5.0, 0.01, 0.0]), np.array([0.0, 0.0, 0.5, 0.5]))
    np.testing.assert_allclose(rd, [1.0, 1.0, 4 * math.pi * 0.01 / 0.25, 0.0], rtol=1e-12)
    np.testing.assert_allclose(roundness(np.array([100, 50]), np.array([40, 100])),
                               [4 * math.pi * 100 / 1600, 4 * math.pi * 50 / 10000], rtol=1e-12)


def _stats(area: list[float], centroid: list[tuple[float, float]], border: list[float],
           perimeter: list[float]) -> RegionStats:
    return RegionStats(area=np.array(area), centroid=np.array(centroid),
                       perimeter=np.array(perimeter), boundary_px=np.array(border))


def test_eq6_deltas_are_the_maxima_or_one_when_the_maximum_is_zero() -> None:
    beta = 1.5
    per = [40.0, 40.0]  # rd = 4 pi 100 / 1600
    e_rd = math.exp(-beta * 4 * math.pi * 100 / 1600)
    # No region on the image border (BC = 0 everywhere): delta_BC = 1, omega = 1 - e^-(DC/dDC).
    st = _stats([100.0, 100.0], [(0.5, 0.7), (0.5, 0.6)], [0.0, 0.0], per)
    np.testing.assert_allclose(background_distribution(st, beta),
                               [(1 - math.exp(-1.0)) * e_rd, (1 - math.exp(-0.5)) * e_rd],
                               rtol=1e-12)
    # Every centroid at the centre (DC = 0): delta_DC = 1. A maximum BC below 1 (0.5) is
    # still the delta (not replaced by 1).
    st = _stats([100.0, 100.0], [(0.5, 0.5), (0.5, 0.5)], [5.0, 2.5], per)
    np.testing.assert_allclose(background_distribution(st, beta),
                               [(1 - math.exp(-1.0)) * e_rd, (1 - math.exp(-0.5)) * e_rd],
                               rtol=1e-12)
    # A one-region image: BC > 0, DC = 0.
    one = np.zeros((H, W), np.int64)
    np.testing.assert_allclose(background_distribution(region_stats(one), beta),
                               ref_bd(one, beta), rtol=1e-12)
    assert np.isfinite(background_distribution(region_stats(one), beta)).all()


def test_color_delegation_float32_single_pixel_and_empty_regions() -> None:
    # float32 colour at a bin edge: quantised as its exact value (5/6 - 3e-8 in bin 4 of 6),
    # not as the float32 product (which rounds up to 5.0).
    v = np.float32(5 / 6)
    assert float(v) * 6 < 5 and int(v * np.float32(6)) == 5
    rgb32 = np.full((2, 3, 3), v, np.float32)
    labels = np.array([[0, 0, 0], [0, 0, 1]])
    d32 = color_delegation(rgb32, labels, 6, 0.75)
    d64 = color_delegation(rgb32.astype(np.float64), labels, 6, 0.75)
    assert d32.bin.tolist() == d64.bin.tolist() == [(4 * 6 + 4) * 6 + 4] * 2
    # The 1-pixel region 1: its only colour has frequency 1.
    np.testing.assert_array_equal(d64.region, [0, 1])
    np.testing.assert_allclose(d64.freq, [1.0, 1.0])
    # Regions without pixels (n_regions beyond labels.max() + 1): no delegated colour, zero
    # rows and columns of D_c (Eq. 2), the others as without them.
    rgb = random_colours(specked_labels(0), 0)
    lab = specked_labels(0)
    r = int(lab.max()) + 1
    d = color_delegation(rgb, lab, 8, 0.75, r + 2)
    assert set(d.region.tolist()) == set(range(r))
    dc = color_distance_matrix(d, r + 2)
    assert dc.shape == (r + 2, r + 2) and not dc[r:].any() and not dc[:, r:].any()
    np.testing.assert_allclose(dc[:r, :r], color_distance_matrix(
        color_delegation(rgb, lab, 8, 0.75), r), rtol=1e-12)


def test_color_distance_eq2_more_delegated_colours_than_one_chunk() -> None:
    # phi = 1 and 16 levels per channel on noise: ~1000 delegated colours, more than the 512
    # rows color_distance_matrix takes at a time.
    rng = np.random.default_rng(3)
    labels = np.zeros((32, 40), np.int64)
    labels[:, 25:] = 1
    labels[10:20, 5:15] = 2
    rgb = rng.uniform(0.0, 1.0, (32, 40, 3))
    deleg = color_delegation(rgb, labels, 16, 1.0)
    assert deleg.region.size > 2 * 512
    ref = ref_delegation(rgb, labels, 16, 1.0)
    want = np.array([[sum(fp * fq * math.dist(cp, cq) for cp, fp in ref[i]
                          for cq, fq in ref[j]) for j in range(3)] for i in range(3)])
    np.testing.assert_allclose(color_distance_matrix(deleg, 3), want, rtol=1e-10)


def _terms(rs: list[float], bd: list[float], fg: list[float] | None = None,
           conf: list[float] | None = None) -> RegionTerms:
    n = len(rs)
    lab = np.arange(n).reshape(1, n)
    return RegionTerms(labels=lab, rows=np.arange(1), cols=np.arange(n),
                       stats=region_stats(lab), rs=np.array(rs), bd=np.array(bd),
                       fg=None if fg is None else np.array(fg),
                       fg_conf=None if conf is None else np.array(conf))


def test_combine_terms_eq8_with_partial_depth_confidence() -> None:
    # 'rgbd': P = (1 - w c) RS + w c DF, BD' = BD (1 - g c DF), with c strictly inside (0, 1).
    rs, bdv = np.array([0.9, 0.2, 0.5, 0.0]), np.array([0.1, 0.8, 0.3, 1.0])
    fg, conf = np.array([0.0, 0.9, 0.6, 0.2]), np.array([0.5, 0.25, 0.8, 0.0])
    cfg = BdConfig(fg_weight=0.6, fg_bd_gate=0.4)
    terms = _terms(list(rs), list(bdv), list(fg), list(conf))
    wc = cfg.fg_weight * conf
    p = (1 - wc) * rs + wc * fg
    want = minmax(p * np.exp(-cfg.gamma * bdv * (1 - cfg.fg_bd_gate * conf * fg)))
    np.testing.assert_allclose(combine_terms(terms, cfg), want, atol=1e-6)
    # The paper model ignores a depth foreground even when the terms carry one.
    np.testing.assert_allclose(combine_terms(terms, BdConfig.paper()),
                               minmax(rs * np.exp(-2.5 * bdv)), atol=1e-6)
    assert combine_terms(_terms(list(rs), list(bdv), None, list(conf)), cfg) == \
        pytest.approx(minmax(rs * np.exp(-cfg.gamma * bdv)), abs=1e-6)


@pytest.mark.parametrize('rs, want', [
    ([0.5, 0.5, 0.5], [0.0, 0.0, 0.0]),        # constant (not 0): all 0
    ([0.7], [0.0]),                            # one region
    ([1e-12, 0.0], [0.0, 0.0]),                # spread at the 1e-12 tolerance: constant
    ([2e-12, 0.0], [1.0, 0.0]),                # just above: normalised
])
def test_combine_terms_min_max_normalisation_of_constant_scores(rs: list[float],
                                                                want: list[float]) -> None:
    got = combine_terms(_terms(rs, [0.0] * len(rs)), BdConfig.paper('rs_only'))
    assert got.shape == (len(rs),) and got.dtype == np.float32
    np.testing.assert_array_equal(got, np.array(want, np.float32))


# --------------------------------------------------------------------------- attention order


def ref_attention(full: np.ndarray, score: np.ndarray, cfg: BdConfig
                  ) -> list[tuple[int, int, float, float, tuple[int, int, int, int]]]:
    """(label, area, cx, cy, bbox) of the foci: regions of at least min_region_area_frac of
    the image (and 1 px) with a score >= min_saliency, by descending score (ties: label),
    at most max_foci; centroid and box in full-resolution pixels."""
    h, w = full.shape
    min_area = max(1.0, cfg.min_region_area_frac * h * w)
    cand = []
    for k in range(score.size):
        ys, xs = np.nonzero(full == k)
        if xs.size >= min_area and score[k] >= cfg.min_saliency:
            cand.append((-float(score[k]), k, ys, xs))
    out = []
    for _, k, ys, xs in sorted(cand, key=lambda c: (c[0], c[1]))[:cfg.max_foci]:
        box = (int(xs.min()), int(ys.min()), int(xs.max() - xs.min() + 1),
               int(ys.max() - ys.min() + 1))
        out.append((k, int(xs.size), float(xs.mean()), float(ys.mean()), box))
    return out


def _upsampling(h: int, w: int, wh: int, ww: int) -> tuple[np.ndarray, np.ndarray]:
    """The rows / cols maps of :class:`RegionTerms` (nearest, as region_terms builds them)."""
    rows = np.minimum(((np.arange(h) + 0.5) * wh / h).astype(np.intp), wh - 1)
    cols = np.minimum(((np.arange(w) + 0.5) * ww / w).astype(np.intp), ww - 1)
    return rows, cols


def _foci(labels: np.ndarray, rows: np.ndarray, cols: np.ndarray, score: np.ndarray,
          cfg: BdConfig) -> list[tuple[int, int, float, float, tuple[int, int, int, int]]]:
    got = bd_saliency._attention(labels, rows, cols, score, cfg)
    assert [f.rank for f in got] == list(range(1, len(got) + 1))
    for f in got:
        assert f.score == float(score[f.label])
    return [(f.label, f.area_px, *f.centroid_xy, f.bbox_xywh) for f in got]


def _check_foci(got: list, want: list) -> None:
    assert [g[0] for g in got] == [x[0] for x in want]
    for g, x in zip(got, want, strict=True):
        assert g[1] == x[1] and g[4] == x[4], (g, x)
        assert g[2:4] == pytest.approx(x[2:4], rel=1e-12)


@pytest.mark.parametrize('seed', range(4))
def test_attention_order_matches_full_resolution_reference(seed: int) -> None:
    # Working-resolution labels upsampled (nearest) to a full size that is not a multiple:
    # area, centroid and box are those of the full-resolution region.
    rng = np.random.default_rng(seed)
    labels = specked_labels(seed)
    r = int(labels.max()) + 1
    h, w = 24 * 3 + 5, 32 * 3 - 7
    rows, cols = _upsampling(h, w, H, W)
    full = labels[rows[:, None], cols[None, :]]
    score = rng.uniform(0.0, 1.0, r)
    score[rng.integers(r)] = 1.0
    for cfg in (BdConfig(), BdConfig(min_region_area_frac=0.0, min_saliency=0.0),
                BdConfig(min_region_area_frac=0.01, min_saliency=0.5, max_foci=3)):
        _check_foci(_foci(labels, rows, cols, score, cfg), ref_attention(full, score, cfg))
    # Without downsampling (the maps are the identity).
    rows1, cols1 = _upsampling(H, W, H, W)
    cfg = BdConfig(min_region_area_frac=0.0, min_saliency=0.0, max_foci=100)
    _check_foci(_foci(labels, rows1, cols1, score, cfg), ref_attention(labels, score, cfg))


def test_attention_gates_at_just_below_and_above_their_thresholds() -> None:
    # Regions of 9, 10 and 11 px in a 20 x 25 image (500 px) and min_region_area_frac 0.02:
    # the minimum area is exactly 10 px.
    labels = np.zeros((20, 25), np.int64)
    for k, n in ((1, 9), (2, 10), (3, 11)):
        labels[2 * k, :n] = k
    rows, cols = _upsampling(20, 25, 20, 25)
    s = np.array([0.9, 0.8, 0.7, 0.6])

    def got(score: np.ndarray = s, **kw: float) -> list[int]:
        cfg = BdConfig(**{'min_saliency': 0.0, **kw})  # type: ignore[arg-type]
        want = [x[0] for x in ref_attention(labels, score, cfg)]
        out = [f.label for f in bd_saliency._attention(labels, rows, cols, score, cfg)]
        assert out == want, (kw, out, want)
        return out
    assert got(min_region_area_frac=0.02) == [0, 2, 3]      # 10 px in, 9 px out
    assert got(min_region_area_frac=0.022) == [0, 3]        # 11 px needed
    assert got(min_region_area_frac=0.018) == [0, 1, 2, 3]  # 9 px needed
    assert got(min_region_area_frac=0.0208) == [0, 3]       # 10.4 px: 10 px are too few
    # A 1-px region enters when the area gate is off (minimum 1 px) and has its exact centre.
    labels[19, 24] = 4
    s5 = np.array([0.9, 0.8, 0.7, 0.6, 1.0])
    assert got(s5, min_region_area_frac=0.0) == [4, 0, 1, 2, 3]
    (first,) = bd_saliency._attention(labels, rows, cols, s5, BdConfig(
        min_region_area_frac=0.0, max_foci=1))
    assert (first.label, first.area_px, first.centroid_xy, first.bbox_xywh) == \
        (4, 1, (24.0, 19.0), (24, 19, 1, 1))
    labels[19, 24] = 0
    # min_saliency: a score exactly at the threshold enters, one ulp below does not.
    at = np.array([0.9, np.nextafter(0.3, 0.0), 0.3, 0.31])
    assert got(at, min_saliency=0.3) == [0, 3, 2]
    # max_foci 0, 1, 2.
    assert got(max_foci=0) == []
    assert got(max_foci=1) == [0]
    assert got(max_foci=2) == [0, 1]


def test_attention_equal_scores_keep_label_order() -> None:
    # 40 regions of one score: the order is by label (a stable sort), also beyond the small
    # arrays numpy sorts by insertion.
    labels = np.repeat(np.arange(40), 6).reshape(12, 20)
    rows, cols = _upsampling(12, 20, 12, 20)
    rng = np.random.default_rng(0)
    score = np.full(40, 0.5)
    score[rng.choice(40, 10, replace=False)] = 0.8
    cfg = BdConfig(min_region_area_frac=0.0, max_foci=40)
    got = [f.label for f in bd_saliency._attention(labels, rows, cols, score, cfg)]
    assert got == [x[0] for x in ref_attention(labels, score, cfg)]
    assert got == sorted(range(40), key=lambda k: (-score[k], k))
