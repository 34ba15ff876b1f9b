"""Saliency-based object discovery on RGB-D with late fusion (ICRA 2015 paper, Sec. III).

Pure module (no rclpy). Pipeline of :func:`discover_objects` (Fig. 2 of the paper), split into
:func:`generate_candidates` (steps 1-4) and :func:`rank_candidates` (step 5):

1. **Saliency** (Sec. III-A): VOCUS2 map ``sal(x, y)`` (:mod:`sdp_ros.algorithms.vocus2`).
2. **Salient blobs** (Sec. III-A): local maxima ``l`` of ``sal`` (a pixel or plateau larger
   than all its 8 neighbours); seeded region growing from each maximum over the pixels with
   ``sal(l) >= sal(p) >= t * sal(l)``, for every ``t`` in ``thresholds = (0.6, 0.7)``.
3. **Segmentation** (Sec. III-B): M1 Felzenszwalb-Huttenlocher on colour (k = 200);
   M2 planar surface-patch clustering on depth; M3 RGB-D supervoxels (early fusion);
   M4 late fusion = the candidates of M1 and of M2 together.
4. **Candidates** (Sec. III-C): for each salient region ``s`` the union of the segments that
   overlap ``s`` by at least ``o = 30 %`` of the *segment's* area.
5. **Ranking** (Sec. III-D): R1 ``avg_saliency * sqrt(area)``; R2 3D convexity (Eqs. 1-2,
   lower kappa = more convex = better, score ``-kappa``); R3 SVM object probability on the
   features of :mod:`sdp_ros.algorithms.discovery_ranking`.

**Departures from the paper** (each a config value; the paper's version stays available;
measured on the real Kinect sets ``mosd_dev`` + ``mosd_clutter_dev`` with scene-disjoint
cross-validation, numbers and commands in docs/results/discovery.md):

* **Fusion** (``fusion``). The paper merges the M1 and M2 candidate pools and sorts them by
  score (``fusion='pool'``). On cluttered real scenes that made M4 *worse* than M1 or M2
  alone: the colour and the depth version of the same object both rank high, so copies fill
  the first slots (78 % of M4's top 20 were box-IoU > 0.5 copies of a better candidate).
  ``fusion='nms'`` (default) sorts by score and then moves every candidate whose bounding box
  overlaps a better-ranked *kept* candidate by IoU > ``nms_iou = 0.5`` behind all kept
  candidates (greedy non-maximum suppression across sources, duplicates demoted, not
  dropped). 0.5 is the evaluation's own criterion: a candidate that overlaps a better one that
  much cannot match a different object's box, so a duplicate never takes a slot from a
  distinct object; the demoted copies still fill the list when the distinct candidates run
  out. One SVM scores the candidates of every source (its features include the source), so
  the fused scores are comparable without a per-source calibration. Applied within one
  source too (M1 alone has near-duplicates from overlapping salient regions).
* **Object hypotheses** (``segment_candidates``). M2 and M3 also build the convex groups of
  their segments (:func:`sdp_ros.algorithms.segmentation3d.convex_groups`: adjacent surfaces
  joined across convex edges, split at concave ones such as an object standing on the table);
  the groups are glued with the salient regions like the segments and every group is a
  candidate by itself. On the cluttered frames this raised the share of objects that some M2
  candidate matches from 0.74 to 0.95.
* **Curved surfaces**: M2 fills the points the planar model leaves as noise
  (``SurfaceClusterConfig.fill_gaps``).
* **R3 features and training**: see :mod:`sdp_ros.algorithms.discovery_ranking` and
  :mod:`sdp_ros.evaluation.discovery_training`.

Not specified by the paper (documented choices):

* Identical candidates (same segment set) are merged. With ``fusion='pool'``, after ranking,
  a candidate whose mask IoU with a better-ranked one exceeds ``dedup_iou = 0.9`` is dropped
  (with ``'nms'`` such copies are demoted like every duplicate).
* Speed: frames wider than ``work_width = 640`` are first scaled to that width (colour by
  area averaging, depth by nearest sampling, intrinsics scaled), like saliency_node's working
  resolution; the candidate masks are mapped back to the input size. On the (scaled) frame,
  the saliency map is computed at full resolution; blobs and the candidate masks work at
  ``work_scale = 0.25`` (160x120 for VGA), Felzenszwalb at ``felz_scale`` (1/4 by default;
  the segment labels are up-sampled by nearest neighbour), M2/M3 on a 4x subsampled depth
  grid. Output masks are up-sampled (nearest) to the input size.
* Seeds need ``sal >= min_seed_saliency = 0.05`` and at most ``max_seeds = 150`` maxima
  (most salient first) are grown; candidates smaller than ``min_candidate_frac`` of the image
  are dropped.
* Felzenszwalb ``sigma = 0.5`` and ``min_size = 20`` (the authors' reference values; the
  paper only gives k); ``min_size`` is in pixels of the segmentation resolution.
* Any frame shape is accepted: frames too small for a segmentation grid give no candidates
  (an empty result); an empty (0-pixel) frame is a ``ValueError``.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
import math
from pathlib import Path

import cv2
import numpy as np
from scipy import sparse

from sdp_ros.algorithms.camera import Intrinsics
from sdp_ros.algorithms.discovery_ranking import (
    FEATURE_NAMES,
    SvmModel,
    default_svm_model_path,
    pool_features,
)
from sdp_ros.algorithms.params import param
from sdp_ros.algorithms.segmentation3d import (
    SupervoxelConfig,
    SurfaceClusterConfig,
    backproject,
    convexity_3d,
    supervoxel_segmentation,
    surface_segmentation,
)
from sdp_ros.algorithms.vocus2 import Vocus2Config, vocus2_saliency

__all__ = [
    'FUSIONS',
    'METHODS',
    'RANKINGS',
    'Candidate',
    'CandidatePool',
    'DiscoveryConfig',
    'DiscoveryResult',
    'box_iou',
    'candidates_from_regions',
    'default_svm_model_path',
    'discover_objects',
    'felzenszwalb_segments',
    'fuse_ranking',
    'generate_candidates',
    'local_maxima',
    'nms_masks',
    'rank_candidates',
    'score_r1',
    'score_r2',
    'salient_regions',
    'select_segments',
]

METHODS = ('M1', 'M2', 'M3', 'M4')
RANKINGS = ('R1', 'R2', 'R3')
FUSIONS = ('nms', 'pool')
#: Segmentations whose candidates each method ranks.
SOURCES = {'M1': ('M1',), 'M2': ('M2',), 'M3': ('M3',), 'M4': ('M1', 'M2')}


@dataclass(frozen=True)
class DiscoveryConfig:
    """Parameters of :func:`discover_objects` (paper values where the paper gives them).

    Attributes
    ----------
    method : str
        Segmentation: 'M1' colour, 'M2' depth, 'M3' RGB-D early fusion, 'M4' late fusion.
    ranking : str
        'R1' saliency x sqrt(area), 'R2' 3D convexity, 'R3' SVM (the paper's best).
    top_n : int
        Number of ranked candidates returned.
    thresholds : tuple of float
        Region-growing fractions ``t`` of the seed saliency (paper: 0.6 and 0.7).
    overlap : float
        Minimum fraction of a segment inside a salient region (paper: o = 30 %).
    felz_k, felz_sigma, felz_min_size : float, float, int
        Felzenszwalb-Huttenlocher parameters (paper: k = 200).
    felz_scale : float
        Resolution of the Felzenszwalb segmentation relative to the (working) frame.
    work_scale : float
        Resolution of blobs / candidate masks relative to the (working) frame.
    work_width : int
        Frames wider than this are processed at this width (aspect kept) and the masks are
        mapped back; narrower frames are processed as they are.
    fusion : str
        'nms' (default): sorted by score, candidates whose box IoU with a better-ranked kept
        one exceeds ``nms_iou`` are moved behind all kept ones; 'pool': the paper's merged
        pool sorted by score (see the module docstring).
    nms_iou : float
        Box IoU above which a candidate is a duplicate of a better one (``fusion='nms'``).
    min_score : float
        R3 with ``fusion='nms'``: distinct candidates whose (fused) object probability is
        below this are ranked among the duplicates, by score (:func:`fuse_ranking`).
    dedup_iou : float
        Near-duplicate mask IoU above which the lower-ranked candidate is dropped
        (``fusion='pool'``; 1 = keep all).
    segment_candidates : bool
        M2 / M3 also use the convex groups of their segments (object hypotheses): glued with
        the salient regions and each a candidate by itself (default True; False = the
        paper's segments only).
    min_seed_saliency : float
        Minimum saliency of a local maximum to seed a region.
    max_seeds : int
        At most this many (most salient) maxima are grown.
    min_candidate_frac : float
        Minimum candidate area as a fraction of the image.
    vocus2 : Vocus2Config
        Saliency parameters (default: VOCUS2's cluttered-indoor preset, sigmas 2 / 6).
    surface : SurfaceClusterConfig
        M2 parameters.
    supervoxel : SupervoxelConfig
        M3 parameters.
    svm_model_path : str or None
        R3 model JSON; ``None`` = :func:`default_svm_model_path`.
    return_features : bool
        Attach every R3 feature (:data:`FEATURE_NAMES`) to every candidate (training).
    """

    method: str = param('M4', "segmentation (Sec. III-B): 'M1' colour (Felzenszwalb-"
                        "Huttenlocher), 'M2' depth (planar surface patches), 'M3' RGB-D "
                        "supervoxels (early fusion), 'M4' late fusion of M1 and M2",
                        choices=METHODS)
    ranking: str = param('R3', "ranking (Sec. III-D): 'R1' mean saliency x sqrt(area), 'R2' "
                         "3D convexity (Eqs. 1-2), 'R3' SVM object probability (the paper's "
                         'best; needs svm_model_path)', choices=RANKINGS)
    top_n: int = param(50, 'ranked candidates returned per frame (best first)',
                       min=1, max=1000)
    thresholds: tuple[float, ...] = param(
        (0.6, 0.7), 'comma-separated region-growing fractions t of the seed saliency '
        '(Sec. III-A: sal(l) >= sal(p) >= t sal(l)), each in (0, 1) (paper: 0.6,0.7)',
        ros_default='0.6,0.7')
    overlap: float = param(0.3, 'minimum fraction o of a segment inside a salient region '
                           'for it to join the candidate (Sec. III-C), (0, 1] (paper: 0.3)',
                           min=0.0, max=1.0)
    felz_k: float = param(200.0, 'M1 Felzenszwalb-Huttenlocher threshold k, > 0 (paper: 200)',
                          min=0.0, max=1.0e6)
    felz_sigma: float = param(0.5, 'M1 Gaussian pre-smoothing, pixels of the segmentation '
                              "resolution (the authors' reference value)", min=0.0, max=20.0)
    felz_min_size: int = param(20, 'M1 minimum segment size, pixels of the segmentation '
                               'resolution', min=1, max=1000000)
    felz_scale: float = param(0.25, 'M1 segmentation resolution relative to the working '
                              'frame, (0, 1] (labels up-sampled by nearest neighbour)',
                              min=0.0, max=1.0)
    work_scale: float = param(0.25, 'resolution of salient blobs and candidate masks '
                              'relative to the working frame, (0, 1] (output masks are '
                              'up-sampled, nearest)', min=0.0, max=1.0)
    work_width: int = param(640, 'frames wider than this many pixels are processed at this '
                            'width (aspect kept) and the masks mapped back to the input size',
                            min=16, max=8192)
    fusion: str = param('nms', "ranking of the candidates: 'nms' = a candidate whose box "
                        'IoU with a better-ranked kept one exceeds nms_iou is a duplicate, '
                        "ranked after all distinct ones (default), 'pool' = the paper's merged "
                        'pool sorted by score', choices=FUSIONS)
    nms_iou: float = param(0.5, "box IoU above which a candidate duplicates a better one "
                           "(fusion 'nms'), (0, 1]", min=0.0, max=1.0)
    min_score: float = param(0.1, "R3 with fusion 'nms': distinct candidates whose object "
                             'probability is below this rank among the duplicates, by score, '
                             '[0, 1]', min=0.0, max=1.0)
    dedup_iou: float = param(0.9, "fusion 'pool': a candidate whose mask IoU with a better "
                             'one exceeds this is dropped, (0, 1] (1 = keep all)',
                             min=0.0, max=1.0)
    segment_candidates: bool = param(True, 'M2 / M3 also use the convex groups of their '
                                     'segments (object hypotheses): glued with the salient '
                                     "regions and each a candidate (false = the paper's "
                                     'segments only)')
    min_seed_saliency: float = param(0.05, 'minimum saliency of a local maximum to seed a '
                                     'region, [0, 1)', min=0.0, max=1.0)
    max_seeds: int = param(150, 'at most this many (most salient) maxima are grown',
                           min=1, max=100000)
    min_candidate_frac: float = param(2e-4, 'minimum candidate area, fraction of the image '
                                      'area, [0, 1)', min=0.0, max=1.0)
    vocus2: Vocus2Config = field(default_factory=Vocus2Config.cluttered_indoor)
    surface: SurfaceClusterConfig = field(default_factory=SurfaceClusterConfig)
    supervoxel: SupervoxelConfig = field(default_factory=SupervoxelConfig)
    svm_model_path: str | None = param(
        None, "R3 model JSON; '' = <share>/sdp_ros/config/discovery_svm.json of the installed "
        "package (ament index), else the source tree's config/discovery_svm.json",
        ros_default='')
    return_features: bool = False

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f'method must be one of {METHODS}, got {self.method!r}')
        if self.ranking not in RANKINGS:
            raise ValueError(f'ranking must be one of {RANKINGS}, got {self.ranking!r}')
        if self.fusion not in FUSIONS:
            raise ValueError(f'fusion must be one of {FUSIONS}, got {self.fusion!r}')
        if self.top_n < 1:
            raise ValueError(f'top_n must be >= 1, got {self.top_n}')
        if not self.thresholds or not all(0.0 < t < 1.0 for t in self.thresholds):
            raise ValueError(f'thresholds must be non-empty, each in (0, 1): {self.thresholds}')
        if not 0.0 < self.overlap <= 1.0:
            raise ValueError(f'overlap must be in (0, 1], got {self.overlap}')
        if self.felz_k <= 0 or self.felz_sigma < 0 or self.felz_min_size < 1:
            raise ValueError('felz_k must be > 0, felz_sigma >= 0, felz_min_size >= 1')
        for name in ('felz_scale', 'work_scale'):
            v = getattr(self, name)
            if not 0.0 < v <= 1.0:
                raise ValueError(f'{name} must be in (0, 1], got {v}')
        if self.work_width < 16:
            raise ValueError(f'work_width must be >= 16, got {self.work_width}')
        for name in ('dedup_iou', 'nms_iou'):
            v = getattr(self, name)
            if not 0.0 < v <= 1.0:
                raise ValueError(f'{name} must be in (0, 1], got {v}')
        if not 0.0 <= self.min_score <= 1.0:
            raise ValueError(f'min_score must be in [0, 1], got {self.min_score}')
        if not 0.0 <= self.min_seed_saliency < 1.0:
            raise ValueError(
                f'min_seed_saliency must be in [0, 1), got {self.min_seed_saliency}')
        if self.max_seeds < 1:
            raise ValueError(f'max_seeds must be >= 1, got {self.max_seeds}')
        if not 0.0 <= self.min_candidate_frac < 1.0:
            raise ValueError(
                f'min_candidate_frac must be in [0, 1), got {self.min_candidate_frac}')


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


# ----------------------------------------------------------------------------- salient blobs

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


# ----------------------------------------------------------------------------- segmentation

def felzenszwalb_segments(bgr: np.ndarray, k: float = 200.0, sigma: float = 0.5,
                          min_size: int = 20) -> np.ndarray:
    """Method M1: Felzenszwalb-Huttenlocher graph segmentation [5] of the colour image.

    Returns
    -------
    (H, W) int32
        Segment labels 1..K (0 unused).
    """
    from skimage.segmentation import felzenszwalb

    rgb = np.ascontiguousarray(bgr[..., ::-1])
    lab = felzenszwalb(rgb, scale=float(k), sigma=float(sigma), min_size=int(min_size))
    return np.asarray(lab, dtype=np.int32) + 1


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


# ----------------------------------------------------------------------------- ranking

def score_r1(mask: np.ndarray, sal: np.ndarray, area_scale: float = 1.0) -> float:
    """R1: ``avg_saliency(p) * sqrt(area(p))`` (Sec. III-D); area in pixels x ``area_scale``."""
    m = np.asarray(mask, dtype=bool)
    n = int(m.sum())
    if n == 0:
        return 0.0
    return float(sal[m].mean()) * math.sqrt(n * area_scale)


#: R2 score of a candidate whose 3D convexity cannot be measured (< 4 valid points, or a
#: degenerate point set): below every measurable ``-kappa``, so it ranks last, yet finite, so
#: that it survives float32 tables and JSON (``-inf`` does neither).
R2_UNMEASURABLE = -float(np.finfo(np.float32).max)


def score_r2(mask: np.ndarray, xyz: np.ndarray) -> float:
    """R2: ``-kappa`` (Eqs. 1-2); higher = more convex. :data:`R2_UNMEASURABLE` without a
    measurable convexity."""
    pts = xyz[np.asarray(mask, dtype=bool)]
    k = convexity_3d(pts)
    return -k if math.isfinite(k) else R2_UNMEASURABLE


def nms_masks(masks: list[np.ndarray], iou_thr: float) -> list[int]:
    """Greedy duplicate removal: indices (in input order = rank order) kept.

    A mask is dropped if its IoU with an already kept mask is > ``iou_thr``. Only pairs whose
    area ratio could reach that IoU (``min / max > iou_thr``) and whose boxes intersect are
    compared, on the union of their boxes.
    """
    if not masks:
        return []
    area = np.array([int(m.sum()) for m in masks], np.int64)
    boxes = []
    for m in masks:
        ys = np.flatnonzero(m.any(axis=1))
        xs = np.flatnonzero(m.any(axis=0))
        boxes.append((ys[0], ys[-1] + 1, xs[0], xs[-1] + 1) if ys.size else (0, 0, 0, 0))
    keep: list[int] = []
    for i, mi in enumerate(masks):
        dup = False
        for j in keep:
            lo, hi = sorted((area[i], area[j]))
            if hi == 0 or lo / hi <= iou_thr:
                continue
            bi, bj = boxes[i], boxes[j]
            y0, y1 = min(bi[0], bj[0]), max(bi[1], bj[1])
            x0, x1 = min(bi[2], bj[2]), max(bi[3], bj[3])
            if min(bi[1], bj[1]) <= max(bi[0], bj[0]) or min(bi[3], bj[3]) <= max(bi[2], bj[2]):
                continue
            inter = int(np.count_nonzero(mi[y0:y1, x0:x1] & masks[j][y0:y1, x0:x1]))
            union = area[i] + area[j] - inter
            if union > 0 and inter / union > iou_thr:
                dup = True
                break
        if not dup:
            keep.append(i)
    return keep


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU of inclusive pixel boxes ``(x0, y0, x1, y1)``: ``(len(a), len(b))``."""
    a = np.asarray(a, np.float64).reshape(-1, 4)
    b = np.asarray(b, np.float64).reshape(-1, 4)
    if a.shape[0] == 0 or b.shape[0] == 0:
        return np.zeros((a.shape[0], b.shape[0]))
    ix = np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0]) + 1
    iy = np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1]) + 1
    inter = np.clip(ix, 0, None) * np.clip(iy, 0, None)
    aa = (a[:, 2] - a[:, 0] + 1) * (a[:, 3] - a[:, 1] + 1)
    ab = (b[:, 2] - b[:, 0] + 1) * (b[:, 3] - b[:, 1] + 1)
    union = aa[:, None] + ab[None, :] - inter
    return np.where(union > 0, inter / np.maximum(union, 1e-9), 0.0)


