"""Object candidates from salient regions and a segmentation (ICRA 2015 paper, Sec. III-C).

For each salient region ``s`` the candidate is the union of the segments that overlap ``s`` by
at least ``o`` (paper: 30 %) of the *segment's* own area; identical candidates are kept once
and candidates smaller than a minimum area are dropped. The overlap of every region with every
segment is computed at once as one sparse product (regions x pixels) @ (pixels x segments) per
segmentation, because a cluttered frame has ~150 regions and hundreds of segments and the
per-region loop dominated the pipeline. Pure: numpy, OpenCV and SciPy.
"""
from __future__ import annotations

import cv2
import numpy as np
from scipy import sparse

from sdp_ros.algorithms.salient_regions import _Region

__all__ = ['candidates_from_regions', 'select_segments']


def select_segments(labels: np.ndarray, region: np.ndarray, overlap: float = 0.3,
                    seg_area: np.ndarray | None = None) -> np.ndarray:
    """Segments overlapping a salient region by at least ``overlap`` of their area (III-C).

    Parameters
    ----------
    labels : (H, W) int
        Segment labels; 0 = no segment (never selected).
    region : (H, W) bool
        Salient region.
    overlap : float
        Paper: 0.3 (w.r.t. the segment).
    seg_area : (K + 1,) int, optional
        Precomputed ``bincount(labels)``.

    Returns
    -------
    (K + 1,) bool
        Selected labels; the candidate mask is ``selected[labels]``.
    """
    lab = np.asarray(labels)
    nl = int(lab.max()) + 1
    area = seg_area if seg_area is not None else np.bincount(lab.ravel(), minlength=nl)
    inside = np.bincount(lab[region], minlength=nl)
    sel = (inside > 0) & (inside >= overlap * area)
    sel[0] = False
    return sel


def candidates_from_regions(labels: np.ndarray, regions: list[np.ndarray],
                            overlap: float = 0.3, min_area_px: int = 1) -> list[np.ndarray]:
    """Candidate masks (union of selected segments) for every salient region, deduplicated.

    Parameters
    ----------
    labels : (H, W) int
        Segmentation, 0 = no segment.
    regions : list of (H, W) bool
        Salient regions.
    overlap : float
        Minimum fraction of a segment inside the region (paper 0.3).
    min_area_px : int
        Smaller candidates are dropped.
    """
    regs = [_Region(0, 0, np.asarray(r, dtype=bool)) for r in regions]
    return _candidates(labels, regs, overlap, min_area_px)


def _candidates(labels: np.ndarray, regions: list[_Region], overlap: float,
                min_area_px: int) -> list[np.ndarray]:
    return _candidates_multi([labels], regions, overlap, min_area_px)[0][0]


def _region_matrix(regions: list[_Region], shape: tuple[int, int]) -> sparse.csr_matrix:
    """``(n_regions, H * W)`` 0/1 sparse matrix of the regions' pixels."""
    h, w = shape
    idx = [reg.flat(w) for reg in regions]
    indptr = np.zeros(len(regions) + 1, np.int64)
    if idx:
        indptr[1:] = np.cumsum([a.size for a in idx])
    cols = np.concatenate(idx) if idx else np.zeros(0, np.int64)
    return sparse.csr_matrix((np.ones(cols.size, np.float32), cols, indptr),
                             shape=(len(regions), h * w))


def _candidates_multi(label_list: list[np.ndarray], regions: list[_Region], overlap: float,
                      min_area_px: int, rmat: sparse.csr_matrix | None = None
                      ) -> tuple[list[list[np.ndarray]], list[list[int]]]:
    """Sec. III-C rule for several segmentations at once.

    The overlap of every region with every segment is one sparse product (regions x pixels)
    @ (pixels x segments) per segmentation. Returns, per segmentation, the distinct candidate
    masks (in region order) and the number of segments in each.
    """
    labs = [np.asarray(lab) for lab in label_list]
    outs: list[list[np.ndarray]] = [[] for _ in labs]
    counts: list[list[int]] = [[] for _ in labs]
    if not labs or not regions or labs[0].size == 0:
        return outs, counts
    shape = (int(labs[0].shape[0]), int(labs[0].shape[1]))
    if rmat is None:
        rmat = _region_matrix(regions, shape)
    n_px = shape[0] * shape[1]
    for i, lab in enumerate(labs):
        flat = lab.ravel().astype(np.int64)
        nl = int(flat.max()) + 1
        area = np.bincount(flat, minlength=nl)
        onehot = sparse.csr_matrix((np.ones(n_px, np.float32), flat, np.arange(n_px + 1)),
                                   shape=(n_px, nl))
        inside = (rmat @ onehot).toarray()
        sel = (inside > 0) & (inside >= overlap * area[None, :])
        sel[:, 0] = False
        big = (sel * area[None, :]).sum(axis=1) >= max(1, min_area_px)
        rows = np.flatnonzero(big)
        if rows.size == 0:
            continue
        packed = np.packbits(sel[rows], axis=1)
        _, first = np.unique(packed, axis=0, return_index=True)
        lab8 = lab.astype(np.uint8) if nl <= 256 else None
        lut = np.zeros(256, np.uint8)
        for r in rows[np.sort(first)]:
            ids = np.flatnonzero(sel[r])
            counts[i].append(int(ids.size))
            if lab8 is not None:  # fast table lookup for <= 256 labels
                lut[:] = 0
                lut[ids] = 1
                outs[i].append(cv2.LUT(lab8, lut).view(bool))
            else:
                outs[i].append(sel[r][lab])
    return outs, counts
