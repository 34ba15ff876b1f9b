"""Salient blobs of a saliency map: local maxima and seeded region growing (ICRA 2015 paper,
Sec. III-A).

A local maximum ``l`` is a pixel or plateau larger than all its 8 neighbours; from each one,
for every fraction ``t`` (paper: 0.6 and 0.7), the region is the 8-connected set of pixels
``p`` reachable from ``l`` with ``sal(l) >= sal(p) >= t * sal(l)``. The object-discovery
pipeline glues segments to these regions (:mod:`sdp_ros.algorithms.segment_selection`), so the
regions are kept as crops of their bounding rectangles (``_Region``) rather than full-frame
masks: the candidate step needs only their pixel indices. Pure: numpy and OpenCV.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ['local_maxima', 'salient_regions']


def local_maxima(sal: np.ndarray, min_value: float = 0.0) -> np.ndarray:
    """Local maxima of a saliency map (paper Sec. III-A).

    A local maximum is a pixel, or a connected plateau of equal pixels, larger than all of
    its 8 neighbours.

    Parameters
    ----------
    sal : (H, W) float32
    min_value : float
        Maxima below this value are ignored.

    Returns
    -------
    (N, 2) intp
        One ``(row, col)`` per maximum, sorted by decreasing saliency (ties: raster order).
    """
    s = np.ascontiguousarray(sal, dtype=np.float32)
    mx = cv2.dilate(s, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_REPLICATE)
    cand = (s >= mx) & (s >= min_value)
    if not cand.any():
        return np.zeros((0, 2), np.intp)
    n, lab = cv2.connectedComponents(cand.astype(np.uint8), connectivity=8)
    lab = lab.astype(np.int32)
    pos = np.flatnonzero(cand.ravel())  # raster order
    first = np.zeros(n, np.intp)
    _, idx = np.unique(lab.ravel()[pos], return_index=True)  # labels 1..n-1
    first[1:] = pos[idx]
    value = s.ravel()[first]
    # a plateau with an equal-valued non-maximal neighbour is not a maximum
    good = np.ones(n, bool)
    good[0] = False
    hh, ww = s.shape
    sp = np.pad(s, 1, mode='edge')
    cp = np.pad(cand, 1, mode='edge')
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dy == 0 and dx == 0:
                continue
            sq = sp[1 + dy:1 + dy + hh, 1 + dx:1 + dx + ww]
            cq = cp[1 + dy:1 + dy + hh, 1 + dx:1 + dx + ww]
            bad = cand & ~cq & (sq == s)
            if bad.any():
                good[np.unique(lab[bad])] = False
    ids = np.flatnonzero(good)
    seeds = np.stack(np.unravel_index(first[ids], s.shape), axis=1).astype(np.intp)
    order = np.lexsort((first[ids], -value[ids]))
    return seeds[order]


@dataclass(frozen=True)
class _Region:
    """Salient region as a crop: ``mask`` covers rows ``y0:y0+h``, cols ``x0:x0+w``;
    ``idx`` are its flat pixel indices in the full map (row-major, sorted)."""

    y0: int
    x0: int
    mask: np.ndarray
    idx: np.ndarray | None = None

    def full(self, shape: tuple[int, int]) -> np.ndarray:
        out = np.zeros(shape, bool)
        h, w = self.mask.shape
        out[self.y0:self.y0 + h, self.x0:self.x0 + w] = self.mask
        return out

    def flat(self, width: int) -> np.ndarray:
        if self.idx is not None:
            return self.idx
        ys, xs = np.nonzero(self.mask)
        return (ys + self.y0) * width + (xs + self.x0)


def _grow_regions(sal: np.ndarray, thresholds: tuple[float, ...], min_seed_saliency: float,
                  max_seeds: int | None) -> list[_Region]:
    s = np.ascontiguousarray(sal, dtype=np.float32)
    h, w = s.shape
    seeds = local_maxima(s, min_seed_saliency)
    if max_seeds is not None:
        seeds = seeds[:max_seeds]
    out: list[_Region] = []
    # duplicates (another seed of the same plateau, or t = 0.6 and 0.7 filling alike) have
    # the same rectangle and area; only then are the pixels compared
    seen: dict[tuple[int, int, int, int, int], list[bytes]] = {}
    flags = 8 | cv2.FLOODFILL_FIXED_RANGE | cv2.FLOODFILL_MASK_ONLY | (1 << 8)
    mask = np.zeros((h + 2, w + 2), np.uint8)
    for r, c in seeds:
        v = float(s[r, c])
        if v <= 0:
            continue
        for t in thresholds:
            area, _, _, rect = cv2.floodFill(s, mask, (int(c), int(r)), 0.0, (1.0 - t) * v,
                                             0.0, flags)
            x0, y0, rw, rh = (int(q) for q in rect)
            win = mask[1 + y0:1 + y0 + rh, 1 + x0:1 + x0 + rw]
            crop = win > 0
            win[:] = 0  # the fill only touched this rectangle: mask is clean again
            key = (x0, y0, rw, rh, int(area))
            raw = crop.tobytes()
            same = seen.setdefault(key, [])
            if raw in same:
                continue
            same.append(raw)
            out.append(_Region(y0, x0, crop))
    return out


def salient_regions(sal: np.ndarray, thresholds: tuple[float, ...] = (0.6, 0.7),
                    min_seed_saliency: float = 0.0,
                    max_seeds: int | None = None) -> list[np.ndarray]:
    """Salient regions by seeded region growing from every local maximum (Sec. III-A).

    For a maximum ``l`` and each ``t``, the region is the 8-connected set of pixels reachable
    from ``l`` with ``sal(l) >= sal(p) >= t * sal(l)``. Duplicate regions are returned once.

    Parameters
    ----------
    sal : (H, W) float32
        Saliency map in [0, 1].
    thresholds : tuple of float
        Values of ``t`` (paper: 0.6, 0.7).
    min_seed_saliency : float
        Ignore maxima below this saliency.
    max_seeds : int, optional
        Grow only the most salient maxima.

    Returns
    -------
    list of (H, W) bool
        Regions ordered by seed (most salient first), then by threshold.
    """
    shape = (int(sal.shape[0]), int(sal.shape[1]))
    return [r.full(shape) for r in _grow_regions(sal, thresholds, min_seed_saliency, max_seeds)]