def fuse_ranking(boxes: np.ndarray, scores: Sequence[float] | np.ndarray,
                 iou_thr: float = 0.5, min_score: float = -math.inf
                 ) -> tuple[list[int], list[int]]:
    """Late-fusion ranking rule of ``fusion='nms'``: greedy NMS with demotion.

    Candidates are taken by decreasing score (ties: input order). One whose box IoU with an
    already *kept* candidate exceeds ``iou_thr`` is a duplicate. The ranking is every kept
    candidate whose score is at least ``min_score`` (the distinct, plausible ones), then all
    the others -- duplicates and implausible candidates -- by decreasing score. So a
    duplicate never takes a slot from a distinct, plausible candidate; it only competes with
    candidates the ranker itself finds unlikely (in clutter a "duplicate" is sometimes a
    second object whose box overlaps the first one's). With ``iou_thr`` at the evaluation's
    Pascal threshold (0.5), a duplicate overlaps its better-ranked twin as much as a match
    must overlap the object.

    Parameters
    ----------
    boxes : (n, 4) float
        Inclusive ``(x0, y0, x1, y1)`` boxes.
    scores : (n,) float
        Higher = better.
    iou_thr : float
    min_score : float
        Plausibility floor (default: none).

    Returns
    -------
    (first, rest) : lists of int
        Indices into ``boxes``; ``first + rest`` is the ranking.
    """
    s = np.asarray(scores, np.float64)
    order = sorted(range(s.size), key=lambda i: (-s[i], i))
    b = np.asarray(boxes, np.float64).reshape(-1, 4)
    iou = box_iou(b, b)
    first: list[int] = []
    rest: list[int] = []
    suppressed = np.zeros(s.size, bool)
    for i in order:
        if suppressed[i]:
            rest.append(i)
            continue
        suppressed |= iou[i] > iou_thr
        (first if s[i] >= min_score else rest).append(i)
    rest.sort(key=lambda i: (-s[i], i))
    return first, rest


