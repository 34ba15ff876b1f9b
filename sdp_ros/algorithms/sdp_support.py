"""Extensions of SDP partitions: down to an object's support, out to its outline and border.

An object standing on a floor or table meets it without a depth step, so the partition that
Algorithm 1 builds from its depth edges ends a few pixels above the object's base and a
detector given that crop sees an object cut off at the bottom (the paper's most frequent miss
on real tabletop frames). :func:`support_bottom` finds, below a partition, the first rows where
the surface is nearer than the object (the support in front of its base) and returns the
partition's new bottom. An object beside a surface only a little behind it (a person by a
wall) has a side outline too weak for the edge test, so its partition ends inside the object:
:func:`side_extent` widens it to the outline seen with a lower threshold;
:func:`depth_margin` adds context growing with range and :func:`reaches_band` tells an object
standing in the sensor's border band from background beside it. All are used by
:func:`sdp_ros.algorithms.sdp.run_sdp` with ``roi_mode='support'``; not in the paper. Pure:
numpy + OpenCV.
"""
from __future__ import annotations

import cv2
import numpy as np

__all__ = ['depth_margin', 'reaches_band', 'side_extent', 'support_bottom', 'support_bottom_u8']

#: Rows above a partition's bottom whose nearest depth is the object's.
_SUPPORT_ROWS = 3
_KERNEL_1X3 = np.ones((1, 3), np.uint8)
_KERNEL_3X3 = np.ones((3, 3), np.uint8)


def support_bottom(inv_depth: np.ndarray, filtered: np.ndarray,
                   part: tuple[int, int, int, int], tol: float, max_rows: int) -> int:
    """Bottom row (exclusive) of a partition extended down to its object's support.

    An object standing on a floor or table meets it without a depth step, so the partition
    of its depth edges ends a few pixels above the object's base (its outline fades as the
    support behind it comes as near as the object). Below the partition the columns of the
    object's bottom edge show the rest of the object at the object's own depth, then the
    support *in front of* it. The base is the first row where the support is nearer than the
    object: for every column c in the span of the edge pixels in the partition's last
    ``_SUPPORT_ROWS`` rows, the object's inverse depth is ``q_ref(c)`` = the largest 1/Z in
    those rows within one column of c (the near side of the edge); walking down from the
    partition's bottom, the base is the first row with ``1/Z > q_ref(c) + tol``. The
    partition ends one row below the lowest base found within ``max_rows`` rows; columns that
    find none (nothing nearer below: the object is not standing on anything visible) do not
    extend it.

    Parameters
    ----------
    inv_depth : ndarray, shape (h, w), float32
        Downscaled inverse depth 1/Z (1/m) after the invalid-depth handling.
    filtered : ndarray, shape (h, w), bool
        Eq. 1 filtered edge map.
    part : (r0, r1, c0, c1)
        Partition bounds in downscaled pixels (end exclusive).
    tol : float
        How much nearer (1/m of inverse depth) the support must be than the object;
        ``edge_threshold_m`` (1 cm at 1 m, 4 cm at 2 m, 25 cm at 5 m).
    max_rows : int
        Rows searched below the partition.

    Returns
    -------
    int
        New end row ``>= r1`` (``<= h``).
    """
    r0, r1, c0, c1 = part
    h, w = inv_depth.shape
    if r1 >= h or max_rows <= 0:
        return r1
    f8 = np.ascontiguousarray(filtered, dtype=bool).view(np.uint8)
    return support_bottom_u8(inv_depth, f8, part, tol, max_rows)


def support_bottom_u8(inv: np.ndarray, f8: np.ndarray, part: tuple[int, int, int, int],
                      tol: float, max_rows: int) -> int:
    """:func:`support_bottom` with ``f8`` the filtered map as uint8, ``r1 < h``."""
    r0, r1, c0, c1 = part
    h, w = inv.shape
    lo = max(r1 - _SUPPORT_ROWS, r0)
    x, _, bw, _ = cv2.boundingRect(f8[lo:r1, c0:c1])
    if bw == 0:
        return r1
    a, b = c0 + x, c0 + x + bw
    a0, a1 = max(a - 1, 0), min(b + 1, w)
    nearest = cv2.reduce(inv[lo:r1, a0:a1], 0, cv2.REDUCE_MAX)  # (1, a1 - a0)
    nearest = cv2.dilate(nearest, _KERNEL_1X3, borderType=cv2.BORDER_REPLICATE)
    near = nearest[0, a - a0:b - a0] + np.float32(tol)
    below = inv[r1:min(r1 + max_rows, h), a:b]
    hit = below > near
    if not hit.any():
        return r1
    # the lowest first hit (columns without one give row 0, never more than a real hit)
    return min(h, r1 + int(hit.argmax(axis=0).max()) + 1)


