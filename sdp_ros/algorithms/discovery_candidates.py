"""The object candidates of one frame: unranked pool, ranked candidates and the discovery result.

Candidate masks are built at the working resolution (a quarter of the frame by default) and
every consumer but the mask images needs only their boxes and areas, so :class:`Candidate`
keeps its working mask with the frame's shared nearest up-sampling maps and computes the exact
full-resolution box and area from them, building the full-resolution mask only on first
access. :class:`CandidatePool` holds what ranking needs (masks, sources, boxes, features), so
that training and evaluation can rank one pool in many ways. Pure: numpy only.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ['Candidate', 'CandidatePool', 'DiscoveryResult', 'upsample_counts']


class Candidate:
    """One ranked object candidate.

    Attributes
    ----------
    mask : (H, W) bool
        Candidate pixels at input resolution. :func:`rank_candidates` keeps the mask at the
        working resolution and up-samples it (nearest) on first access, so a consumer that only
        needs boxes and areas never pays for full-resolution masks.
    score : float
        Ranking score (higher = better; R2: ``-kappa`` in metres; R3: object probability),
        non-increasing with the rank: the candidate's own score capped by the scores ranked
        above it (with ``fusion='nms'`` a demoted duplicate reports at most the score of the
        last candidate before it).
    raw_score : float
        The candidate's own score (equal to ``score`` unless demoted).
    rank : int
        1 = best.
    bbox_xywh : tuple of int
        Bounding box of ``mask``, full-resolution pixels (inclusive bounds, x/y top-left).
    source : str
        Segmentation that produced it ('M1', 'M2' or 'M3').
    features : (d,) float64 or None
        R3 features (when computed; names in :attr:`CandidatePool.feature_names`).
    area_px : int
        Pixels of ``mask``.
    """

    __slots__ = ('_mask', '_work', '_maps', 'score', 'raw_score', 'rank', 'bbox_xywh',
                 'source', 'features', 'area_px')

    def __init__(self, mask: np.ndarray | None = None, score: float = 0.0, rank: int = 0,
                 bbox_xywh: tuple[int, int, int, int] | None = None, source: str = '',
                 features: np.ndarray | None = None, *, work_mask: np.ndarray | None = None,
                 maps: tuple[np.ndarray, np.ndarray] | None = None,
                 raw_score: float | None = None) -> None:
        if (mask is None) == (work_mask is None):
            raise ValueError('give exactly one of mask or work_mask')
        self._mask = None if mask is None else np.asarray(mask, dtype=bool)
        self._work = work_mask
        self._maps = maps
        self.score = float(score)
        self.raw_score = float(score if raw_score is None else raw_score)
        self.rank = int(rank)
        self.source = source
        self.features = features
        if self._mask is not None:
            self.area_px = int(np.count_nonzero(self._mask))
            self.bbox_xywh = bbox_xywh if bbox_xywh is not None else _bbox(self._mask)
        else:
            assert work_mask is not None and maps is not None
            rows, cols = maps  # full-resolution pixels per working row / column
            ys = np.flatnonzero(work_mask.any(axis=1))
            xs = np.flatnonzero(work_mask.any(axis=0))
            self.area_px = int(rows @ work_mask.astype(np.int64) @ cols)
            if ys.size == 0:
                self.bbox_xywh = (0, 0, 0, 0)
            else:
                cr, cc = np.cumsum(rows), np.cumsum(cols)
                y0 = int(cr[ys[0]] - rows[ys[0]])
                x0 = int(cc[xs[0]] - cols[xs[0]])
                self.bbox_xywh = (x0, y0, int(cc[xs[-1]]) - x0, int(cr[ys[-1]]) - y0)

    @property
    def mask(self) -> np.ndarray:
        if self._mask is None:
            assert self._work is not None and self._maps is not None
            rows, cols = self._maps
            self._mask = self._work.repeat(rows, axis=0).repeat(cols, axis=1)
        return self._mask

    @property
    def work_mask(self) -> np.ndarray | None:
        """The mask at working resolution, or None when built at full resolution."""
        return self._work

    @property
    def work_maps(self) -> tuple[np.ndarray, np.ndarray] | None:
        """``(rows, cols)``: full-resolution pixels per working row / column, or None.

        ``mask == work_mask.repeat(rows, axis=0).repeat(cols, axis=1)``; the candidates of one
        frame share the same object.
        """
        return self._maps

    def __repr__(self) -> str:
        return (f'Candidate(rank={self.rank}, score={self.score:.4g}, source={self.source!r}, '
                f'bbox_xywh={self.bbox_xywh}, area_px={self.area_px})')


@dataclass
class DiscoveryResult:
    """Output of :func:`discover_objects`.

    Attributes
    ----------
    saliency : (H, W) float32
        VOCUS2 map in [0, 1], input size.
    candidates : list of Candidate
        Ranked (best first), at most ``top_n``.
    n_regions : int
        Number of distinct salient regions.
    n_candidates_total : int
        Candidates before the ``top_n`` cut.
    """

    saliency: np.ndarray
    candidates: list[Candidate]
    n_regions: int = 0
    n_candidates_total: int = 0


@dataclass
class CandidatePool:
    """Unranked candidates of one frame (:func:`generate_candidates`).

    Attributes
    ----------
    shape : (H, W)
        Input frame size.
    saliency : (H, W) float32
        VOCUS2 map at input size.
    saliency_work : (h, w) float32
        The map at the mask resolution.
    xyz_work : (h, w, 3) float32 or None
        Organised cloud at the mask resolution (metres, NaN invalid), when depth geometry
        was needed.
    masks : list of (h, w) bool
        Candidate masks at the mask resolution.
    sources : list of str
        Segmentation of each candidate.
    n_segments : list of int
        Segments glued into each candidate.
    boxes : (n, 4) float64
        Inclusive ``(x0, y0, x1, y1)`` box of each mask mapped to input pixels.
    features : (n, d) float64 or None
        R3 features (names in ``feature_names``).
    feature_names : tuple of str
    n_regions : int
        Number of distinct salient regions.
    px_scale : float
        Input pixels per mask pixel (geometric mean of both axes).
    """

    shape: tuple[int, int]
    saliency: np.ndarray
    saliency_work: np.ndarray
    xyz_work: np.ndarray | None
    masks: list[np.ndarray]
    sources: list[str]
    n_segments: list[int]
    boxes: np.ndarray
    features: np.ndarray | None
    feature_names: tuple[str, ...] = ()
    n_regions: int = 0
    px_scale: float = 1.0

    def __len__(self) -> int:
        return len(self.masks)

    def subset(self, sources: Sequence[str]) -> CandidatePool:
        """The candidates of the given sources (e.g. the M1 part of an M4 pool), in order."""
        idx = [i for i, s in enumerate(self.sources) if s in sources]
        return CandidatePool(
            self.shape, self.saliency, self.saliency_work, self.xyz_work,
            [self.masks[i] for i in idx], [self.sources[i] for i in idx],
            [self.n_segments[i] for i in idx], self.boxes[idx].reshape(-1, 4),
            None if self.features is None else self.features[idx], self.feature_names,
            self.n_regions, self.px_scale)


def _bbox(mask: np.ndarray) -> tuple[int, int, int, int]:
    ys = np.flatnonzero(mask.any(axis=1))
    xs = np.flatnonzero(mask.any(axis=0))
    if ys.size == 0:
        return (0, 0, 0, 0)
    return (int(xs[0]), int(ys[0]), int(xs[-1] - xs[0] + 1), int(ys[-1] - ys[0] + 1))


def upsample_counts(n_work: int, n_full: int) -> np.ndarray:
    """Full-resolution pixels per working pixel of nearest up-sampling along one axis
    (output pixel ``X`` samples working pixel ``min(floor((X + 0.5) n_work / n_full),
    n_work - 1)``, the nearest up-sampling of the pipeline's label images)."""
    src = np.minimum(((np.arange(n_full) + 0.5) * (n_work / n_full)).astype(np.intp),
                     n_work - 1)
    return np.bincount(src, minlength=n_work).astype(np.int64)