_MODEL_CACHE: dict[str, SvmModel] = {}


def _load_model(path: str | None) -> SvmModel:
    p = Path(path) if path else default_svm_model_path()
    if p is None or not p.is_file():
        raise FileNotFoundError(
            'R3 ranking needs the SVM model config/discovery_svm.json '
            '(train it with `python -m sdp_ros.evaluation.discovery_training train`) '
            'or svm_model_path')
    key = str(p.resolve())
    if key not in _MODEL_CACHE:
        _MODEL_CACHE[key] = SvmModel.load(p)
    return _MODEL_CACHE[key]


def _bbox(mask: np.ndarray) -> tuple[int, int, int, int]:
    ys = np.flatnonzero(mask.any(axis=1))
    xs = np.flatnonzero(mask.any(axis=0))
    if ys.size == 0:
        return (0, 0, 0, 0)
    return (int(xs[0]), int(ys[0]), int(xs[-1] - xs[0] + 1), int(ys[-1] - ys[0] + 1))


# ----------------------------------------------------------------------------- pipeline

def _upsample_counts(n_work: int, n_full: int) -> np.ndarray:
    """Full-resolution pixels per working pixel of nearest up-sampling along one axis
    (output pixel ``X`` samples working pixel ``min(floor((X + 0.5) n_work / n_full),
    n_work - 1)``, as :func:`_resize_labels`)."""
    src = np.minimum(((np.arange(n_full) + 0.5) * (n_work / n_full)).astype(np.intp),
                     n_work - 1)
    return np.bincount(src, minlength=n_work).astype(np.int64)


