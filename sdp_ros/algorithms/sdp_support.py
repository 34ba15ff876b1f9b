"""Support extension of SDP partitions: reach down to where an object meets what it stands on.

An object standing on a floor or table meets it without a depth step, so the partition that
Algorithm 1 builds from its depth edges ends a few pixels above the object's base and a
detector given that crop sees an object cut off at the bottom (the paper's most frequent miss
on real tabletop frames). :func:`support_bottom` finds, below a partition, the first rows where
the surface is nearer than the object (the support in front of its base) and returns the
partition's new bottom. Used by :func:`sdp_ros.algorithms.sdp.run_sdp` with
``roi_mode='support'``; not in the paper. Pure: numpy + OpenCV.
"""
from __future__ import annotations

import cv2
import numpy as np

__all__ = ['support_bottom', 'support_bottom_u8']

#: Rows above a partition's bottom whose nearest depth is the object's.
_SUPPORT_ROWS = 3
_KERNEL_1X3 = np.ones((1, 3), np.uint8)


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