def side_extent(weak8: np.ndarray, part: tuple[int, int, int, int], max_cols: int,
                lo: int, hi: int) -> tuple[int, int]:
    """Columns ``(c0, c1)`` of a partition widened to the weak outline beside it.

    The edge test needs a depth step of twice ``edge_threshold_m`` (the 3x3 Sobel sees half
    of a one-pixel step), so the side of a person 0.2 m in front of a wall at 3.4 m (or
    0.5 m at 6 m) is no edge and the partition ends at the nearest interior edge, inside the
    person. ``weak8`` is the Eq. 1 filtered map of the steps of at least ``edge_threshold_m``
    itself (half the Sobel threshold): the partition's left (right) end moves to the
    outermost weak edge pixel in its rows within ``max_cols`` columns of it (and within
    ``[lo, hi)``, its cell). Not in the paper.

    Parameters
    ----------
    weak8 : ndarray, shape (h, w), uint8
        Filtered weak-edge map (0 / 1), downscaled pixels.
    part : (r0, r1, c0, c1)
        Partition bounds in downscaled pixels (end exclusive).
    max_cols : int
        Widest extension per side, downscaled pixels (0: none).
    lo, hi : int
        Column range the partition may grow into (its cell).

    Returns
    -------
    (int, int)
        New ``c0 <= part[2]`` and ``c1 >= part[3]``.
    """
    r0, r1, c0, c1 = part
    if max_cols <= 0:
        return c0, c1
    a = max(c0 - max_cols, lo, 0)
    if a < c0:
        x, _, bw, _ = cv2.boundingRect(weak8[r0:r1, a:c0])
        if bw:
            c0 = a + x
    b = min(c1 + max_cols, hi, weak8.shape[1])
    if b > c1:
        x, _, bw, _ = cv2.boundingRect(weak8[r0:r1, c1:b])
        if bw:
            c1 = c1 + x + bw
    return c0, c1


def depth_margin(z: np.ndarray, f8: np.ndarray, part: tuple[int, int, int, int],
                 per_m: float) -> int:
    """``margin_px_per_m``: ``per_m * Z`` full-resolution pixels, Z (metres) the median over
    the partition's filtered edge pixels of the nearest depth around each (3 x 3): the
    object's side of its edges, not the background's."""
    r0, r1, c0, c1 = part
    near = cv2.erode(z[r0:r1, c0:c1], _KERNEL_3X3, borderType=cv2.BORDER_REPLICATE)
    zs = near[f8[r0:r1, c0:c1] > 0]
    return int(round(per_m * float(np.median(zs)))) if zs.size else 0


def reaches_band(f8: np.ndarray, part: tuple[int, int, int, int],
                 widths: tuple[np.ndarray, np.ndarray]) -> tuple[bool, bool]:
    """Whether a partition's edges reach the border band on its left / right side.

    The band's pixels are unknown and take the depth of the first valid pixel of their row,
    and their edges are dropped (the band's rim is no object), so the outline of an object
    standing in the band (a person cut by the Kinect's invalid strip) stops where the band
    ends. A partition whose outermost column holds an edge pixel within one pixel of the
    band's inner end, in a row where the band has pixels, has valid foreground depth next to
    the band: its object continues into it, so its ROI must extend over the band to the image
    border. A band next to the background (wall, table, far space) has no edge there.
    """
    r0, r1, c0, c1 = part
    w = f8.shape[1]
    left_w, right_w = widths[0][r0:r1], widths[1][r0:r1]
    left = bool(np.any((left_w > 0) & (c0 <= left_w + 1) & (f8[r0:r1, c0] > 0)))
    right = bool(np.any((right_w > 0) & (c1 >= w - right_w - 1) & (f8[r0:r1, c1 - 1] > 0)))
    return left, right
