"""Salient Depth Partitioning (SDP), Chan, Taylor & Riek, IROS 2017, Section III.

Finds where in an RGB-D frame a detector needs to look: the depth map I_d is downscaled by
gamma (Sec. III-A), its 3x3 Sobel edge map binarised, every ``patch x patch`` block holding
<= rho edges erased (Eq. 1), the bounding box of the remaining edges taken as the ROI (Eq. 2)
and cut by the Algorithm 1 plane sweep at every run of more than T empty columns (rows) into
non-overlapping partitions, recursively (XY-cut), dropping those smaller than the detector;
by default (``roi_mode='support'``, not in the paper) each partition is then extended down to
the support its object stands on. :func:`salient_depth_partitioning` returns the
full-resolution ``(x, y, w, h)`` rectangles, :func:`run_sdp` also every intermediate (for the
node's overlay, the evaluation and the figures). Invalid depth is handled first by
:mod:`sdp_ros.algorithms.sdp_invalid_depth`, the support extension is
:mod:`sdp_ros.algorithms.sdp_support` and the parameters are
:class:`~sdp_ros.algorithms.sdp_config.SdpConfig`. Pure: numpy + OpenCV, no rclpy.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import functools

import cv2
import numpy as np
import numpy.typing as npt

from sdp_ros.algorithms.sdp_config import SdpConfig, is_int
from sdp_ros.algorithms.sdp_invalid_depth import band_widths, prepare_depth_inplace
from sdp_ros.algorithms.sdp_support import (
    depth_margin,
    reaches_band,
    side_extent,
    support_bottom_u8,
)
from sdp_ros.algorithms.sdp_workspace import Workspace, workspace

__all__ = ['Bounds', 'Rect', 'SdpResult', 'bounding_roi', 'depth_edges', 'downscale_depth',
           'filter_patches', 'patch_counts', 'rois_to_mask', 'run_sdp',
           'salient_depth_partitioning', 'subpartition']

Rect = tuple[int, int, int, int]  # (x, y, w, h) in full-resolution pixels
Bounds = tuple[int, int, int, int]  # (r0, r1, c0, c1) row/column bounds, end exclusive

_SOBEL_GAIN = 8.0  # sum of |weights| on one side of the 3x3 Sobel kernel x 2 (derivative scale)


@dataclass
class SdpResult:
    """The ROIs of one SDP run and every intermediate (downscaled arrays have shape ``(h, w)``).

    Attributes
    ----------
    gamma : int
        Downscale factor used.
    depth_small : ndarray, float32
        Downscaled depth after the invalid-depth handling (metres, all finite).
    edges : ndarray, bool
        Binarised Sobel edge map (Sec. III-A), without the border band.
    filtered : ndarray, bool
        Eq. 1 filtered edge map P_{I'_d}.
    roi : tuple or None
        Eq. 2 bounds ``(r0, r1, c0, c1)`` in downscaled pixels (end exclusive).
    band : ndarray, bool, or None
        Pixels recognised as the border blind band (None: no band).
    parts_small : list of tuple
        Partitions kept, downscaled bounds ``(r0, r1, c0, c1)``; with ``roi_mode='support'``
        ``r1`` includes the support extension and ``c0``, ``c1`` the side extension.
    support_rows : list of int
        Rows added below each kept partition by the support extension (0 in 'paper' mode).
    dropped_small : list of tuple
        Partitions removed for being smaller than the detector's minimum size.
    rois : list of tuple
        Final ``(x, y, w, h)`` full-resolution rectangles (same as the main entry's output).
    """

    gamma: int
    depth_small: np.ndarray
    edges: np.ndarray
    filtered: np.ndarray
    roi: Bounds | None
    band: np.ndarray | None = None
    parts_small: list[Bounds] = field(default_factory=list)
    support_rows: list[int] = field(default_factory=list)
    dropped_small: list[Bounds] = field(default_factory=list)
    rois: list[Rect] = field(default_factory=list)


# --------------------------------------------------------------------------------------------
# Sec. III-A: downscaling and edge detection
# --------------------------------------------------------------------------------------------
def downscale_depth(depth_m: np.ndarray, gamma: int) -> np.ndarray:
    """Downscale a depth map by ``gamma`` by nearest-neighbour sampling (Sec. III-A).

    Pixel ``(i, j)`` of the result is ``depth_m[i * gamma, j * gamma]`` (the top-left pixel of
    each gamma x gamma block), so downscaled pixel ``i`` covers full-resolution rows
    ``[i * gamma, (i + 1) * gamma)``. Sampling (rather than averaging) never mixes a
    foreground and a background depth into a fake intermediate surface and is the fastest
    option (it reads only every gamma-th row; ``cv2.resize(INTER_NEAREST)`` gives the
    identical result).

    Parameters
    ----------
    depth_m : ndarray, shape (H, W)
        Depth in metres (any float dtype; NaN / inf allowed).
    gamma : int
        Downscale factor >= 1.

    Returns
    -------
    ndarray, shape (ceil(H / gamma), ceil(W / gamma)), float32
        A new contiguous array.
    """
    if not is_int(gamma) or gamma < 1:
        raise ValueError(f'gamma must be an int >= 1, got {gamma!r}')
    d = np.asarray(depth_m)
    if d.ndim != 2:
        raise ValueError(f'depth must be 2-D (H, W), got shape {d.shape}')
    return np.array(d[::gamma, ::gamma], dtype=np.float32, order='C')



def depth_edges(depth_small: np.ndarray, cfg: SdpConfig) -> np.ndarray:
    """Binarised 3x3 Sobel edge map of a downscaled depth map (Sec. III-A).

    Parameters
    ----------
    depth_small : ndarray, shape (h, w)
        Downscaled depth, metres; may contain invalid values (handled by
        :func:`~sdp_ros.algorithms.sdp_invalid_depth.prepare_depth`; border-band pixels are
        never edges).
    cfg : SdpConfig
        Uses ``edge_mode``, ``edge_threshold_m``, the depth range and the invalid-depth rules.

    Notes
    -----
    The paper does not give its threshold. Stereo depth noise grows as Z^2 (constant disparity
    noise), so a fixed threshold on |grad Z| floods far range with noise or misses near edges:
    with ``edge_mode='inverse'`` the Sobel runs on 1/Z and a pixel is an edge when
    ``|grad(1/Z)| > edge_threshold_m / (1 m)^2``, i.e. ``|grad Z| > edge_threshold_m (Z / 1 m)^2``;
    ``'log'`` thresholds ``|grad Z| / Z`` and ``'metric'`` |grad Z| itself. The gradient is the
    Sobel response / 8 (a derivative per downscaled pixel), the magnitude the L2 norm of
    (gx, gy). A floor seen from camera height h has an inverse-depth gradient of about
    ``gamma / (f_y h)`` per downscaled pixel (~0.0063 / h 1/m at 90 degrees HFOV, gamma ~
    width / 320), so the default 0.01 keeps floors edge-free for h >~ 0.65 m.

    Returns
    -------
    ndarray, shape (h, w), bool
        True where the gradient magnitude (Sobel / 8, per downscaled pixel, of 1/Z, ln Z or Z
        depending on ``edge_mode``) exceeds the threshold.
    """
    z, band = prepare_depth_inplace(np.array(depth_small, dtype=np.float32), cfg)
    if z is None:
        return np.zeros(np.shape(depth_small), dtype=bool)
    edges = _edges_prepared(z, cfg, workspace(z.shape))
    if band is not None:
        edges &= ~band
    return edges


def _edges_prepared(z: np.ndarray, cfg: SdpConfig, ws: Workspace) -> np.ndarray:
    if cfg.edge_mode == 'inverse':
        f = np.divide(np.float32(1.0), z, out=ws.f)
    elif cfg.edge_mode == 'log':
        f = np.log(z, out=ws.f)
    else:
        f = z
    gx = cv2.Sobel(f, cv2.CV_32F, 1, 0, dst=ws.gx, ksize=3, borderType=cv2.BORDER_REPLICATE)
    gy = cv2.Sobel(f, cv2.CV_32F, 0, 1, dst=ws.gy, ksize=3, borderType=cv2.BORDER_REPLICATE)
    cv2.multiply(gx, gx, dst=gx)
    cv2.multiply(gy, gy, dst=gy)
    cv2.add(gx, gy, dst=gx)
    thr = float((_SOBEL_GAIN * cfg.edge_threshold_m) ** 2)
    return np.greater(gx, thr)


# --------------------------------------------------------------------------------------------
# Sec. III-B: Eq. 1 patch filtering
# --------------------------------------------------------------------------------------------
def patch_counts(edges: np.ndarray, patch: int) -> np.ndarray:
    """Number of edge pixels in each ``patch x patch`` block (Eq. 1's sum of I'_d[alpha, beta]).

    Returns an int array of shape ``(ceil(h / patch), ceil(w / patch))``; border patches are
    partial (counted on their own content).
    """
    e = np.ascontiguousarray(edges, dtype=bool).view(np.uint8)
    if e.size == 0:
        return np.zeros((0, 0), dtype=np.int32)
    return _grid_sums(cv2.integral(e), patch, 0)


def _grid_sums(integral: np.ndarray, patch: int, off: int) -> np.ndarray:
    """Edge counts of the patches of the grid whose first patch starts at ``-off``.

    ``integral`` is ``cv2.integral`` of the (h, w) 0/1 map; patches are clipped to the map
    (partial border patches count their own content). Shape
    ``(ceil((h + off) / patch), ceil((w + off) / patch))``.
    """
    h, w = integral.shape[0] - 1, integral.shape[1] - 1
    if off == 0 and h % patch == 0 and w % patch == 0:
        j = integral[::patch, ::patch]  # a view: the boundaries are every patch-th line
    else:
        rb, cb = _grid_bounds(h, w, patch, off)
        j = integral[rb[:, None], cb]
    a = j[1:] - j[:-1]
    return a[:, 1:] - a[:, :-1]


@functools.lru_cache(maxsize=64)
def _grid_bounds(h: int, w: int, patch: int, off: int) -> tuple[np.ndarray, np.ndarray]:
    """Row and column patch boundaries of the grid starting at ``-off``, clipped to the map
    (cached: the same few image sizes come back every frame)."""
    nr, nc = -(-(h + off) // patch), -(-(w + off) // patch)
    rb = np.minimum(np.maximum(np.arange(nr + 1) * patch - off, 0), h)
    cb = np.minimum(np.maximum(np.arange(nc + 1) * patch - off, 0), w)
    rb.flags.writeable = False
    cb.flags.writeable = False
    return rb, cb


def filter_patches(edges: np.ndarray, patch: int = 5, rho: int = 5,
                   shifted_grid: bool = False) -> np.ndarray:
    """Eq. 1: keep a patch's edges iff the patch holds more than ``rho`` edge pixels.

    ``P(n, m) = I'_d[alpha, beta]`` if ``sum(I'_d[alpha, beta]) > rho`` else empty, for the
    non-overlapping ``patch x patch`` blocks starting at the top-left corner. A patch with
    exactly ``rho`` edge pixels is erased. Partial border patches (size not a multiple of
    ``patch``) follow the same rule on their own content.

    Parameters
    ----------
    edges : ndarray, shape (h, w), bool
        Binary edge map I'_d.
    patch : int
        Patch side (paper: 5).
    rho : int
        Edge sensitivity threshold (paper: 5).
    shifted_grid : bool
        Not in the paper (the function's default False = Eq. 1 literally). Also evaluate Eq. 1
        on a second grid offset by ``patch // 2`` in both axes and keep an edge pixel if its
        patch passes on either grid. Un-thinned 3x3 Sobel edges of a straight step are 2 px
        wide; when the two pixels straddle a patch border each patch holds exactly
        ``rho = 5`` of them and the literal rule erases a strong edge; on the offset grid the
        line lies inside one patch and survives.

    Returns
    -------
    ndarray, shape (h, w), bool
        Filtered edge map P_{I'_d}.
    """
    if not is_int(patch) or patch < 1:
        raise ValueError(f'patch must be an int >= 1, got {patch!r}')
    e = np.ascontiguousarray(edges, dtype=bool)
    if e.ndim != 2:
        raise ValueError(f'edges must be 2-D, got shape {e.shape}')
    if e.size == 0:
        return e.copy()
    return _filter_patches(e, patch, rho, shifted_grid)


def _filter_patches(e: np.ndarray, patch: int, rho: int, shifted_grid: bool) -> np.ndarray:
    """:func:`filter_patches` of a non-empty C-contiguous bool map (a fresh array).

    The literal grid is applied to the whole map; the shifted grid only decides the (few)
    edge pixels the literal grid erased, from the same integral image.
    """
    e8 = e.view(np.uint8)
    integral = cv2.integral(e8)
    out = _keep_grid(e8, _grid_sums(integral, patch, 0) > rho, patch)
    off = patch // 2
    if shifted_grid and off > 0:
        erased = np.greater(e, out).ravel().nonzero()[0]
        if erased.size:
            h, w = e.shape
            keep = _grid_sums(integral, patch, off) > rho
            ri, ci = _grid_index(h, w, patch, off)
            r, c = np.divmod(erased, w)
            out.ravel()[erased[keep[ri[r], ci[c]]]] = True
    return out


@functools.lru_cache(maxsize=64)
def _grid_index(h: int, w: int, patch: int, off: int) -> tuple[np.ndarray, np.ndarray]:
    """Patch row of every pixel row and patch column of every pixel column, for the grid
    starting at ``-off`` (cached, read-only)."""
    ri, ci = (np.arange(h) + off) // patch, (np.arange(w) + off) // patch
    ri.flags.writeable = False
    ci.flags.writeable = False
    return ri, ci


def _keep_grid(e8: np.ndarray, keep: np.ndarray, patch: int) -> np.ndarray:
    """Edge pixels of ``e8`` whose patch of the literal grid is kept: a fresh C-contiguous
    bool (h, w) array."""
    h, w = e8.shape
    nr, nc = keep.shape
    hh, ww = nr * patch, nc * patch
    if (hh, ww) == (h, w):
        src = e8
    else:
        src = cv2.copyMakeBorder(e8, 0, hh - h, 0, ww - w, cv2.BORDER_CONSTANT, value=0)
    keep_cols = np.repeat(keep, patch, axis=1)  # (nr, ww): each patch row, pixel columns
    out = np.logical_and(src.view(bool).reshape(nr, patch, ww), keep_cols[:, None, :])
    out = out.reshape(hh, ww)
    return out if (hh, ww) == (h, w) else np.ascontiguousarray(out[:h, :w])


# --------------------------------------------------------------------------------------------
# Sec. III-C: Eq. 2 ROI and Algorithm 1 subpartitioning
# --------------------------------------------------------------------------------------------
def bounding_roi(mask: np.ndarray) -> Bounds | None:
    """Eq. 2: bounds ``(r0, r1, c0, c1)`` of the non-zero elements of ``mask``.

    ``r0``/``c0`` are the minimum non-zero row/column, ``r1``/``c1`` one past the maximum
    (end exclusive, so ``mask[r0:r1, c0:c1]`` is the ROI). None if ``mask`` is all zero.
    """
    m = np.asarray(mask)
    if m.ndim != 2:
        raise ValueError(f'mask must be 2-D, got shape {m.shape}')
    if m.size == 0:
        return None
    return _bounds(_mask_u8(m))


def _mask_u8(m: np.ndarray) -> np.ndarray:
    """A 2-D mask as a uint8 array OpenCV can read (a view for bool / uint8 masks)."""
    if m.dtype == np.bool_ or m.dtype == np.uint8:
        if m.strides[1] != 1 or m.strides[0] < 1:
            m = np.ascontiguousarray(m)
        return m.view(np.uint8)
    return (m != 0).view(np.uint8)


def _bounds(m8: np.ndarray, r0: int = 0, c0: int = 0) -> Bounds | None:
    """Eq. 2 of a non-empty uint8 mask (``cv2.boundingRect``), offset by ``(r0, c0)``."""
    x, y, bw, bh = cv2.boundingRect(m8)
    if bw == 0:
        return None
    return r0 + y, r0 + y + bh, c0 + x, c0 + x + bw


def subpartition(profile_nonzero: npt.ArrayLike, T: float) -> list[tuple[int, int]]:
    """Algorithm 1 plane sweep over one axis of a partition.

    Sweeps the occupancy profile (``True`` = the column/row holds at least one edge pixel) and
    cuts wherever *more than* ``T`` consecutive entries are empty; gaps of ``<= T`` empty
    entries do not cut. Leading/trailing empty entries are trimmed (Eq. 2 on each part).
    This is the intent of the printed pseudo-code, which is ambiguous (``ROI[N, m]`` should be
    the column ``ROI[:, m]``; ``flag_start_count`` starts false so the first gap's start is
    never emitted; ``sweep_list`` is said to hold the non-zero columns but collects the zero
    ones).

    Parameters
    ----------
    profile_nonzero : ndarray, shape (n,), bool
        Occupancy of each column (or row) of the partition.
    T : float
        Detector's minimum dimension in the same (downscaled) pixel units.

    Returns
    -------
    list of (start, end)
        Index ranges ``[start, end)`` of the parts, in increasing order; empty if the profile
        is all empty.
    """
    p = np.asarray(profile_nonzero, dtype=bool)
    if p.ndim != 1:
        raise ValueError(f'profile must be 1-D, got shape {p.shape}')
    if T < 0:
        raise ValueError(f'T must be >= 0, got {T!r}')
    return _segments(np.flatnonzero(p), T)


def _segments(nz: np.ndarray, T: float) -> list[tuple[int, int]]:
    """:func:`subpartition` from the indices ``nz`` of the occupied entries (ascending)."""
    n = nz.size
    if n == 0:
        return []
    first, last = int(nz[0]), int(nz[-1])
    if last - first + 1 - n <= T:  # fewer empty entries than a cut needs: one part
        return [(first, last + 1)]
    cut = ((nz[1:] - nz[:-1]) > T + 1).nonzero()[0].tolist()  # gaps of > T empty entries
    if not cut:
        return [(first, last + 1)]
    idx = nz.tolist()
    starts = [first] + [idx[c + 1] for c in cut]
    ends = [idx[c] + 1 for c in cut] + [last + 1]
    return list(zip(starts, ends, strict=True))


def _mid_full(offset: int, end: int, next_start: int, gamma: int) -> int:
    """Full-resolution coordinate of the middle of the gap ``[end, next_start)``."""
    return int(round((offset + (end + next_start) / 2.0) * gamma))


def _xy_cut(mask: np.ndarray, roi: Bounds, t_rows: float, t_cols: float, gamma: int,
            full_shape: tuple[int, int], recursive: bool, min_hw: tuple[int, int] = (1, 1)
            ) -> list[tuple[Bounds, Bounds]]:
    """Recursive column/row sweeps (Algorithm 1) on ``mask[roi]``.

    Returns ``(part, cell)`` pairs: ``part`` = tight downscaled bounds of a final partition,
    ``cell`` = the full-resolution ``(y0, y1, x0, x1)`` region it may grow into (borders in
    the middle of the cut gaps). Order is deterministic (depth-first, top-left first). A part
    whose cell is smaller than ``min_hw`` (full-resolution height, width) cannot give a
    rectangle of the detector's size and is not split further (it is returned and dropped by
    the caller; splitting it would only give smaller cells).
    """
    H, W = full_shape
    min_h, min_w = min_hw
    out: list[tuple[Bounds, Bounds]] = []
    # stack items: (bounds, cell, axis (1 = columns, 0 = rows), sweeps left, unsplit streak)
    stack: list[tuple[Bounds, Bounds, int, int, int]] = [
        (roi, (0, H, 0, W), 1, 10 ** 9 if recursive else 2, 0)]
    while stack:
        (r0, r1, c0, c1), cell, axis, left, streak = stack.pop()
        if (left <= 0 or streak >= 2 or cell[1] - cell[0] < min_h
                or cell[3] - cell[2] < min_w):
            out.append(((r0, r1, c0, c1), cell))
            continue
        t = t_cols if axis == 1 else t_rows
        if (c1 - c0 if axis == 1 else r1 - r0) < int(t) + 3:  # too short for a gap > T
            stack.append(((r0, r1, c0, c1), cell, 1 - axis, left - 1, streak + 1))
            continue
        sub = mask[r0:r1, c0:c1]
        prof = cv2.reduce(sub, 1 - axis, cv2.REDUCE_MAX)  # occupancy of the columns / rows
        segs = _segments(prof.view(bool).ravel().nonzero()[0], t)  # 0/1 values
        if len(segs) <= 1:
            stack.append(((r0, r1, c0, c1), cell, 1 - axis, left - 1, streak + 1))
            continue
        offset = c0 if axis == 1 else r0
        lo_full, hi_full = (cell[2], cell[3]) if axis == 1 else (cell[0], cell[1])
        items = []
        for k, (s, e) in enumerate(segs):
            a0 = lo_full if k == 0 else _mid_full(offset, segs[k - 1][1], s, gamma)
            a1 = hi_full if k == len(segs) - 1 else _mid_full(offset, e, segs[k + 1][0], gamma)
            if axis == 1:
                _, y, _, bh = cv2.boundingRect(sub[:, s:e])
                bounds = (r0 + y, r0 + y + bh, offset + s, offset + e)
                new_cell = (cell[0], cell[1], a0, a1)
            else:
                x, _, bw, _ = cv2.boundingRect(sub[s:e, :])
                bounds = (offset + s, offset + e, c0 + x, c0 + x + bw)
                new_cell = (a0, a1, cell[2], cell[3])
            items.append((bounds, new_cell, 1 - axis, left - 1, 0))
        stack.extend(reversed(items))  # pop in increasing order
    return out


# --------------------------------------------------------------------------------------------
# Main entry
# --------------------------------------------------------------------------------------------
def run_sdp(depth_m: np.ndarray, cfg: SdpConfig | None = None) -> SdpResult:
    """Salient Depth Partitioning of one depth map, with every intermediate.

    Downscale (Sec. III-A), invalid depth, Sobel edges, Eq. 1, Eq. 2, then Algorithm 1 with
    T = ``min_width_px / gamma`` for the column sweep and ``min_height_px / gamma`` for the
    row sweep, each part re-bounded tightly. The paper sweeps columns then rows once
    (``recursive_split=False``); by default the sweeps alternate on every part until none
    splits (a recursive XY-cut, which also separates two side-by-side people above a third).
    Each part owns a cell whose borders lie in the middle of the cut gaps; the support
    extension (:func:`~sdp_ros.algorithms.sdp_support.support_bottom`), the sampling pad and
    ``margin_px`` grow a part only inside its cell, so the rectangles never overlap. The
    sampling pad (``roi_mode='support'``) adds ``gamma - 1`` pixels above and left of each
    part: downscaled pixel i samples row ``i * gamma`` only, so an object may begin up to
    gamma - 1 rows higher (bottom and right bounds are exact). With ``roi_mode='support'``
    each part is also widened to the weak outline beside it
    (:func:`~sdp_ros.algorithms.sdp_support.side_extent`, ``side_search_px``) and given a
    context that grows with its depth (``margin_px_per_m``); a part whose edges reach the
    border band extends over it to the image border (its object stands in the sensor's
    invalid strip). Parts whose final rectangle is smaller than ``min_height_px`` x
    ``min_width_px`` are dropped (with a margin, people down to ``min_height_px - 2 *
    margin`` high are kept: the margin is the detector's context).

    Parameters
    ----------
    depth_m : ndarray, shape (H, W)
        Depth in metres, NaN / <= 0 unknown, +inf too far, -inf too close.
    cfg : SdpConfig, optional
        Parameters (default ``SdpConfig()``; :meth:`SdpConfig.paper` for the paper's literal
        algorithm).

    Returns
    -------
    SdpResult
        ``rois`` (what :func:`salient_depth_partitioning` returns) and the intermediates.
    """
    cfg = cfg if cfg is not None else SdpConfig()
    d = np.asarray(depth_m)
    if d.ndim != 2:
        raise ValueError(f'depth must be 2-D (H, W), got shape {d.shape}')
    H, W = d.shape
    if H == 0 or W == 0:
        raise ValueError(f'depth must be non-empty, got shape {d.shape}')
    g = cfg.gamma_for(W)
    small = downscale_depth(d, g)
    z, band = prepare_depth_inplace(small, cfg)  # small is a fresh copy
    if z is None:
        empty = np.zeros(small.shape, dtype=bool)
        filled = np.full(small.shape, np.float32(cfg.max_depth_m), dtype=np.float32)
        return SdpResult(g, filled, empty, empty.copy(), None)
    ws = workspace(z.shape)
    edges = _edges_prepared(z, cfg, ws)
    side = cfg.roi_mode == 'support' and cfg.side_search_px >= g
    if side:  # steps of >= edge_threshold_m: a quarter of the squared Sobel threshold
        weak = np.greater(ws.gx, np.float32((_SOBEL_GAIN * cfg.edge_threshold_m) ** 2 / 4))
    if band is not None:
        np.greater(edges, band, out=edges)  # no edge in the band
        if side:
            np.greater(weak, band, out=weak)
    filtered = _filter_patches(edges, cfg.patch_size, cfg.rho, cfg.eq1_shifted_grid)
    f8 = filtered.view(np.uint8)
    roi = _bounds(f8)
    dbg = SdpResult(g, z, edges, filtered, roi, band)
    if roi is None:
        return dbg
    parts = _xy_cut(f8, roi, cfg.min_height_px / g, cfg.min_width_px / g, g, (H, W),
                    cfg.recursive_split, (cfg.min_height_px, cfg.min_width_px))
    support = cfg.roi_mode == 'support'
    if support:  # inverse depth: the 'inverse' edge map left it in the workspace
        inv = ws.f if cfg.edge_mode == 'inverse' else np.divide(np.float32(1.0), z)
        max_rows = int(round(cfg.support_search_px / g))
        h_small = z.shape[0]
    pad = g - 1 if support else 0  # the sampling step (docstring)
    widths = band_widths(band) if band is not None else None
    if side:
        weak8 = _filter_patches(weak, cfg.patch_size, cfg.rho, cfg.eq1_shifted_grid).view(
            np.uint8)
        side_cols = cfg.side_search_px // g
    rois: list[Rect] = []
    extra: list[int] = []
    for (r0, r1, c0, c1), (cy0, cy1, cx0, cx1) in parts:
        r1s = r1
        if (support and r1 < h_small and max_rows > 0 and cy1 - cy0 >= cfg.min_height_px
                and cx1 - cx0 >= cfg.min_width_px):
            r1s = support_bottom_u8(inv, f8, (r0, r1, c0, c1), cfg.edge_threshold_m, max_rows)
        m = cfg.margin_px
        if support and cfg.margin_px_per_m > 0:
            m += depth_margin(z, f8, (r0, r1, c0, c1), cfg.margin_px_per_m * W / 320.0)
        reach = (False, False)
        if widths is not None:  # an object reaching into the band reaches the border
            reach = reaches_band(f8, (r0, r1, c0, c1), widths)
        if side:
            c0, c1 = side_extent(weak8, (r0, r1, c0, c1), side_cols, cx0 // g, -(-cx1 // g))
            if widths is not None:  # its weak outline may reach the band too
                weak_reach = reaches_band(weak8, (r0, r1, c0, c1), widths)
                reach = (reach[0] or weak_reach[0], reach[1] or weak_reach[1])
        y0, y1 = max(r0 * g - m - pad, cy0, 0), min(r1s * g + m, cy1, H)
        x0 = max(cx0, 0) if reach[0] else max(c0 * g - m - pad, cx0, 0)
        x1 = min(cx1, W) if reach[1] else min(c1 * g + m, cx1, W)
        if y1 - y0 < cfg.min_height_px or x1 - x0 < cfg.min_width_px:
            dbg.dropped_small.append((r0, r1, c0, c1))
            continue
        dbg.parts_small.append((r0, r1s, c0, c1))
        extra.append(r1s - r1)
        rois.append((int(x0), int(y0), int(x1 - x0), int(y1 - y0)))
    order = sorted(range(len(rois)), key=lambda i: (rois[i][0], rois[i][1]))
    dbg.rois = [rois[i] for i in order]
    dbg.parts_small = [dbg.parts_small[i] for i in order]
    dbg.support_rows = [extra[i] for i in order]
    return dbg


def salient_depth_partitioning(depth_m: np.ndarray, cfg: SdpConfig | None = None
                               ) -> list[Rect]:
    """Salient Depth Partitioning (Sec. III, Algorithm 1) of one depth map.

    Parameters
    ----------
    depth_m : ndarray, shape (H, W)
        Depth in metres registered to the colour image; NaN / <= 0 unknown, +inf too far,
        -inf too close.
    cfg : SdpConfig, optional
        Parameters (default ``SdpConfig()``; :meth:`SdpConfig.paper` for the paper's literal
        algorithm).

    Returns
    -------
    list of (x, y, w, h)
        Non-overlapping regions of interest in full-resolution pixels, sorted by (x, y), each
        at least ``min_width_px`` wide and ``min_height_px`` high. Empty when the depth map
        has no salient edges (or only ones too small for the detector).
    """
    return run_sdp(depth_m, cfg).rois


def rois_to_mask(rois: list[Rect] | np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """Rasterise ``(x, y, w, h)`` rectangles into a ``uint8`` mask (255 inside, 0 outside).

    ``shape`` is ``(H, W)`` or ``(H, W, C)`` (only the first two are used); rectangles are
    clipped to the image.
    """
    H, W = int(shape[0]), int(shape[1])
    mask = np.zeros((H, W), dtype=np.uint8)
    for r in rois:
        x, y, w, h = (int(v) for v in r)
        x0, y0 = max(x, 0), max(y, 0)
        x1, y1 = min(x + w, W), min(y + h, H)
        if x1 > x0 and y1 > y0:
            mask[y0:y1, x0:x1] = 255
    return mask
