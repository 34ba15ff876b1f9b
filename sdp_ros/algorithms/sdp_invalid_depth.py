"""Invalid depth for Salient Depth Partitioning: give every pixel of the downscaled map a depth.

The paper's Sobel step needs a value at every pixel, but real depth maps have unknown pixels
(NaN / <= 0: occlusion shadows, textureless or speckled surfaces, sky), values beyond the
sensor's range and the blind band of stereo and RGB-D cameras along one image border; treated
naively, each hole rim becomes a spurious depth edge and so a spurious region of interest.
:func:`prepare_depth` clamps the range, recognises the border band, makes large unknown regions
"far" and inpaints the rest by push-pull interpolation, so that only real discontinuities
remain. Not in the paper; pure (numpy + OpenCV).
"""
from __future__ import annotations

import functools

import cv2
import numpy as np

from sdp_ros.algorithms.sdp_config import SdpConfig
from sdp_ros.algorithms.sdp_workspace import Workspace, workspace

__all__ = ['band_widths', 'known_weights', 'prepare_depth', 'prepare_depth_inplace']

#: Border band: share of the rows with data that must fit ``w = F / Z`` (or be unknown, for
#: the fixed-strip rule); the fit tolerance is ``1 px + 10 %`` of the width.
_BAND_SHARE = 0.6
_STRIP_SHARE = 0.95


def prepare_depth(depth_small: np.ndarray, cfg: SdpConfig) -> np.ndarray | None:
    """Replace invalid depth with usable values (not in the paper, which does not say).

    - ``+inf`` or ``Z > max_depth_m`` (too far / beyond range) -> ``max_depth_m``: "far". A
      person in front of a beyond-range background (sky, open space) therefore still has a
      strong edge, and a floor running past the range limit is clamped continuously.
    - ``-inf`` (ZED: too close) or ``0 < Z < min_depth_m`` -> ``min_depth_m``: "near".
    - The *border band* (``border_band_frac > 0``): per image side, the run of unknown pixels
      from the left (right) border in each row is the stereo blind band when, in at least 60 %
      of the rows with data, its width w (downscaled px) and the depth Z where it ends satisfy
      ``|w - F / Z| <= 1 + 0.1 w`` for one constant F (= f B / gamma, fitted as the median of
      ``w Z``). Leading columns that are unknown in >= 95 % of the rows are a band as well (a
      fixed blind strip). Runs wider than ``border_band_frac`` of the width are never a band.
      Band pixels take the depth of the first valid pixel of their row (and create no edge).
    - NaN, ``Z <= 0`` (unknown: occlusion shadow, no texture, speckle, and for some sensors
      sky). A depth map alone cannot tell "hole" from "far", so ``nan_policy`` decides:
      ``'hybrid'``: unknown regions big enough to contain a ``far_hole_size`` x
      ``far_hole_size`` square (morphological opening) are far, the rest is inpainted;
      ``'inpaint'``: all inpainted; ``'far'``: all ``max_depth_m``.

    Inpainting is push-pull interpolation (normalised area averages on a half-resolution
    pyramid, blended back up): a hole inside a smooth surface takes that surface's values and
    its border creates no edge, while a hole between two surfaces keeps the discontinuity.

    Parameters
    ----------
    depth_small : ndarray, shape (h, w)
        Downscaled depth, metres (any float dtype; not modified).
    cfg : SdpConfig
        Uses ``min_depth_m``, ``max_depth_m``, ``border_band_frac``, ``nan_policy`` and
        ``far_hole_size``.

    Returns
    -------
    ndarray (float32, all finite, in [min_depth_m, max_depth_m]) or None
        None when no pixel holds a usable value (nothing to partition).
    """
    z = np.array(depth_small, dtype=np.float32)
    return prepare_depth_inplace(z, cfg)[0]