def _resize_labels(labels: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    if labels.shape == shape:
        return labels
    gh, gw = labels.shape
    if gh == 0 or gw == 0 or shape[0] == 0 or shape[1] == 0:
        return np.zeros(shape, np.int32)
    iy = np.minimum((np.arange(shape[0]) + 0.5) * (gh / shape[0]), gh - 1).astype(np.intp)
    ix = np.minimum((np.arange(shape[1]) + 0.5) * (gw / shape[1]), gw - 1).astype(np.intp)
    return labels[iy[:, None], ix[None, :]]


@dataclass
class _Segmentation:
    """One source's label images: ``glue`` are joined with the salient regions (Sec. III-C),
    every segment of ``single`` is also a candidate by itself."""

    source: str
    glue: list[np.ndarray]
    single: list[np.ndarray]


def _segmentations(sources: Sequence[str], bgr: np.ndarray, depth: np.ndarray,
                   intr: Intrinsics, cfg: DiscoveryConfig,
                   work_shape: tuple[int, int]) -> list[_Segmentation]:
    h, w = bgr.shape[:2]
    out: list[_Segmentation] = []
    if 'M1' in sources:
        fs = (max(1, round(h * cfg.felz_scale)), max(1, round(w * cfg.felz_scale)))
        small = bgr if fs == (h, w) else cv2.resize(bgr, (fs[1], fs[0]),
                                                     interpolation=cv2.INTER_AREA)
        lab = felzenszwalb_segments(small, cfg.felz_k, cfg.felz_sigma, cfg.felz_min_size)
        out.append(_Segmentation('M1', [_resize_labels(lab, work_shape)], []))
    for src in ('M2', 'M3'):
        if src not in sources:
            continue
        if src == 'M2':
            surf = cfg.surface if cfg.segment_candidates else replace(cfg.surface,
                                                                      convex_groups=False)
            seg = surface_segmentation(depth, intr, surf, out_shape=work_shape)
        else:
            sv = cfg.supervoxel if cfg.segment_candidates else replace(cfg.supervoxel,
                                                                       convex_groups=False)
            seg = supervoxel_segmentation(bgr, depth, intr, sv, out_shape=work_shape)
        groups = [] if seg.groups is None else [seg.groups]
        out.append(_Segmentation(src, [seg.patches] + groups, groups))
    return out


def _working_frame(bgr: np.ndarray, depth: np.ndarray, intr: Intrinsics, work_width: int
                   ) -> tuple[np.ndarray, np.ndarray, Intrinsics]:
    """The frame at the working resolution (``work_width`` wide at most) and its intrinsics."""
    h, w = bgr.shape[:2]
    if w <= work_width:
        return bgr, depth, intr
    ww = int(work_width)
    wh = max(1, round(h * ww / w))
    bgr_s = cv2.resize(bgr, (ww, wh), interpolation=cv2.INTER_AREA)
    depth_s = cv2.resize(depth, (ww, wh), interpolation=cv2.INTER_NEAREST)
    return bgr_s, depth_s, intr.scaled(ww / w, wh / h)


def _validate(bgr: np.ndarray, depth_m: np.ndarray,
              intrinsics: Intrinsics | Sequence[float]) -> tuple[np.ndarray, Intrinsics]:
    if bgr.ndim != 3 or bgr.shape[2] != 3 or bgr.dtype != np.uint8:
        raise ValueError(f'bgr must be (H, W, 3) uint8, got {bgr.shape} {bgr.dtype}')
    h, w = bgr.shape[:2]
    if h == 0 or w == 0:
        raise ValueError(f'empty frame {h}x{w}')
    depth = np.asarray(depth_m, dtype=np.float32)
    if depth.shape != (h, w):
        raise ValueError(f'depth shape {depth.shape} != colour shape {(h, w)}')
    if isinstance(intrinsics, Intrinsics):
        return depth, intrinsics
    intr = tuple(float(v) for v in intrinsics)
    if len(intr) != 4:
        raise ValueError('intrinsics must be (fx, fy, cx, cy)')
    return depth, Intrinsics(*intr)


def _feature_names(cfg: DiscoveryConfig,
                   feature_names: Sequence[str] | None) -> tuple[str, ...]:
    if feature_names is not None:
        return tuple(feature_names)
    if cfg.return_features:
        return FEATURE_NAMES
    if cfg.ranking == 'R3':
        return _load_model(cfg.svm_model_path).feature_names
    return ()


def generate_candidates(bgr: np.ndarray, depth_m: np.ndarray,
                        intrinsics: Intrinsics | Sequence[float],
                        cfg: DiscoveryConfig | None = None,
                        feature_names: Sequence[str] | None = None) -> CandidatePool:
    """Steps 1-4 of :func:`discover_objects`: saliency, salient regions, segmentations and
    the (unranked) candidates of every source of ``cfg.method``.

    Parameters
    ----------
    bgr : (H, W, 3) uint8
        Colour image, BGR.
    depth_m : (H, W) float32
        Depth registered to ``bgr``, metres, NaN (or <= 0) invalid.
    intrinsics : Intrinsics or (fx, fy, cx, cy)
        Pinhole intrinsics of the frame, pixels.
    cfg : DiscoveryConfig, optional
    feature_names : sequence of str, optional
        R3 features to compute; default: the R3 model's (with ``ranking='R3'``), all of
        them with ``return_features``, none otherwise.

    Returns
    -------
    CandidatePool
    """
    cfg = cfg or DiscoveryConfig()
    depth, intr = _validate(bgr, depth_m, intrinsics)
    h, w = bgr.shape[:2]
    names = _feature_names(cfg, feature_names)
    bgr_p, depth_p, intr_p = _working_frame(bgr, depth, intr, cfg.work_width)
    ph, pw = bgr_p.shape[:2]
    sal_p = vocus2_saliency(bgr_p, cfg.vocus2)
    sal = sal_p if (ph, pw) == (h, w) else np.clip(
        cv2.resize(sal_p, (w, h), interpolation=cv2.INTER_LINEAR), 0.0, 1.0)
    ws = cfg.work_scale
    wh, ww = max(1, round(ph * ws)), max(1, round(pw * ws))
    sal_w = sal_p if (wh, ww) == (ph, pw) else cv2.resize(sal_p, (ww, wh),
                                                         interpolation=cv2.INTER_AREA)
    regions = _grow_regions(sal_w, cfg.thresholds, cfg.min_seed_saliency, cfg.max_seeds)
    segs = _segmentations(SOURCES[cfg.method], bgr_p, depth_p, intr_p, cfg, (wh, ww))

    min_area = max(1, int(math.ceil(cfg.min_candidate_frac * wh * ww)))
    masks: list[np.ndarray] = []
    sources: list[str] = []
    n_segs: list[int] = []
    rmat = _region_matrix(regions, (wh, ww)) if regions else None
    for seg in segs:
        glued, counts = _candidates_multi(seg.glue, regions, cfg.overlap, min_area, rmat)
        seen: set[bytes] = set()
        for ms, cs in zip(glued, counts, strict=True):
            for m, c in zip(ms, cs, strict=True):
                key = np.packbits(m).tobytes()
                if key not in seen:
                    seen.add(key)
                    masks.append(m)
                    sources.append(seg.source)
                    n_segs.append(c)
        for lab in seg.single:
            area = np.bincount(lab.ravel())
            for k in np.flatnonzero(area >= min_area):
                if k == 0:
                    continue
                m = lab == k
                key = np.packbits(m).tobytes()
                if key not in seen:
                    seen.add(key)
                    masks.append(m)
                    sources.append(seg.source)
                    n_segs.append(1)

    sy, sx = h / wh, w / ww
    boxes = np.zeros((len(masks), 4), np.float64)
    if masks:
        stack = np.stack(masks)
        rows: np.ndarray = np.asarray(stack.any(axis=2))
        cols: np.ndarray = np.asarray(stack.any(axis=1))
        y0, x0 = rows.argmax(axis=1), cols.argmax(axis=1)
        y1, x1 = wh - rows[:, ::-1].argmax(axis=1), ww - cols[:, ::-1].argmax(axis=1)
        boxes = np.column_stack([x0 * sx, y0 * sy, x1 * sx - 1, y1 * sy - 1])
    xyz_w: np.ndarray | None = None
    if cfg.ranking == 'R2' or names:
        dw = cv2.resize(depth_p, (ww, wh), interpolation=cv2.INTER_NEAREST)
        xyz_w = backproject(dw, intr_p.scaled(ww / pw, wh / ph))
    px_scale = math.sqrt(sx * sy)
    feats: np.ndarray | None = None
    if names:
        assert xyz_w is not None
        zf = xyz_w[..., 2]
        max_d = float(np.nanmax(zf)) if np.isfinite(zf).any() else 0.0
        feats = pool_features(masks, sal_w, xyz_w, max_d, float(h * w), px_scale, names,
                              sources, n_segs)
    return CandidatePool((h, w), sal, sal_w, xyz_w, masks, sources, n_segs, boxes, feats,
                         tuple(names), len(regions), px_scale)


def _scores(pool: CandidatePool, cfg: DiscoveryConfig, model: SvmModel | None) -> np.ndarray:
    if not len(pool):
        return np.zeros(0)
    if cfg.ranking == 'R1':
        area_scale = pool.px_scale * pool.px_scale
        return np.array([score_r1(m, pool.saliency_work, area_scale) for m in pool.masks])
    if cfg.ranking == 'R2':
        assert pool.xyz_work is not None
        return np.array([score_r2(m, pool.xyz_work) for m in pool.masks])
    model = model or _load_model(cfg.svm_model_path)
    if pool.features is None or pool.feature_names != model.feature_names:
        raise ValueError(f"pool features {pool.feature_names} are not the R3 model's "
                         f'{model.feature_names}')
    return model.predict_proba(pool.features, pool.sources if cfg.fusion == 'nms' else None)


def rank_candidates(pool: CandidatePool, cfg: DiscoveryConfig | None = None,
                    model: SvmModel | None = None,
                    scores: Sequence[float] | np.ndarray | None = None) -> DiscoveryResult:
    """Step 5 of :func:`discover_objects`: score, fuse and cut the candidates of a pool.

    Parameters
    ----------
    pool : CandidatePool
        From :func:`generate_candidates` (possibly :meth:`CandidatePool.subset`).
    cfg : DiscoveryConfig, optional
        ``ranking``, ``fusion``, ``nms_iou``, ``dedup_iou``, ``top_n`` are used.
    model : SvmModel, optional
        R3 model (default: ``cfg.svm_model_path``); its features must be the pool's.
    scores : sequence of float, optional
        Precomputed scores (higher = better) instead of ``cfg.ranking``'s.

    Returns
    -------
    DiscoveryResult
    """
    cfg = cfg or DiscoveryConfig()
    sc = np.asarray(scores, np.float64) if scores is not None else _scores(pool, cfg, model)
    if sc.shape != (len(pool),):
        raise ValueError(f'{sc.shape[0]} scores for {len(pool)} candidates')
    order = sorted(range(len(pool)), key=lambda i: (-sc[i], i))
    if cfg.fusion == 'nms':
        if order:
            floor = cfg.min_score if cfg.ranking == 'R3' else -math.inf
            first, rest = fuse_ranking(pool.boxes[order], sc[order], cfg.nms_iou, floor)
            order = [order[j] for j in first + rest]
    elif cfg.dedup_iou < 1.0:
        order = [order[j] for j in nms_masks([pool.masks[i] for i in order], cfg.dedup_iou)]
    h, w = pool.shape
    cands: list[Candidate] = []
    if order:
        wh, ww = pool.masks[0].shape
        maps = (_upsample_counts(wh, h), _upsample_counts(ww, w))
    cap = math.inf
    for rank, i in enumerate(order[:cfg.top_n], start=1):
        cap = min(cap, float(sc[i]))
        cands.append(Candidate(work_mask=pool.masks[i], maps=maps, score=cap, rank=rank,
                               source=pool.sources[i], raw_score=float(sc[i]),
                               features=None if pool.features is None else pool.features[i]))
    return DiscoveryResult(saliency=pool.saliency, candidates=cands, n_regions=pool.n_regions,
                           n_candidates_total=len(order))


def discover_objects(bgr: np.ndarray, depth_m: np.ndarray,
                     intrinsics: Intrinsics | Sequence[float],
                     cfg: DiscoveryConfig | None = None) -> DiscoveryResult:
    """Generate and rank object candidates from one RGB-D frame (paper Sec. III, Fig. 2).

    Parameters
    ----------
    bgr : (H, W, 3) uint8
        Colour image, BGR.
    depth_m : (H, W) float32
        Depth registered to ``bgr``, metres, NaN (or <= 0) invalid.
    intrinsics : Intrinsics or (fx, fy, cx, cy)
        Pinhole intrinsics of the frame, pixels.
    cfg : DiscoveryConfig, optional

    Returns
    -------
    DiscoveryResult
        Saliency map and the ``top_n`` best candidates (rank 1 = best); no candidates (not
        an error) for frames too small to segment.

    Raises
    ------
    ValueError
        Wrong image type or shape, an empty frame, depth / colour size mismatch.
    """
    cfg = cfg or DiscoveryConfig()
    model = _load_model(cfg.svm_model_path) if cfg.ranking == 'R3' else None
    pool = generate_candidates(bgr, depth_m, intrinsics, cfg)
    return rank_candidates(pool, cfg, model)
