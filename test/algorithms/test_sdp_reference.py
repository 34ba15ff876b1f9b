"""Brute-force references and exact boundaries for the SDP core (sdp_ros.algorithms.sdp, sdp_*).

Each reference is written from the documented rule (paper Sec. III / the docstrings), as
plainly as possible and independently of the fast implementation, and compared on random
inputs; thresholds are checked at, just below and just above their values. These tests are
what ``python tools/mutation.py sdp`` runs besides ``test_sdp.py`` (docs/results/mutation.md).
"""
from __future__ import annotations

import numpy as np
import pytest

from sdp_ros.algorithms import sdp as sdp_mod
from sdp_ros.algorithms.sdp import (
    bounding_roi,
    downscale_depth,
    run_sdp,
    salient_depth_partitioning,
    subpartition,
)
from sdp_ros.algorithms.sdp_config import SdpConfig, auto_gamma
from sdp_ros.algorithms.sdp_invalid_depth import prepare_depth
from sdp_ros.algorithms.sdp_support import support_bottom


# ------------------------------------------------------------------------------------------
# Configuration and gamma
# ------------------------------------------------------------------------------------------
def test_auto_gamma_rounds_half_up_at_the_boundaries():
    # gamma = max(1, round_half_up(width / 320))
    for width, gamma in ((1, 1), (159, 1), (160, 1), (479, 1), (480, 2), (799, 2), (800, 3),
                         (1279, 4), (1440, 5), (2240, 7)):
        assert auto_gamma(width) == gamma, width
    assert SdpConfig(gamma=3).gamma_for(1280) == 3
    with pytest.raises(ValueError):
        auto_gamma(-5)


@pytest.mark.parametrize('kwargs', [
    {'gamma': 1}, {'gamma': np.int64(2)}, {'rho': 0}, {'rho': 24}, {'patch_size': 1, 'rho': 0},
    {'patch_size': 1024, 'rho': 5}, {'far_hole_size': 1}, {'far_hole_size': 1024},
    {'border_band_frac': 0.0}, {'border_band_frac': 0.5}, {'border_band_frac': 0},
    {'margin_px': 0}, {'support_search_px': 0}, {'min_height_px': 1, 'min_width_px': 1},
    {'min_depth_m': 1e-6}, {'max_depth_m': 0.30001},
])
def test_config_accepts_the_documented_limits(kwargs):
    cfg = SdpConfig(**kwargs)
    for k, v in kwargs.items():
        assert getattr(cfg, k) == v


@pytest.mark.parametrize('kwargs', [
    {'patch_size': 1025}, {'patch_size': 5.0}, {'rho': 5, 'patch_size': 2},
    {'far_hole_size': 0}, {'far_hole_size': 1025}, {'far_hole_size': 4.0},
    {'border_band_frac': 0.5000001}, {'border_band_frac': '0.2'}, {'edge_threshold_m': -0.01},
    {'edge_threshold_m': float('inf')}, {'min_depth_m': float('nan')},
    {'min_depth_m': float('inf')}, {'max_depth_m': 0.3}, {'max_depth_m': float('nan')},
    {'margin_px': 1.0}, {'min_height_px': True}, {'gamma': -1}, {'recursive_split': None},
    {'eq1_shifted_grid': 0},
])
def test_config_refuses_just_beyond_the_limits(kwargs):
    with pytest.raises(ValueError):
        SdpConfig(**kwargs)


def test_config_error_messages_name_the_field():
    for kwargs, name in (({'gamma': 0}, 'gamma'), ({'edge_mode': 'x'}, 'edge_mode'),
                         ({'rho': 99}, 'rho'), ({'far_hole_size': 0}, 'far_hole_size'),
                         ({'nan_policy': 'x'}, 'nan_policy'), ({'roi_mode': 'x'}, 'roi_mode'),
                         ({'margin_px': -1}, 'margin_px'), ({'min_width_px': 0}, 'min_width_px'),
                         ({'border_band_frac': 1.0}, 'border_band_frac'),
                         ({'recursive_split': 1}, 'recursive_split'),
                         ({'patch_size': 0}, 'patch_size'), ({'min_depth_m': 0}, 'min_depth_m'),
                         ({'max_depth_m': 0.1}, 'max_depth_m'),
                         ({'edge_threshold_m': 0}, 'edge_threshold_m')):
        with pytest.raises(ValueError, match=name):
            SdpConfig(**kwargs)


# ------------------------------------------------------------------------------------------
# Sec. III-A: downscaling
# ------------------------------------------------------------------------------------------
def test_downscale_is_the_top_left_sample_of_every_block_any_shape():
    rng = np.random.default_rng(20)
    for shape, gammas in (((7, 9), (1, 2, 3, 4, 5, 8, 9, 10)), ((1, 1), (1, 3)),
                          ((5, 1), (1, 2, 4)), ((13, 17), (3, 4, 6)), ((720, 1280), (4,))):
        d = rng.random(shape)  # float64 input: float32 output
        for g in gammas:
            ref = np.array([[d[i, j] for j in range(0, shape[1], g)]
                            for i in range(0, shape[0], g)], dtype=np.float32)
            got = downscale_depth(d, g)
            np.testing.assert_array_equal(got, ref)
            assert got.dtype == np.float32 and got.flags['C_CONTIGUOUS']
    with pytest.raises(ValueError):
        downscale_depth(np.zeros((2, 2, 2)), 2)
    with pytest.raises(ValueError):
        downscale_depth(np.zeros((4, 4)), True)


# ------------------------------------------------------------------------------------------
# Invalid depth: push-pull inpainting against a float64 reference
# ------------------------------------------------------------------------------------------
def _area_half(a: np.ndarray) -> np.ndarray:
    """2 x 2 block means (``cv2.INTER_AREA`` at exactly half size; even sides, a side of 1
    stays 1)."""
    if a.shape[0] > 1:
        a = 0.5 * (a[0::2] + a[1::2])
    if a.shape[1] > 1:
        a = 0.5 * (a[:, 0::2] + a[:, 1::2])
    return a