def prepare_depth_inplace(z: np.ndarray, cfg: SdpConfig
                     ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """:func:`prepare_depth` on a C-contiguous float32 array it may overwrite.

    Returns ``(z, band)``: the prepared map (None if nothing is valid) and the border-band
    mask (None without a band).
    """
    if z.size == 0:
        return None, None
    known = np.greater(z, 0.0)  # False for NaN and <= 0 (incl. -inf)
    n_unknown = z.size - np.count_nonzero(known)
    if n_unknown:
        neg = np.equal(z, -np.inf)  # ZED "too close" is a valid near value
        n_neg = np.count_nonzero(neg)
        if n_neg:
            np.logical_or(known, neg, out=known)
            n_unknown -= n_neg
    np.clip(z, cfg.min_depth_m, cfg.max_depth_m, out=z)  # +inf -> max, -inf -> min; NaN stays
    if n_unknown == 0:
        return z, None
    if n_unknown == z.size:
        return None, None
    unknown = np.logical_not(known, out=known)
    ws = workspace(z.shape)
    band = None
    if cfg.border_band_frac > 0:
        band = _border_bands(z, unknown, cfg.border_band_frac, ws)
        if band is not None and not cv2.countNonZero(unknown.view(np.uint8)):
            return z, band
    if cfg.nan_policy == 'far':
        _fill_constant(z, unknown, cfg.max_depth_m, ws)
        return z, band
    weights = None
    w_levels: list[np.ndarray] = []
    if cfg.nan_policy == 'hybrid':
        weights = known_weights(unknown, ws)
        if _hybrid_far(z, unknown, weights, cfg.far_hole_size, cfg.max_depth_m, w_levels, ws):
            if not cv2.countNonZero(unknown.view(np.uint8)):
                return z, band
            weights, w_levels = None, []  # the unknown mask changed
    return _push_pull_fill(z, unknown, ws, weights, w_levels), band


def band_widths(band: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row, the width of the border band on the left and on the right side.

    Parameters
    ----------
    band : ndarray, shape (h, w), bool
        The band mask of :func:`prepare_depth_inplace` (per row a run from each border).

    Returns
    -------
    (left, right) : ndarrays, shape (h,), int
        Number of band pixels from the left (right) border in each row, 0 where none.
    """
    h, w = band.shape
    full = band.all(axis=1)
    left = np.where(full, w, np.argmin(band, axis=1))
    right = np.where(full, w, np.argmin(band[:, ::-1], axis=1))
    return left, right


def known_weights(unknown: np.ndarray, ws: Workspace) -> np.ndarray:
    """``1 - unknown`` as float32 (0.0 / 1.0): push-pull's finest weights, in a workspace
    buffer shared with the edge detector (which runs after the push-pull)."""
    np.logical_not(unknown, out=ws.gy, casting='unsafe')
    return ws.gy


def _hybrid_far(z: np.ndarray, unknown: np.ndarray, weights: np.ndarray, k: int,
                far: float, w_levels: list[np.ndarray], ws: Workspace) -> bool:
    """``'hybrid'``: make the unknown regions that contain a ``k x k`` square far.

    The regions are the opening of the unknown mask by a ``k x k`` square (erosion with
    OpenCV's anchor ``k // 2`` and replicated borders, then dilation by the reflected square,
    limited to the unknown mask: every pixel of a ``k x k`` all-unknown square); they
    are set to ``far`` in ``z`` and cleared from ``unknown``. Returns whether any was found.

    The erosion is skipped when it must be empty (most frames of indoor RGB-D cameras and
    of the ZED): see :func:`_no_square_fits`. ``w_levels`` receives the push-pull weight
    levels that test computed (valid while ``unknown`` is unchanged).
    """
    if _no_square_fits(weights, k, w_levels, ws):
        return False
    kernel = np.ones((k, k), np.uint8)
    u8 = unknown.view(np.uint8)
    big = cv2.erode(u8, kernel, borderType=cv2.BORDER_REPLICATE)
    if not cv2.countNonZero(big):
        return False
    # The opening's dilation uses the reflected square: OpenCV's default anchor k // 2 is the
    # centre only for odd k; for even k the erosion's window is [p - k//2, p + k - 1 - k//2],
    # so the dilation must take [p - (k - 1 - k//2), p + k//2] (anchor k - 1 - k//2), or the
    # opening is shifted by one pixel and a k x k hole keeps its first row and column.
    a = k - 1 - k // 2
    cv2.dilate(big, kernel, dst=big, anchor=(a, a), borderType=cv2.BORDER_REPLICATE)
    cv2.bitwise_and(big, u8, dst=big)  # the replicated border may overshoot
    _fill_constant(z, big.view(bool), far, ws)
    np.subtract(u8, big, out=u8)  # big is a subset of unknown
    return True


@functools.lru_cache(maxsize=256)
def _cell_radius(k: int, cell: int) -> int:
    """Radius ``r`` of the cell-grid erosion that :func:`_no_square_fits` may use (-1: none).

    With replicated borders the erosion at a pixel is the minimum over its ``k x k`` window
    clipped to the image (anchor ``a = k // 2``). Along one axis an unclipped window (k
    pixels, any offset) contains at least ``c_in`` whole cells of the grid of ``cell``-pixel
    cells starting at 0; a window clipped by the first (last) border starts (ends) on a cell
    boundary and contains at least ``c_border`` whole cells, the first (last) of the axis.
    Either way the whole cells in the window contain a ``(2 r + 1)``-cell window, clipped in
    the same way, of some cell, when ``2 r + 1 <= c_in`` and ``r + 1 <= c_border``.
    """
    a = k // 2
    c_in = min((y0 + k) // cell - -(-y0 // cell) for y0 in range(cell))
    c_border = min((k - a) // cell, (a + 1) // cell)
    return min(c_border - 1, (c_in - 1) // 2)


def _no_square_fits(weights: np.ndarray, k: int, w_levels: list[np.ndarray],
                    ws: Workspace) -> bool:
    """True when no clipped ``k x k`` erosion window is entirely unknown (an exact test).

    Cells of ``2 x 2`` or ``4 x 4`` pixels are entirely unknown where the first or second
    push-pull level of ``weights`` is 0 (exact 2 x 2 area averages when the map's sides are
    multiples of 2 or 4; a cell with any known pixel averages > 0). An entirely unknown
    window holds a ``(2 r + 1)``-cell window of entirely unknown cells (:func:`_cell_radius`),
    so if the cell map eroded the same way is empty, so is the pixel erosion. False means
    "maybe" (the exact erosion decides). The levels computed are appended to ``w_levels``.
    """
    h, w = weights.shape
    if h < k or w < k:
        return False
    for n in (2, 1):
        r = _cell_radius(k, 1 << n)
        if r >= 0 and h % (1 << n) == 0 and w % (1 << n) == 0:
            break
    else:
        return False
    lvl = weights
    for i in range(n):  # the sides are even: ws.sizes[i] halves them exactly
        if len(w_levels) <= i:
            w_levels.append(cv2.resize(lvl, ws.sizes[i], dst=ws.w[i],
                                       interpolation=cv2.INTER_AREA))
        lvl = w_levels[i]
    if cv2.countNonZero(lvl) == lvl.size:
        return True
    if r == 0:
        return False
    empty = np.equal(lvl, 0).view(np.uint8)  # 1: an entirely unknown cell
    cv2.erode(empty, np.ones((2 * r + 1, 2 * r + 1), np.uint8), dst=empty,
              borderType=cv2.BORDER_REPLICATE)
    return not cv2.countNonZero(empty)


def _fill_constant(z: np.ndarray, mask: np.ndarray, value: float, ws: Workspace) -> None:
    """``z[mask] = value`` in place (``cv2.copyTo``: several times faster than numpy's
    masked assignment on a 320 x 180 map)."""
    cv2.copyTo(ws.constant(value), mask.view(np.uint8), z)


def _border_bands(z: np.ndarray, unknown: np.ndarray, frac: float, ws: Workspace
                  ) -> np.ndarray | None:
    """Find the blind band along the left/right border, fill it, clear it from ``unknown``.

    Band rules: :func:`prepare_depth`. ``z`` and ``unknown`` are modified in
    place; returns the band mask, or None if neither side has one. Only the two border slabs
    (``frac`` of the width each) are read and written.
    """
    h, w = z.shape
    m = min(int(frac * w), w - 1) + 1  # slab width: runs up to m - 1 px can be a band
    if m < 2:
        return None
    u8 = unknown.view(np.uint8)
    if not (np.count_nonzero(u8[:, 0]) or np.count_nonzero(u8[:, w - 1])):
        return None
    row_known = cv2.reduce(u8, 1, cv2.REDUCE_MIN)[:, 0] == 0
    n_rows = int(np.count_nonzero(row_known))
    if n_rows == 0:
        return None
    need = _BAND_SHARE * n_rows
    rows, prefix = _band_tables(h, m)
    # the slab copied next to a known (0) column: argmin = the leading unknown run, m when the
    # whole slab row is unknown
    ext = ws.band_ext.get(m)
    if ext is None:
        ext = ws.band_ext[m] = np.zeros((h, m + 1), np.uint8)  # column m stays 0
    out: np.ndarray | None = None
    for side in (0, 1):
        slab = u8[:, :m] if side == 0 else u8[:, w - m:]
        outer = slab[:, :1] if side == 0 else slab[:, m - 1:]
        if cv2.countNonZero(outer) < need:  # neither rule can hold
            continue
        np.copyto(ext[:, :m], slab if side == 0 else slab[:, ::-1])
        run = ext.view(bool).argmin(axis=1)  # leading unknown run (bool: a fast path)
        has = (run > 0) & (run < m)
        has &= row_known
        end = run if side == 0 else w - 1 - run
        if m >= w:  # (w <= 2) a run may fill the row
            end = np.minimum(end, w - 1)
        z_end = z[rows, end]  # depth where the run ends
        n_has = int(np.count_nonzero(has))
        stereo = False
        if n_has >= need:
            r_h, z_h = run[has], z_end[has]
            prod = r_h * z_h
            prod.partition(n_has // 2)
            f_b = float(prod[n_has // 2])  # the median of w Z: f * B / gamma
            n_fit = int(np.count_nonzero(np.abs(r_h - f_b / z_h) <= 1.0 + 0.1 * r_h))
            stereo = n_fit >= need
        if stereo:
            width = np.where(has, run, 0)
        else:  # a fixed strip of columns unknown in (nearly) every row with data
            n_unknown = cv2.reduce(slab, 0, cv2.REDUCE_SUM, dtype=cv2.CV_32S)[0]
            strip = n_unknown - (h - n_rows) >= _STRIP_SHARE * n_rows  # rows without data
            if side == 1:
                strip = strip[::-1]
            n_strip = int(strip.argmin()) if not strip.all() else m
            if n_strip == 0:
                continue
            width = np.where(has, np.minimum(run, n_strip), 0)
        if not width.any():
            continue
        band = prefix[width]  # (h, m): the first width[r] pixels of row r
        if side == 1:
            band = band[:, ::-1]
        z_slab = z[:, :m] if side == 0 else z[:, w - m:]
        np.copyto(z_slab, z_end[:, None], where=band)
        np.subtract(slab, band, out=slab)  # the band lies in the leading unknown run
        if out is None:
            out = np.zeros((h, w), dtype=bool)
        out_slab = out[:, :m] if side == 0 else out[:, w - m:]
        np.logical_or(out_slab, band, out=out_slab)
    return out


@functools.lru_cache(maxsize=16)
def _band_tables(h: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Row indices ``(h,)`` and the prefix masks ``(m + 1, m)`` (row k: the first k of m
    pixels), cached and read-only."""
    rows, prefix = np.arange(h), np.arange(m)[None, :] < np.arange(m + 1)[:, None]
    rows.flags.writeable = False
    prefix.flags.writeable = False
    return rows, prefix


def _push_pull_fill(z: np.ndarray, unknown: np.ndarray, ws: Workspace,
                    weights: np.ndarray | None = None,
                    w_levels: list[np.ndarray] | None = None) -> np.ndarray:
    """Fill the ``unknown`` pixels of ``z`` from their neighbours by push-pull interpolation.

    Push: build a half-resolution pyramid of area averages of ``valid * z`` and ``valid``
    (``cv2.INTER_AREA``) until every coarse pixel sees some valid data. Pull: from coarse to
    fine, each level becomes ``zw + (1 - w) * upsampled(coarser)`` (normalised), which keeps
    valid pixels exactly and fills holes with a smooth blend of the surrounding depths (at the
    finest level, where w is 0 or 1, holes simply take the upsampled value).
    ``z`` is modified (its unknown pixels are overwritten) and returned; ``weights`` is
    ``1 - unknown`` as float32 and ``w_levels`` its first pyramid levels (``ws.w[i]``), if
    the caller has them. The pyramid lives in the workspace ``ws``.
    """
    u8 = unknown.view(np.uint8)
    w = weights if weights is not None else known_weights(unknown, ws)
    n_given = len(w_levels) if w_levels is not None else 0
    _fill_constant(z, unknown, 0.0, ws)  # z * w: 0 in the holes whatever z held there
    zw = z
    sizes = ws.sizes
    i = 0
    while True:
        size = sizes[i]
        zw = cv2.resize(zw, size, dst=ws.zw[i], interpolation=cv2.INTER_AREA)
        w = ws.w[i] if i < n_given else cv2.resize(w, size, dst=ws.w[i],
                                                  interpolation=cv2.INTER_AREA)
        if cv2.countNonZero(w) == w.size or size == (1, 1):
            break
        i += 1
    # numpy's float32 arithmetic is IEEE single precision like OpenCV's (same results, less
    # call overhead on these small arrays)
    val = np.maximum(w, np.float32(1e-12), out=ws.val[i])
    np.divide(zw, val, out=val)
    for j in range(i - 1, -1, -1):
        # zw_j = w_j * (mean of the valid pixels under this cell): blend it with the coarse
        # estimate in proportion to the missing fraction.
        up = cv2.resize(val, sizes[j], dst=ws.up[j], interpolation=cv2.INTER_LINEAR)
        val = np.multiply(ws.w[j], up, out=ws.val[j])
        np.subtract(up, val, out=val)
        np.add(ws.zw[j], val, out=val)
    up = cv2.resize(val, (z.shape[1], z.shape[0]), dst=ws.gx,
                    interpolation=cv2.INTER_LINEAR)  # (the edge detector's buffer: free now)
    cv2.copyTo(up, u8, z)
    return z