def _bilinear(a: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Half-pixel-centred bilinear resize with replicated borders (``cv2.INTER_LINEAR``)."""
    def axis(n_src: int, n_dst: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s = (np.arange(n_dst) + 0.5) * (n_src / n_dst) - 0.5
        s = np.clip(s, 0, n_src - 1)
        i0 = np.floor(s).astype(int)
        i1 = np.minimum(i0 + 1, n_src - 1)
        return i0, i1, s - i0

    r0, r1, fr = axis(a.shape[0], shape[0])
    c0, c1, fc = axis(a.shape[1], shape[1])
    top = a[r0][:, c0] * (1 - fc) + a[r0][:, c1] * fc
    bot = a[r1][:, c0] * (1 - fc) + a[r1][:, c1] * fc
    return top * (1 - fr)[:, None] + bot * fr[:, None]


def _push_pull_reference(z: np.ndarray, unknown: np.ndarray) -> np.ndarray:
    """The documented push-pull: area-average pyramid of ``valid * z`` and ``valid`` until
    every coarse pixel sees valid data (or 1 x 1); pull ``zw + (1 - w) * up(coarser)``;
    holes take the up-sampled finest estimate. Sides must be powers of two."""
    w = (~unknown).astype(np.float64)
    zw = np.where(unknown, 0.0, z.astype(np.float64))
    levels = []
    while True:
        zw, w = _area_half(zw), _area_half(w)
        levels.append((zw, w))
        if (w > 0).all() or w.shape == (1, 1):
            break
    zw_l, w_l = levels[-1]
    val = zw_l / np.maximum(w_l, 1e-12)
    for zw_l, w_l in reversed(levels[:-1]):
        val = zw_l + (1 - w_l) * _bilinear(val, w_l.shape)
    out = z.astype(np.float64).copy()
    up = _bilinear(val, z.shape)
    out[unknown] = up[unknown]
    return out


@pytest.mark.parametrize('shape', [(32, 64), (64, 32), (16, 16), (2, 8)])
def test_push_pull_inpainting_matches_reference(shape):
    rng = np.random.default_rng(sum(shape))
    cfg = SdpConfig(nan_policy='inpaint', border_band_frac=0.0)
    for trial in range(4):
        z = rng.uniform(1.0, 5.0, shape).astype(np.float32)
        unknown = rng.random(shape) < (0.2, 0.5, 0.8, 0.95)[trial]
        h, w = shape
        unknown[h // 4:h // 2, w // 4:3 * w // 4] = True  # a large hole
        unknown.flat[rng.integers(0, z.size)] = False  # at least one valid pixel
        zin = z.copy()
        zin[unknown] = np.nan
        out = prepare_depth(zin, cfg)
        assert out is not None and out.dtype == np.float32
        np.testing.assert_array_equal(out[~unknown], z[~unknown])  # valid pixels exact
        np.testing.assert_allclose(out, _push_pull_reference(z, unknown), rtol=0, atol=2e-5)
        # a convex blend of the valid depths
        assert out.min() >= z[~unknown].min() - 1e-5 and out.max() <= z[~unknown].max() + 1e-5


def test_push_pull_single_valid_pixel_fills_everything_with_it():
    for shape in ((16, 32), (15, 33), (1, 7), (9, 1)):
        z = np.full(shape, np.nan, np.float32)
        z[shape[0] - 1, 0] = 2.75
        out = prepare_depth(z, SdpConfig(nan_policy='inpaint', border_band_frac=0.0))
        assert out is not None
        np.testing.assert_allclose(out, 2.75, rtol=0, atol=1e-6)


# ------------------------------------------------------------------------------------------
# Invalid depth: 'hybrid' far regions against a brute-force opening
# ------------------------------------------------------------------------------------------
def _far_reference(unknown: np.ndarray, k: int) -> np.ndarray:
    """The opening of ``unknown`` by the k x k square, restricted to ``unknown``: every pixel
    of some k x k window (clipped to the image, as replicated borders make it) that is
    entirely unknown. Erosion over the window ``[p - a, p - a + k)`` (anchor ``a = k // 2``),
    dilation over the reflected window ``[p - (k - 1 - a), p + a]``."""
    h, w = unknown.shape
    a = k // 2
    b = k - 1 - a

    def ranges(n: int, lo_off: int) -> tuple[np.ndarray, np.ndarray]:
        lo = np.arange(n) - lo_off
        return np.clip(lo, 0, n), np.clip(lo + k, 0, n)

    def window_sums(m: np.ndarray, off: int) -> tuple[np.ndarray, np.ndarray]:
        (r_lo, r_hi), (c_lo, c_hi) = ranges(h, off), ranges(w, off)
        s = np.zeros((h + 1, w + 1), np.int64)
        s[1:, 1:] = m.astype(np.int64).cumsum(0).cumsum(1)
        area = (r_hi - r_lo)[:, None] * (c_hi - c_lo)[None, :]
        return (s[r_hi][:, c_hi] - s[r_lo][:, c_hi] - s[r_hi][:, c_lo] + s[r_lo][:, c_lo]), area

    sums, area = window_sums(unknown, a)
    ero = sums == area
    dil = window_sums(ero, b)[0] > 0
    return dil & unknown


@pytest.mark.parametrize('shape', [(24, 32), (26, 30), (25, 31), (8, 40)])
def test_hybrid_far_regions_match_brute_force_opening(shape):
    rng = np.random.default_rng(shape[0] * 100 + shape[1])
    for trial in range(3):
        unknown = rng.random(shape) < 0.15
        for _ in range(4):  # rectangular holes of all sizes
            hh, ww = rng.integers(1, 12, 2)
            r, c = rng.integers(0, shape[0]), rng.integers(0, shape[1])
            unknown[r:r + hh, c:c + ww] = True
        if trial == 2:
            unknown[:, :] = False
            unknown[2:10, 3:11] = True  # exactly 8 x 8
        z = rng.uniform(1.0, 5.0, shape).astype(np.float32)
        z[unknown] = np.nan
        for k in (1, 2, 3, 4, 5, 7, 8, 9, 13):
            cfg = SdpConfig(far_hole_size=k, border_band_frac=0.0, max_depth_m=20.0)
            out = prepare_depth(z, cfg)
            ref = _far_reference(unknown, k)
            if ref.all():
                assert out is None or (out == 20.0).all()
                continue
            assert out is not None
            np.testing.assert_array_equal(out == 20.0, ref, err_msg=f'k={k} trial={trial}')
            np.testing.assert_array_equal(out[~unknown], z[~unknown])


def _square_hole(k: int, side: int) -> np.ndarray:
    n = 4 * k
    z = np.full((n, n), 3.0, np.float32)
    z[k:k + side, k:2 * k] = np.nan  # side x k hole, away from the borders
    out = prepare_depth(z, SdpConfig(far_hole_size=k, border_band_frac=0.0))
    assert out is not None
    return out[k:k + side, k:2 * k]


@pytest.mark.parametrize('k', [1, 3, 5, 9])
def test_hybrid_square_of_exactly_far_hole_size_is_far_one_less_is_inpainted(k):
    assert (_square_hole(k, k) == 20.0).all()
    if k > 1:
        np.testing.assert_allclose(_square_hole(k, k - 1), 3.0, atol=1e-5)


@pytest.mark.parametrize('k', [2, 4, 32])
def test_hybrid_even_far_hole_size_makes_the_whole_square_far(k):
    """Even k (the default is 32): the dilation takes the reflected square, so the whole
    k x k hole is far, and one pixel less is inpainted."""
    assert (_square_hole(k, k) == 20.0).all()
    np.testing.assert_allclose(_square_hole(k, k - 1), 3.0, atol=1e-5)


# ------------------------------------------------------------------------------------------
# Invalid depth: clamping
# ------------------------------------------------------------------------------------------
def test_range_clamp_at_and_beyond_the_limits():
    cfg = SdpConfig(min_depth_m=0.5, max_depth_m=10.0, border_band_frac=0.0)
    z = np.full((8, 8), 3.0, np.float32)
    z[0, :6] = [0.5, 0.49, 10.0, 10.01, np.inf, -np.inf]
    out = prepare_depth(z, cfg)
    assert out is not None
    np.testing.assert_array_equal(out[0, :6], np.float32([0.5, 0.5, 10.0, 10.0, 10.0, 0.5]))
    np.testing.assert_array_equal(out[1:], 3.0)
    # -inf only: "too close" everywhere is valid (near), not "nothing usable"
    near = prepare_depth(np.full((4, 4), -np.inf, np.float32), cfg)
    assert near is not None and (near == 0.5).all()
    assert prepare_depth(np.zeros((4, 4), np.float32), cfg) is None
    assert prepare_depth(np.zeros((0, 4), np.float32), cfg) is None


# ------------------------------------------------------------------------------------------
# Border band: the 60 % share, the 1 px + 10 % fit, the slab width, the 95 % strip
# ------------------------------------------------------------------------------------------
def _band_map(n_fit: int, n_rows: int = 50, width: int = 200, run: int = 10,
              z_beside: float = 2.0, odd_z: float | None = None, side: str = 'left'
              ) -> np.ndarray:
    """Rows 0..n_fit-1: an unknown run of ``run`` px next to depth ``z_beside`` (w Z = 20);
    the next row (if ``odd_z``): the same run next to ``odd_z``; other rows: no run."""
    z = np.full((n_rows, width), 6.0, np.float32)
    z[:, run:run + 20] = z_beside
    z[:n_fit, :run] = np.nan
    if odd_z is not None:
        z[n_fit, :run] = np.nan
        z[n_fit, run:run + 20] = odd_z
    return np.ascontiguousarray(z[:, ::-1]) if side == 'right' else z


def _band(z: np.ndarray, **kw: object) -> np.ndarray | None:
    return run_sdp(z, SdpConfig(gamma=1, nan_policy='far', **kw)).band  # type: ignore[arg-type]


@pytest.mark.parametrize('side', ['left', 'right'])
def test_band_needs_sixty_percent_of_the_rows(side):
    # 50 rows with data: need = 0.6 * 50 = 30 rows whose run fits w = F / Z
    band = _band(_band_map(30, side=side))
    assert band is not None and band.sum() == 30 * 10
    col = slice(0, 10) if side == 'left' else slice(190, 200)
    assert band[:30, col].all() and not band[30:].any()
    assert _band(_band_map(29, side=side)) is None


def test_band_fit_tolerance_is_one_pixel_plus_ten_percent():
    # 29 exact rows (10 px at 2 m: F = 20) + one row of 10 px at Z: |10 - 20 / Z| <= 1 + 1
    assert _band(_band_map(29, odd_z=2.5)) is not None  # 20 / 2.5 = 8: deviation exactly 2
    assert _band(_band_map(29, odd_z=20 / 12)) is not None  # 12: deviation 2 (float32 Z)
    assert _band(_band_map(29, odd_z=2.6)) is None  # 7.7: deviation 2.3
    assert _band(_band_map(29, odd_z=1.6)) is None  # 12.5: deviation 2.5


def test_band_fills_with_the_first_valid_depth_and_makes_no_edge():
    z = _band_map(50)
    dbg = run_sdp(z, SdpConfig(gamma=1, nan_policy='far'))
    assert dbg.band is not None and dbg.band[:, :10].all() and dbg.band.sum() == 500
    np.testing.assert_array_equal(dbg.depth_small[:, :10], 2.0)
    assert not dbg.edges[:, :10].any()
    without = run_sdp(z, SdpConfig(gamma=1, nan_policy='far', border_band_frac=0.0))
    assert without.band is None and without.edges[:, 9:11].any()


def test_band_wider_than_the_slab_is_not_a_band():
    # width 200, frac 0.2: slab m = 41 px, runs up to 40 px can be a band
    for run, is_band in ((40, True), (41, False)):
        z = _band_map(50, run=run, z_beside=20 / run)
        band = _band(z)
        assert (band is not None) == is_band, run
        if is_band:
            assert band[:, :run].all() and not band[:, run:].any()
    assert _band(_band_map(50, run=10), border_band_frac=0.04) is None  # m = 9 <= 10
    assert _band(_band_map(50, run=8), border_band_frac=0.04) is not None


def test_strip_rule_needs_ninety_five_percent_of_the_rows():
    # Leading columns unknown in >= 95 % of the rows with data are a band even when the runs
    # do not follow F / Z (a Kinect-like strip): 40 rows, 38 = 95 % have the strip.
    z = np.full((40, 120), 4.0, np.float32)
    z[:, 6:30] = np.linspace(1.0, 5.0, 40)[:, None]  # depth beside varies: no F / Z fit
    z[:, :6] = np.nan
    z[38:, :6] = 4.0
    band = _band(z)
    assert band is not None and band[:38, :6].all() and not band[38:].any()
    z[37, :6] = 4.0  # 37 of 40 = 92.5 %
    assert _band(z) is None


def test_rows_without_data_do_not_count_for_the_band():
    z = _band_map(30, n_rows=60)
    z[50:, :] = np.nan  # 10 rows without any data: 50 rows with data, 30 of them fit
    band = _band(z)
    assert band is not None and band[:30, :10].all() and not band[30:50].any()
    z[:30, :10] = 2.0  # no run left: no band
    assert _band(z) is None


# ------------------------------------------------------------------------------------------
# Eq. 2 and Algorithm 1
# ------------------------------------------------------------------------------------------
def test_eq2_matches_brute_force_on_random_masks():
    rng = np.random.default_rng(21)
    for shape in ((1, 1), (3, 50), (40, 2), (31, 37)):
        for dens in (0.0, 0.002, 0.05, 1.0):
            m = rng.random(shape) < dens
            rows, cols = np.nonzero(m)
            ref = None if rows.size == 0 else (rows.min(), rows.max() + 1, cols.min(),
                                               cols.max() + 1)
            for mask in (m, m.astype(np.uint8) * 7, m.astype(np.float32), m[:, ::-1][:, ::-1]):
                assert bounding_roi(mask) == ref
    with pytest.raises(ValueError):
        bounding_roi(np.zeros(5, bool))
    assert bounding_roi(np.zeros((0, 4), bool)) is None


def _sweep_reference(p: list[bool], T: float) -> list[tuple[int, int]]:
    """Algorithm 1's intent, literally: walk the profile, a run of more than T empty entries
    between occupied ones closes a part."""
    parts: list[tuple[int, int]] = []
    start = last = None
    empty = 0
    for i, occ in enumerate(p):
        if occ:
            if start is None:
                start = i
            elif empty > T:
                parts.append((start, last + 1))
                start = i
            last, empty = i, 0
        else:
            empty += 1
    if start is not None:
        parts.append((start, last + 1))
    return parts


def test_alg1_sweep_matches_reference_on_random_profiles():
    rng = np.random.default_rng(22)
    for _ in range(300):
        n = int(rng.integers(0, 60))
        p = (rng.random(n) < rng.uniform(0.05, 0.9)).tolist()
        for T in (0, 0.5, 1, 2, 3.99, 4, 7.5, 16):
            assert subpartition(p, T) == _sweep_reference(p, T), (p, T)
    with pytest.raises(ValueError):
        subpartition([True], -1)


def _xy_parts(mask: np.ndarray, cfg: SdpConfig) -> list[tuple[tuple, tuple]]:
    g = 1
    roi = bounding_roi(mask)
    assert roi is not None
    h, w = mask.shape
    return sdp_mod._xy_cut(mask.view(np.uint8), roi, cfg.min_height_px / g,
                           cfg.min_width_px / g, g, (h, w), cfg.recursive_split)


def _gaps(profile: np.ndarray, T: float) -> int:
    return len(_sweep_reference(profile.tolist(), T)) - 1


@pytest.mark.parametrize('recursive', [True, False])
def test_xy_cut_parts_are_tight_disjoint_and_cover_every_edge_pixel(recursive):
    rng = np.random.default_rng(23 + recursive)
    cfg = SdpConfig(min_height_px=4, min_width_px=3, recursive_split=recursive)
    for _ in range(40):
        m = np.zeros((60, 80), bool)
        for _ in range(rng.integers(1, 7)):
            r, c = rng.integers(0, 55), rng.integers(0, 75)
            m[r:r + rng.integers(1, 15), c:c + rng.integers(1, 15)] = rng.random() < 0.9
        m[rng.integers(0, 60), rng.integers(0, 80)] = True
        parts = _xy_parts(m, cfg)
        covered = np.zeros_like(m, dtype=int)
        cells = np.zeros_like(m, dtype=int)
        for (r0, r1, c0, c1), (y0, y1, x0, x1) in parts:
            sub = m[r0:r1, c0:c1]
            assert bounding_roi(sub) == (0, r1 - r0, 0, c1 - c0)  # tight (Eq. 2 on the part)
            covered[r0:r1, c0:c1] += 1
            cells[y0:y1, x0:x1] += 1
            assert y0 <= r0 and r1 <= y1 and x0 <= c0 and c1 <= x1  # the part is in its cell
            if recursive:  # stable: no sweep splits a final part
                assert _gaps(sub.any(axis=0), cfg.min_width_px) == 0
                assert _gaps(sub.any(axis=1), cfg.min_height_px) == 0
        assert covered.max() == 1 and (covered[m] == 1).all()  # disjoint, every pixel
        assert (cells == 1).all()  # the cells tile the image


def test_xy_cut_single_pass_is_one_column_then_one_row_sweep():
    # Columns: A | B. Rows: A splits in two, B in top + lower. Only a second column sweep
    # (recursive) splits B's lower part, whose column gap the top part hides.
    m = np.zeros((60, 60), bool)
    m[0:10, 0:10] = m[30:40, 0:10] = True  # A
    m[0:10, 30:52] = True  # B top
    m[20:25, 30:40] = m[20:25, 50:52] = True  # B lower, column gap 40..49
    cfg = dict(min_height_px=5, min_width_px=5)
    one = [p for p, _ in _xy_parts(m, SdpConfig(recursive_split=False, **cfg))]
    rec = [p for p, _ in _xy_parts(m, SdpConfig(recursive_split=True, **cfg))]
    assert sorted(one) == [(0, 10, 0, 10), (0, 10, 30, 52), (20, 25, 30, 52), (30, 40, 0, 10)]
    assert sorted(rec) == [(0, 10, 0, 10), (0, 10, 30, 52), (20, 25, 30, 40), (20, 25, 50, 52),
                           (30, 40, 0, 10)]


def test_xy_cut_cell_borders_lie_in_the_middle_of_the_gaps():
    m = np.zeros((40, 100), bool)
    m[5:30, 10:20] = True
    m[5:30, 41:50] = True  # column gap 20..40 (21 empty), middle at 30.5
    m[5:30, 90:94] = True  # gap 50..89, middle 70
    for g in (1, 4):
        parts = sdp_mod._xy_cut(m.view(np.uint8), (5, 30, 10, 94), 4.0, 4.0, g,
                                (40 * g, 100 * g), True)
        cells = sorted(c for _, c in parts)
        assert [c[2] for c in cells] == [0, int(round(30.5 * g)), 70 * g]
        assert [c[3] for c in cells] == [int(round(30.5 * g)), 70 * g, 100 * g]
        assert all(c[0] == 0 and c[1] == 40 * g for c in cells)


def test_alg1_threshold_is_min_size_over_gamma():
    # Two boxes with a column gap of ``gap`` downscaled px: split iff gap > T, with
    # T = min_width_px / gamma (gamma 4): 4 gap - 1 splits, 4 gap does not.
    d = np.full((720, 1280), 8.0, np.float32)
    d[200:500, 400:480] = 3.0
    d[200:500, 620:700] = 3.0
    paper = SdpConfig.paper(eq1_shifted_grid=True)  # the box sides lie on patch borders
    cols = run_sdp(d, paper).filtered.any(axis=0).nonzero()[0]
    gap = int(np.diff(cols).max()) - 1
    assert 30 <= gap <= 36
    for min_w, n in ((4 * gap - 1, 2), (4 * gap, 1), (4 * gap + 1, 1)):
        dbg = run_sdp(d, SdpConfig.paper(eq1_shifted_grid=True, min_width_px=min_w,
                                           min_height_px=64))
        assert len(dbg.parts_small) + len(dbg.dropped_small) == n, (min_w, gap)


# ------------------------------------------------------------------------------------------
# Minimum size, margin and the support extension
# ------------------------------------------------------------------------------------------
def test_min_size_is_inclusive_at_the_detector_size():
    # A paper-mode ROI of exactly h x w is kept when min = (h, w), dropped at (h + 1, w) or
    # (h, w + 1).
    d = np.full((720, 1280), 8.0, np.float32)
    d[206:466, 406:526] = 3.0  # sides inside Eq. 1 patches (not on their borders)
    (x, y, w, h), = salient_depth_partitioning(d, SdpConfig.paper(min_height_px=32,
                                                                    min_width_px=16))
    for mh, mw, n in ((h, w, 1), (h + 1, w, 0), (h, w + 1, 0), (h - 1, w - 1, 1)):
        rois = salient_depth_partitioning(d, SdpConfig.paper(min_height_px=mh, min_width_px=mw))
        assert len(rois) == n, (mh, mw)
        if n:
            assert rois[0] == (x, y, w, h)


def test_margin_and_sampling_pad_exact_values():
    d = np.full((720, 1280), 8.0, np.float32)
    d[206:466, 406:526] = 3.0
    small = dict(min_height_px=32, min_width_px=16)
    dbg = run_sdp(d, SdpConfig.paper(**small))
    (r0, r1, c0, c1), = dbg.parts_small
    assert dbg.rois == [(c0 * 4, r0 * 4, (c1 - c0) * 4, (r1 - r0) * 4)]  # paper: no pad
    for m in (0, 3, 16):
        (x, y, w, h), = salient_depth_partitioning(d, SdpConfig.paper(margin_px=m, **small))
        assert (x, y, w, h) == (c0 * 4 - m, r0 * 4 - m, (c1 - c0) * 4 + 2 * m,
                                (r1 - r0) * 4 + 2 * m)
    # support mode pads gamma - 1 above and left (the sampling step); nothing nearer below
    sup = run_sdp(d, SdpConfig(border_band_frac=0.0, margin_px_per_m=0.0, **small))
    (sr0, sr1, sc0, sc1), = sup.parts_small
    assert sup.support_rows == [0]
    assert sup.rois == [(sc0 * 4 - 3, sr0 * 4 - 3, (sc1 - sc0) * 4 + 3, (sr1 - sr0) * 4 + 3)]
    # clipped at the image borders
    edge = np.full((720, 1280), 8.0, np.float32)
    edge[0:306, 0:106] = 3.0
    (x, y, w, h), = salient_depth_partitioning(edge, SdpConfig.paper(margin_px=40, **small))
    assert (x, y) == (0, 0) and (w, h) == (28 * 4 + 40, 78 * 4 + 40)


def test_support_bottom_tolerance_is_strict_and_search_window_exact():
    q = np.full((30, 20), 0.25, np.float32)  # wall
    q[5:15, 5:15] = 0.5  # object
    filt = np.zeros(q.shape, bool)
    filt[5:15, 5] = filt[5:15, 14] = True
    part = (5, 15, 5, 15)
    q[20, 5:15] = 0.75  # support row 20: exactly tol = 0.25 nearer than the object
    assert support_bottom(q, filt, part, 0.25, 20) == 15  # not strictly nearer
    assert support_bottom(q, filt, part, 0.2490, 20) == 21
    q[20, 9] = 0.8  # one column strictly nearer: it extends
    assert support_bottom(q, filt, part, 0.25, 20) == 21
    # the base at row 20 is 6 rows below r1 = 15: found with max_rows 6, not 5
    assert support_bottom(q, filt, part, 0.2, 6) == 21
    assert support_bottom(q, filt, part, 0.2, 5) == 15
    assert support_bottom(q, filt, part, 0.2, 0) == 15
    # the reference of a column is the nearest within one column of it (the near side of
    # the edge), also one column beyond the bottom edges' span
    q2 = np.full((30, 20), 0.25, np.float32)
    q2[5:15, 5:15] = 0.5
    q2[20, 5] = 0.75  # under the first column only
    assert support_bottom(q2, filt, part, 0.2, 20) == 21
    q2[12:15, 4] = 0.9  # left of the span, in the last three rows: column 5's reference
    assert support_bottom(q2, filt, part, 0.2, 20) == 15
    q2[12:15, 4] = 0.25
    q2[11, 4] = 0.9  # above the last three rows: no influence
    assert support_bottom(q2, filt, part, 0.2, 20) == 21
    q2[12:15, 3] = 0.9  # two columns away: no influence
    assert support_bottom(q2, filt, part, 0.2, 20) == 21
    # a base directly below the partition, found with max_rows = 1
    q2[15, 5:15] = 0.8
    assert support_bottom(q2, filt, part, 0.2, 1) == 16
    # a bottom edge one column wide, and a partition at the left image border
    one_col = np.zeros(q.shape, bool)
    one_col[5:15, 0] = True
    q5 = np.full((30, 20), 0.25, np.float32)
    q5[5:15, 0:3] = 0.5
    q5[22, 0] = 0.9
    assert support_bottom(q5, one_col, (5, 15, 0, 3), 0.2, 20) == 23
    q5[22, 0], q5[22, 1] = 0.25, 0.9  # the base under the column right of the edge
    assert support_bottom(q5, one_col, (5, 15, 0, 3), 0.2, 20) == 15
    # the lowest base found over the columns wins; columns without one do not extend
    q3 = np.full((30, 20), 0.25, np.float32)
    q3[5:15, 5:15] = 0.5
    q3[18, 5:8] = 0.9
    q3[24, 12:15] = 0.9
    assert support_bottom(q3, filt, part, 0.1, 20) == 25
    assert support_bottom(q3, filt, part, 0.1, 20) <= q3.shape[0]
    q4 = q3.copy()
    q4[29, 10] = 0.95  # column 10's first (only) hit, the last row
    assert support_bottom(q4, filt, (5, 15, 5, 15), 0.1, 100) == 30


def test_support_reference_rows_are_the_last_three_of_the_partition():
    q = np.full((40, 20), 0.25, np.float32)
    q[5:20, 5:15] = 0.5
    q[5:16, 5:15] = 0.8  # upper object part nearer than the lower three rows (17-19 at 0.5)
    filt = np.zeros(q.shape, bool)
    filt[5:20, 5] = filt[5:20, 14] = True
    q[25, 5:15] = 0.7  # nearer than 0.5 (+0.1), farther than 0.8
    assert support_bottom(q, filt, (5, 20, 5, 15), 0.1, 30) == 26
    q[16, 5:15] = 0.8  # now row 17 is still 0.5: rows 17..19 decide
    assert support_bottom(q, filt, (5, 20, 5, 15), 0.1, 30) == 26
    q[17, 5:15] = 0.8  # row 17 in the last three: reference 0.8, 0.7 is not nearer
    assert support_bottom(q, filt, (5, 20, 5, 15), 0.1, 30) == 20


# ------------------------------------------------------------------------------------------
# Public helpers: inputs, dtypes and messages
# ------------------------------------------------------------------------------------------
def test_public_functions_refuse_bad_input_with_a_message():
    for call, match in ((lambda: auto_gamma(0), 'width'),
                        (lambda: downscale_depth(np.zeros((4, 4)), 0), 'gamma'),
                        (lambda: downscale_depth(np.zeros(4), 2), '2-D'),
                        (lambda: sdp_mod.filter_patches(np.zeros((4, 4), bool), 0), 'patch'),
                        (lambda: sdp_mod.filter_patches(np.zeros((4, 4), bool), 2.0), 'patch'),
                        (lambda: sdp_mod.filter_patches(np.zeros(4, bool)), '2-D'),
                        (lambda: bounding_roi(np.zeros(3, bool)), '2-D'),
                        (lambda: subpartition(np.zeros((2, 2), bool), 1), '1-D'),
                        (lambda: subpartition([True], -0.5), 'T must be'),
                        (lambda: run_sdp(np.zeros((2, 3, 1), np.float32)), '2-D'),
                        (lambda: run_sdp(np.zeros((0, 3), np.float32)), 'non-empty')):
        with pytest.raises(ValueError, match=match):
            call()


def test_float64_and_integer_inputs_give_the_float32_results():
    rng = np.random.default_rng(24)
    z = rng.uniform(1, 5, (30, 40)).astype(np.float32)
    z[5:9, 5:9] = np.nan
    z[:, 20:] += 3.0
    cfg = SdpConfig(border_band_frac=0.0)
    p32, p64 = prepare_depth(z, cfg), prepare_depth(z.astype(np.float64), cfg)
    assert p32 is not None and p64 is not None and p64.dtype == np.float32
    np.testing.assert_array_equal(p32, p64)
    e32 = sdp_mod.depth_edges(z, cfg)
    np.testing.assert_array_equal(sdp_mod.depth_edges(z.astype(np.float64), cfg), e32)
    assert e32.any() and e32.dtype == bool
    none = sdp_mod.depth_edges(np.full((6, 7), np.nan), cfg)
    assert none.shape == (6, 7) and none.dtype == bool and not none.any()
    e = rng.random((12, 13)) < 0.4
    for other in (e.astype(np.float32), e.astype(np.int64), e.astype(np.uint8) * 3):
        np.testing.assert_array_equal(sdp_mod.filter_patches(other, 3, 2),
                                      sdp_mod.filter_patches(e, 3, 2))
        np.testing.assert_array_equal(sdp_mod.patch_counts(other, 3),
                                      sdp_mod.patch_counts(e, 3))
    # the defaults are the paper's patch = 5, rho = 5
    big = rng.random((40, 40)) < 0.22
    np.testing.assert_array_equal(sdp_mod.filter_patches(big), sdp_mod.filter_patches(big, 5, 5))
    assert not np.array_equal(sdp_mod.filter_patches(big, 5, 5), sdp_mod.filter_patches(big, 6, 5))
    assert not np.array_equal(sdp_mod.filter_patches(big, 5, 5), sdp_mod.filter_patches(big, 5, 6))


def test_patch_counts_match_brute_force_on_every_remainder():
    rng = np.random.default_rng(25)
    for h in range(1, 12):
        for w in (1, 5, 10, 11, 14):
            e = rng.random((h, w)) < 0.5
            for p in (1, 2, 5):
                ref = np.array([[e[r:r + p, c:c + p].sum() for c in range(0, w, p)]
                                for r in range(0, h, p)])
                np.testing.assert_array_equal(sdp_mod.patch_counts(e, p), ref)
    assert sdp_mod.patch_counts(np.zeros((0, 5), bool), 5).shape == (0, 0)
    assert sdp_mod.patch_counts(np.ones((1, 1), bool), 5).tolist() == [[1]]
    one = np.ones((1, 1), bool)
    assert sdp_mod.filter_patches(one, 1, 0).all() and not sdp_mod.filter_patches(one, 1, 1).any()
    assert sdp_mod.filter_patches(np.zeros((0, 3), bool)).shape == (0, 3)


def test_bounding_roi_of_strided_and_reversed_views():
    m = np.zeros((20, 30), bool)
    m[4, 2] = m[16, 21] = m[10, 12] = True
    for view in (m[:, ::2], m[::-1], m[::2, ::3], m.T):
        rows, cols = np.nonzero(view)
        assert bounding_roi(view) == (rows.min(), rows.max() + 1, cols.min(), cols.max() + 1)


def test_rois_to_mask_at_the_image_corner_and_clipped():
    m = sdp_mod.rois_to_mask([(0, 0, 2, 3), (9, 8, 5, 5), (-3, 5, 4, 1), (4, 4, 0, 3)], (10, 10))
    assert m[:3, :2].all() and m[8:, 9].all() and m[5, 0] == 255
    assert m.sum() == 255 * (6 + 2 + 1)



# ------------------------------------------------------------------------------------------
# Edge modes at the image border, tiny maps
# ------------------------------------------------------------------------------------------
def test_edge_modes_differ_where_the_docstring_says():
    # A ramp of 0.05 m/px at 10 m: metric 0.05 > 0.01 (edge), log 0.005 < 0.01 (none),
    # inverse 0.0005 (none). At 1 m, 0.02 m/px: all three respond.
    xx = np.arange(40, dtype=np.float32)[None, :].repeat(12, axis=0)
    far = (10.0 + 0.05 * (xx - 20)).astype(np.float32)
    near = (1.0 + 0.02 * (xx - 20)).astype(np.float32)
    for mode, far_edge in (('metric', True), ('log', False), ('inverse', False)):
        cfg = SdpConfig(edge_mode=mode, border_band_frac=0.0)
        assert sdp_mod.depth_edges(far, cfg)[:, 15:25].all() == far_edge, mode
        assert not sdp_mod.depth_edges(far, cfg)[:, 15:25].any() or far_edge, mode
        assert sdp_mod.depth_edges(near, cfg)[:, 15:25].all(), mode
    # log: 0.15 m/px at 10 m (0.015 > 0.01) is an edge, inverse (0.0015) is not
    steep = (10.0 + 0.15 * (xx - 20)).astype(np.float32)
    assert sdp_mod.depth_edges(steep, SdpConfig(edge_mode='log'))[:, 15:25].all()
    assert not sdp_mod.depth_edges(steep, SdpConfig(edge_mode='inverse'))[:, 15:25].any()


def test_sobel_replicates_the_border():
    # A step between the first and second column (row): with replicated borders both pixels
    # beside it respond, the border pixel included (a reflected border would cancel it).
    cfg = SdpConfig(edge_mode='metric', border_band_frac=0.0)
    z = np.full((10, 12), 6.0, np.float32)
    z[:, 0] = 3.0
    e = sdp_mod.depth_edges(z, cfg)
    assert e[:, 0].all() and e[:, 1].all() and not e[:, 2:].any()
    e = sdp_mod.depth_edges(np.ascontiguousarray(z.T), cfg)
    assert e[0].all() and e[1].all() and not e[2:].any()


def test_tiny_maps_and_single_unknown_pixels():
    one = prepare_depth(np.array([[2.0]], np.float32), SdpConfig())
    assert one is not None and one.tolist() == [[2.0]]
    z = np.full((6, 7), 2.5, np.float32)
    z[3, 4] = np.nan
    out = prepare_depth(z, SdpConfig())
    assert out is not None and np.isfinite(out).all() and out[3, 4] == pytest.approx(2.5)
    for shape in ((1, 40), (40, 1), (1, 1)):
        d = np.full(shape, 3.0, np.float32)
        assert salient_depth_partitioning(d) == []
        dbg = run_sdp(d)
        assert dbg.edges.shape == dbg.filtered.shape == downscale_depth(d, dbg.gamma).shape


def test_all_invalid_debug_intermediates():
    d = np.full((40, 64), np.nan, np.float32)
    for cfg in (SdpConfig(), SdpConfig(gamma=2, max_depth_m=13.0)):
        dbg = run_sdp(d, cfg)
        g = cfg.gamma_for(64)
        assert dbg.gamma == g and dbg.roi is None and dbg.rois == [] and dbg.band is None
        shape = (-(-40 // g), -(-64 // g))
        assert dbg.depth_small.shape == shape and dbg.depth_small.dtype == np.float32
        assert (dbg.depth_small == np.float32(cfg.max_depth_m)).all()
        for m in (dbg.edges, dbg.filtered):
            assert m.shape == shape and m.dtype == bool and not m.any()
        assert dbg.filtered is not dbg.edges


# ------------------------------------------------------------------------------------------
# 'hybrid': what is inpainted after the far regions
# ------------------------------------------------------------------------------------------
def test_hybrid_inpaints_the_rest_with_the_far_regions_as_data():
    rng = np.random.default_rng(26)
    z = rng.uniform(1.0, 5.0, (32, 64)).astype(np.float32)
    unknown = rng.random(z.shape) < 0.1
    unknown[4:20, 8:30] = True  # far (holds 9 x 9)
    unknown[24:28, 40:44] = True  # small: inpainted
    zin = z.copy()
    zin[unknown] = np.nan
    out = prepare_depth(zin, SdpConfig(far_hole_size=9, border_band_frac=0.0))
    far = _far_reference(unknown, 9)
    assert far.any() and out is not None
    z_far = z.copy()
    z_far[far] = 20.0
    rest = unknown & ~far
    np.testing.assert_array_equal(out[far], 20.0)
    np.testing.assert_allclose(out, _push_pull_reference(z_far, rest), rtol=0, atol=1e-4)


# ------------------------------------------------------------------------------------------
# Algorithm 1 / XY-cut details
# ------------------------------------------------------------------------------------------
def test_row_sweeps_use_the_height_threshold_and_column_sweeps_the_width_one():
    m = np.zeros((60, 60), bool)
    m[0:10, 0:10] = m[20:30, 0:10] = True  # a row gap of 10
    m[40:50, 0:5] = m[40:50, 15:20] = True  # below: a column gap of 10
    parts = lambda h, w: sorted(p for p, _ in _xy_parts(  # noqa: E731
        m, SdpConfig(min_height_px=h, min_width_px=w)))
    assert len(parts(32, 8)) == 1  # 10 > T_cols = 8 but the column gap is hidden, 10 < 32
    assert len(parts(8, 32)) == 3  # row gaps cut (10 > 8), then no column cut (10 < 32)
    assert len(parts(8, 8)) == 4
    assert len(parts(32, 32)) == 1


def test_a_part_exactly_long_enough_for_one_gap_is_split():
    # Length floor(T) + 3 is the shortest part that can hold a gap of more than T entries.
    for T, length in ((4, 7), (4.5, 7), (1, 4), (0, 3)):
        for axis in (0, 1):
            m = np.zeros((12, 12), bool)
            idx = (slice(2, 3), slice(1, 1 + length)) if axis else (slice(1, 1 + length),
                                                                    slice(2, 3))
            m[idx] = True
            gap = slice(1, length - 1)  # all but the first and last entries empty
            if axis:
                m[2, 1:1 + length][gap] = False
            else:
                m[1:1 + length, 2][gap] = False
            parts = sdp_mod._xy_cut(m.view(np.uint8), bounding_roi(m), T, T, 1, (12, 12), True)
            assert len(parts) == 2, (T, length, axis)


def test_unsplit_column_sweep_is_followed_by_a_row_sweep():
    m = np.zeros((60, 30), bool)
    m[0:10, 5:20] = m[30:40, 5:20] = True  # stacked: columns do not split, rows do
    for recursive in (True, False):
        cfg = SdpConfig(min_height_px=5, min_width_px=5, recursive_split=recursive)
        assert sorted(p for p, _ in _xy_parts(m, cfg)) == [(0, 10, 5, 20), (30, 40, 5, 20)]


def test_cells_smaller_than_the_detector_are_not_split_further():
    # Column cut at the middle of the gap 4..39 (21.5): left cell 22 wide. Its two blobs have
    # a row gap; with min width 23 the cell cannot hold a detection and is not split.
    m = np.zeros((60, 60), bool)
    m[0:5, 0:4] = m[30:35, 0:4] = True
    m[0:40, 40:60] = True
    roi = bounding_roi(m)

    def n_parts(min_h: int, min_w: int) -> int:
        return len(sdp_mod._xy_cut(m.view(np.uint8), roi, 4.0, 4.0, 1, (60, 60), True,
                                   (min_h, min_w)))
    assert n_parts(1, 22) == 3  # left cell 22 >= 22: its rows are cut
    assert n_parts(1, 23) == 2  # 22 < 23: the left part is kept whole (and dropped later)
    assert n_parts(60, 1) == 3  # cells 60 high: cut
    assert n_parts(61, 1) == 1  # the image itself is too small: nothing is cut


def test_vertical_cells_keep_margins_apart_and_clip_at_the_image():
    d = np.full((720, 1280), 8.0, np.float32)
    top, bottom = (406, 106, 120, 160), (406, 466, 80, 160)  # same x, lower one narrower
    for x, y, w, h in (top, bottom):
        d[y:y + h, x:x + w] = 3.0
    cfg = SdpConfig.paper(min_height_px=32, min_width_px=16, margin_px=200)
    dbg = run_sdp(d, cfg)
    assert len(dbg.rois) == 2
    (x0, y0, w0, h0), (x1, y1, w1, h1) = dbg.rois
    assert x0 == x1 and y0 < y1  # sorted by (x, y): top first although narrower is second
    assert y0 + h0 <= y1  # the margins stop at the cell border between them
    assert y0 == 0 and y1 + h1 == 720  # and at the image
    assert dbg.parts_small[0][0] < dbg.parts_small[1][0] and len(dbg.support_rows) == 2


def test_dropped_parts_are_listed_and_do_not_stop_the_rest():
    d = np.full((720, 1280), 8.0, np.float32)
    d[206:246, 106:146] = 3.0  # small, left: first in XY-cut order
    d[206:466, 606:726] = 3.0  # detector-sized
    d[306:346, 1006:1046] = 3.0  # small, right
    dbg = run_sdp(d, SdpConfig.paper())
    assert len(dbg.rois) == 1 and dbg.rois[0][0] <= 606 and len(dbg.dropped_small) == 2
    for r0, r1, c0, c1 in dbg.dropped_small:
        assert (r1 - r0) * 4 < 128 and dbg.filtered[r0:r1, c0:c1].any()
    (r0, r1, c0, c1), = dbg.parts_small
    assert dbg.rois[0] == (c0 * 4, r0 * 4, (c1 - c0) * 4, (r1 - r0) * 4)


# ------------------------------------------------------------------------------------------
# Support extension end to end: the same rule as support_bottom, in every edge mode
# ------------------------------------------------------------------------------------------
def _standing(shape: tuple[int, int], z_obj: float = 3.0) -> np.ndarray:
    """A floor (level camera 1 m high, f_y 700) to a 12 m wall, a box standing on it."""
    h, w = shape
    v = np.arange(h, dtype=np.float64)[:, None] - h / 2.0
    with np.errstate(divide='ignore'):
        d = np.minimum(np.where(v > 0, 700.0 / np.maximum(v, 1e-9), np.inf), 12.0)
    d = np.repeat(d, w, axis=1).astype(np.float32)
    bottom = int(round(h / 2 + 700.0 / z_obj))
    top = int(round(h / 2 + 700.0 * (1.0 - 1.2) / z_obj))
    x = w // 2 - 60
    d[top:bottom, x:x + 120] = z_obj
    return d


@pytest.mark.parametrize('mode', ['inverse', 'log', 'metric'])
@pytest.mark.parametrize('shape,search', [((720, 1280), 64), ((720, 1280), 4),
                                          ((720, 1280), 8), ((1280, 720), 64)])
def test_support_extension_is_support_bottom_on_the_inverse_depth(mode, shape, search):
    d = _standing(shape)
    cfg = SdpConfig(edge_mode=mode, support_search_px=search, border_band_frac=0.0,
                    min_height_px=64, min_width_px=32)
    dbg = run_sdp(d, cfg)
    assert dbg.parts_small
    inv = np.float32(1.0) / dbg.depth_small
    max_rows = int(round(search / dbg.gamma))
    for (r0, r1s, c0, c1), extra in zip(dbg.parts_small, dbg.support_rows, strict=True):
        r1 = r1s - extra
        assert r1s == support_bottom(inv, dbg.filtered, (r0, r1, c0, c1), cfg.edge_threshold_m,
                                     max_rows)
    if search == 64 and mode == 'inverse':  # (the other modes see the floor's gradient)
        assert max(dbg.support_rows) > 0


def _band_reference(z: np.ndarray, band_rows: np.ndarray, run: int, side: str) -> np.ndarray:
    """``z`` with the first (last) ``run`` pixels of ``band_rows`` set to the row's first
    valid depth next to them."""
    out = z.copy()
    for r in np.flatnonzero(band_rows):
        if side == 'left':
            out[r, :run] = z[r, run]
        else:
            out[r, -run:] = z[r, -run - 1]
    return out


@pytest.mark.parametrize('side', ['left', 'right'])
def test_band_fill_changes_exactly_the_band_pixels(side):
    # The first valid pixel (2.0) differs from the ones after it (2.5, then 6.0): the band
    # takes exactly that pixel's depth, nothing else in the slab changes.
    z = np.full((50, 200), 6.0, np.float32)
    z[:, 10] = 2.0
    z[:, 11:30] = 2.5
    z[:40, :10] = np.nan
    if side == 'right':
        z = np.ascontiguousarray(z[:, ::-1])
    dbg = run_sdp(z, SdpConfig(gamma=1, nan_policy='far'))
    rows = np.arange(50) < 40
    assert dbg.band is not None
    ref_band = np.zeros(z.shape, bool)
    ref_band[:40, :10] = True
    if side == 'right':
        ref_band = ref_band[:, ::-1]
    np.testing.assert_array_equal(dbg.band, ref_band)
    np.testing.assert_array_equal(dbg.depth_small, _band_reference(np.nan_to_num(z), rows, 10,
                                                                   side))


@pytest.mark.parametrize('side', ['left', 'right'])
def test_strip_band_on_either_side_is_the_leading_strip_only(side):
    z = np.full((40, 120), 4.0, np.float32)
    z[:, 6:30] = np.linspace(1.0, 5.0, 40)[:, None]
    z[:, :6] = np.nan
    z[:5, 6:9] = np.nan  # a few rows with a longer run: the strip is still 6 columns
    if side == 'right':
        z = np.ascontiguousarray(z[:, ::-1])
    dbg = run_sdp(z, SdpConfig(gamma=1, nan_policy='far'))
    assert dbg.band is not None
    cols = slice(0, 6) if side == 'left' else slice(114, 120)
    assert dbg.band[:, cols].all() and dbg.band.sum() == 40 * 6
    first = 6 if side == 'left' else 113
    np.testing.assert_array_equal(dbg.depth_small[5:, cols], np.repeat(
        z[5:, first:first + 1], 6, axis=1))


def test_band_on_a_two_column_map():
    # width 2, frac 0.5: the slab is the whole row; rows without data are not counted and a
    # fully unknown row must not be read past the image
    z = np.full((20, 2), 3.0, np.float32)
    z[:, 0] = np.nan
    z[15:, :] = np.nan
    dbg = run_sdp(z, SdpConfig(gamma=1, nan_policy='far', border_band_frac=0.5))
    assert dbg.band is not None and dbg.band[:15, 0].all() and not dbg.band[:, 1].any()
    np.testing.assert_array_equal(dbg.depth_small[:15], 3.0)
    assert np.isfinite(dbg.depth_small).all()


def test_rows_without_a_leading_run_do_not_vote_for_the_band():
    # 29 fitting rows + 1 row unknown across the whole slab (the border test passes: 30 rows)
    # + 20 rows known at the border whose depth there is far: they have no run and must not
    # count as fitting w = F / Z (0 px vs 20 / 20 = 1 px would be within 1 px).
    z = _band_map(29)
    z[29, :41] = np.nan
    z[30:, :] = 20.0
    assert _band(z) is None


@pytest.mark.parametrize('shape,k', [((26, 30), 9), ((25, 31), 9), ((24, 32), 9),
                                     ((128, 128), 32), ((130, 126), 32), ((129, 131), 32)])
def test_far_pre_test_never_misses_a_square_that_just_fits(shape, k):
    # A single k x k hole (the smallest far region) at every alignment to the 2- and 4-pixel
    # cells of the pre-test, on maps whose sides are multiples of 4, of 2 only, or odd.
    rng = np.random.default_rng(k + shape[0])
    for dy in range(4):
        for dx in range(4):
            unknown = rng.random(shape) < 0.03
            unknown[3 + dy:3 + dy + k, 5 + dx:5 + dx + k] = True
            z = np.full(shape, 2.0, np.float32)
            z[unknown] = np.nan
            out = prepare_depth(z, SdpConfig(far_hole_size=k, border_band_frac=0.0))
            assert out is not None
            ref = _far_reference(unknown, k)
            assert ref.any()
            np.testing.assert_array_equal(out == 20.0, ref, err_msg=f'{dy} {dx}')


def test_xy_cut_column_gap_hidden_above_is_cut_after_the_row_cut():
    # Columns do not split (the top part spans them); rows split; the lower part then splits
    # by columns in recursive mode only (single pass: one column + one row sweep).
    m = np.zeros((60, 60), bool)
    m[0:10, 0:50] = True
    m[30:40, 0:10] = m[30:40, 40:50] = True
    cfg = dict(min_height_px=5, min_width_px=5)
    rec = sorted(p for p, _ in _xy_parts(m, SdpConfig(recursive_split=True, **cfg)))
    one = sorted(p for p, _ in _xy_parts(m, SdpConfig(recursive_split=False, **cfg)))
    assert rec == [(0, 10, 0, 50), (30, 40, 0, 10), (30, 40, 40, 50)]
    assert one == [(0, 10, 0, 50), (30, 40, 0, 50)]


@pytest.mark.parametrize('flip', ['columns', 'rows'])
def test_small_cells_away_from_the_origin_are_not_split_either(flip):
    # test_cells_smaller_than_the_detector_are_not_split_further, mirrored so that the small
    # cell does not start at 0 (its size is its extent, not its end coordinate).
    m = np.zeros((60, 60), bool)
    m[0:5, 0:4] = m[30:35, 0:4] = True
    m[0:40, 40:60] = True
    m = np.ascontiguousarray(m[:, ::-1] if flip == 'columns' else m.T[::-1])
    roi = bounding_roi(m)

    def n_parts(min_a: int) -> int:
        min_hw = (1, min_a) if flip == 'columns' else (min_a, 1)
        return len(sdp_mod._xy_cut(m.view(np.uint8), roi, 4.0, 4.0, 1, (60, 60), True, min_hw))
    assert n_parts(22) == 3 and n_parts(23) == 2


def test_patch_counts_are_integers_even_when_empty():
    assert sdp_mod.patch_counts(np.zeros((0, 4), bool), 5).dtype.kind == 'i'
    assert sdp_mod.patch_counts(np.ones((7, 7), bool), 5).dtype.kind == 'i'


@pytest.mark.parametrize('side', ['left', 'right'])
def test_one_pixel_band_on_either_border(side):
    z = _band_map(40, run=1, z_beside=20.0, side=side)  # w Z = 20, a 1-px band
    band = _band(z)
    col = 0 if side == 'left' else -1
    assert band is not None and band[:40, col].all() and band.sum() == 40


def test_band_of_a_single_row_with_data():
    z = np.full((5, 50), np.nan, np.float32)
    z[0, 5:] = 2.0
    band = _band(z)
    assert band is not None and band[0, :5].all() and band.sum() == 5


def test_band_constant_is_the_median_of_w_z():
    # 30 rows fit F = 20 (10 px at 2 m), 20 rows have w Z = 10 (5 px at 2 m): the median is
    # 20 and 30 rows (60 %) fit it; a lower quantile (10) would fit only 20 rows.
    z = _band_map(50)
    z[30:, :10] = 6.0
    z[30:, 5:10] = 2.0
    z[30:, :5] = np.nan
    band = _band(z)
    assert band is not None and band[:30, :10].all() and band[30:, :5].all()


def test_strip_share_counts_rows_without_data_once():
    z = np.full((50, 120), 4.0, np.float32)
    z[:, 6:30] = np.linspace(1.0, 5.0, 50)[:, None]
    z[:, :6] = np.nan
    z[37:40, :6] = 4.0  # 37 of the 40 rows with data: 92.5 % < 95 %
    z[40:, :] = np.nan  # 10 rows without data
    assert _band(z) is None
    z[37:39, :6] = np.nan  # 39 of 40
    assert _band(z) is not None


def test_one_column_strip_is_a_band():
    # beside it 0.3 m and 20 m alternate: F = median(w Z) = 20 fits only half the rows, so
    # the stereo rule fails and the strip rule (1 column unknown in every row) decides
    z = np.full((40, 120), 4.0, np.float32)
    z[:, 1] = np.where(np.arange(40) % 2 == 0, 0.3, 20.0)
    z[:, 0] = np.nan
    band = _band(z)
    assert band is not None and band[:, 0].all() and band.sum() == 40


@pytest.mark.parametrize('left', ['no_fit', 'too_wide'])
def test_right_band_is_found_after_the_left_side_fails(left):
    z = _band_map(50, side='right')
    if left == 'no_fit':  # unknown border pixels in 60 % of the rows, runs fit nothing
        for r in range(30):
            z[r, :1 + r % 7] = np.nan
            z[r, 1 + r % 7] = 1.0 + 0.37 * r
    else:  # a far region wider than the slab along the whole left border
        z[:, :60] = np.nan
    band = _band(z)
    assert band is not None and band[:, 190:].all() and not band[:, :100].any()


def test_single_pass_row_sweep_runs_after_a_part_too_narrow_for_a_column_gap():
    m = np.zeros((60, 20), bool)
    m[0:10, 5:8] = m[30:40, 5:8] = True  # 3 columns wide (< int(T) + 3), a row gap
    for recursive in (True, False):
        cfg = SdpConfig(min_height_px=5, min_width_px=5, recursive_split=recursive)
        assert len(_xy_parts(m, cfg)) == 2


def test_no_edge_inside_the_band_even_where_its_fill_changes():
    # Band rows next to 2 m (10 px) and 4 m (5 px) alternate in blocks: the fill steps from
    # 2 to 4 m between the blocks, inside the band, which must still give no edge.
    z = np.full((60, 200), 6.0, np.float32)
    for r0 in range(0, 60, 10):
        zb, run = (2.0, 10) if (r0 // 10) % 2 == 0 else (4.0, 5)
        z[r0:r0 + 10, run:run + 20] = zb
        z[r0:r0 + 10, :run] = np.nan
    dbg = run_sdp(z, SdpConfig(gamma=1, nan_policy='far'))
    assert dbg.band is not None and dbg.band.sum() == 30 * 10 + 30 * 5
    assert not (dbg.edges & dbg.band).any()
    e = sdp_mod.depth_edges(dbg.depth_small, SdpConfig(gamma=1))
    assert (e & dbg.band).any()  # the filled band itself does have steps


def test_rois_are_sorted_by_x_then_y_not_in_xy_cut_order():
    d = np.full((720, 1280), 8.0, np.float32)
    d[46:246, 406:526] = 3.0  # left column, top, x = 406
    d[466:666, 306:426] = 3.0  # left column, bottom, x = 306 (XY-cut visits it second)
    d[206:466, 1006:1126] = 3.0  # right column
    dbg = run_sdp(d, SdpConfig.paper(min_height_px=32, min_width_px=16))
    xs = [r[0] for r in dbg.rois]
    assert len(xs) == 3 and xs == sorted(xs) and dbg.rois[0][1] > dbg.rois[1][1]
    assert [p[2] * 4 for p in dbg.parts_small] == xs  # the parts follow the same order
