"""Saliency-based object discovery on RGB-D with late fusion (ICRA 2015 paper, Sec. III).

Pure module (no rclpy). Pipeline of :func:`discover_objects` (Fig. 2 of the paper):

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
   12 features of :mod:`sdp_ros.algorithms.discovery_ranking`.

Not specified by the paper (documented choices):

* Identical candidates (same segment set) are merged; after ranking, a candidate whose mask
  IoU with a better-ranked one exceeds ``dedup_iou = 0.9`` is dropped (for M4 this removes
  the colour/depth near-duplicates of the fusion).
* Speed: the saliency map is computed at full resolution; blobs and the candidate masks
  work at ``work_scale = 0.25`` (160x120 for VGA; on mOSD this was both faster and better
  than 0.5, since the segmentations are that coarse anyway), Felzenszwalb at
  ``felz_scale`` (1/4 by default, 160x120 for VGA; the segment labels are up-sampled by
  nearest neighbour), M2/M3 on a 4x subsampled depth grid. Output masks are up-sampled
  (nearest) to the input size.
* Seeds need ``sal >= min_seed_saliency = 0.05`` and at most ``max_seeds = 150`` maxima
  (most salient first) are grown (a VGA map has ~1000+ tiny maxima; 150 reached recall 1.0
  at 50 candidates on mOSD, 60 only 0.84); candidates smaller than ``min_candidate_frac``
  of the image are dropped.
* Felzenszwalb ``sigma = 0.5`` and ``min_size = 20`` (the authors' reference values; the
  paper only gives k); ``min_size`` is in pixels of the segmentation resolution.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math
from pathlib import Path

import cv2
import numpy as np

from sdp_ros.algorithms.discovery_ranking import (
    SvmModel,
    candidate_features,
    default_svm_model_path,
)
from sdp_ros.algorithms.segmentation3d import (
    SupervoxelConfig,
    SurfaceClusterConfig,
    backproject,
    convexity_3d,
    supervoxels,
    surface_patches,
)
from sdp_ros.algorithms.vocus2 import Vocus2Config, vocus2_saliency

__all__ = [
    'Candidate',
    'DiscoveryConfig',
    'DiscoveryResult',
    'candidates_from_regions',
    'default_svm_model_path',
    'discover_objects',
    'felzenszwalb_segments',
    'local_maxima',
    'nms_masks',
    'score_r1',
    'score_r2',
    'salient_regions',
    'select_segments',
]

Intrinsics = tuple[float, float, float, float]
METHODS = ('M1', 'M2', 'M3', 'M4')
RANKINGS = ('R1', 'R2', 'R3')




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
        Resolution of the Felzenszwalb segmentation relative to the input.
    work_scale : float
        Resolution of blobs / candidate masks relative to the input.
    dedup_iou : float
        Near-duplicate IoU above which the lower-ranked candidate is dropped.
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
        Attach the 12 R3 features to every candidate (used for training).
    """

    method: str = 'M4'
    ranking: str = 'R3'
    top_n: int = 50
    thresholds: tuple[float, ...] = (0.6, 0.7)
    overlap: float = 0.3
    felz_k: float = 200.0
    felz_sigma: float = 0.5
    felz_min_size: int = 20
    felz_scale: float = 0.25
    work_scale: float = 0.25
    dedup_iou: float = 0.9
    min_seed_saliency: float = 0.05
    max_seeds: int = 150
    min_candidate_frac: float = 2e-4
    vocus2: Vocus2Config = field(default_factory=Vocus2Config.cluttered_indoor)
    surface: SurfaceClusterConfig = field(default_factory=SurfaceClusterConfig)
    supervoxel: SupervoxelConfig = field(default_factory=SupervoxelConfig)
    svm_model_path: str | None = None
    return_features: bool = False

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f'method must be one of {METHODS}, got {self.method!r}')
        if self.ranking not in RANKINGS:
            raise ValueError(f'ranking must be one of {RANKINGS}, got {self.ranking!r}')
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
        if not 0.0 < self.dedup_iou <= 1.0:
            raise ValueError(f'dedup_iou must be in (0, 1], got {self.dedup_iou}')
        if not 0.0 <= self.min_seed_saliency < 1.0:
            raise ValueError(
                f'min_seed_saliency must be in [0, 1), got {self.min_seed_saliency}')
        if self.max_seeds < 1:
            raise ValueError(f'max_seeds must be >= 1, got {self.max_seeds}')
        if not 0.0 <= self.min_candidate_frac < 1.0:
            raise ValueError(
                f'min_candidate_frac must be in [0, 1), got {self.min_candidate_frac}')


@dataclass
class Candidate:
    """One ranked object candidate.

    Attributes
    ----------
    mask : (H, W) bool
        Candidate pixels at input resolution.
    score : float
        Ranking score (higher = better; R2: ``-kappa`` in metres).
    rank : int
        1 = best.
    bbox_xywh : tuple of int
        Bounding box of ``mask``, full-resolution pixels.
    source : str
        Segmentation that produced it ('M1', 'M2' or 'M3').
    features : (12,) float64 or None
        R3 features (when computed).
    """

    mask: np.ndarray
    score: float
    rank: int
    bbox_xywh: tuple[int, int, int, int]
    source: str = ''
    features: np.ndarray | None = None


@dataclass
class DiscoveryResult:
    """Output of :func:`discover_objects`.

    Attributes
    ----------
    saliency : (H, W) float32
        VOCUS2 map in [0, 1].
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
    """Salient region as a crop: ``mask`` covers rows ``y0:y0+h``, cols ``x0:x0+w``."""

    y0: int
    x0: int
    mask: np.ndarray

    def full(self, shape: tuple[int, int]) -> np.ndarray:
        out = np.zeros(shape, bool)
        h, w = self.mask.shape
        out[self.y0:self.y0 + h, self.x0:self.x0 + w] = self.mask
        return out


def _grow_regions(sal: np.ndarray, thresholds: tuple[float, ...], min_seed_saliency: float,
                  max_seeds: int | None) -> list[_Region]:
    s = np.ascontiguousarray(sal, dtype=np.float32)
    h, w = s.shape
    seeds = local_maxima(s, min_seed_saliency)
    if max_seeds is not None:
        seeds = seeds[:max_seeds]
    out: list[_Region] = []
    seen: set[tuple[int, int, bytes]] = set()
    flags = 8 | cv2.FLOODFILL_FIXED_RANGE | cv2.FLOODFILL_MASK_ONLY | (1 << 8)
    mask = np.zeros((h + 2, w + 2), np.uint8)
    for r, c in seeds:
        v = float(s[r, c])
        if v <= 0:
            continue
        for t in thresholds:
            _, _, _, rect = cv2.floodFill(s, mask, (int(c), int(r)), 0.0, (1.0 - t) * v, 0.0,
                                          flags)
            x0, y0, rw, rh = (int(q) for q in rect)
            win = mask[1 + y0:1 + y0 + rh, 1 + x0:1 + x0 + rw]
            crop = win > 0
            win[:] = 0  # the fill only touched this rectangle: mask is clean again
            key = (y0, x0, np.packbits(crop).tobytes() + bytes(str(crop.shape), 'ascii'))
            if key in seen:
                continue
            seen.add(key)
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
    return _candidates_multi([labels], regions, overlap, min_area_px)[0]


def _candidates_multi(label_list: list[np.ndarray], regions: list[_Region], overlap: float,
                      min_area_px: int) -> list[list[np.ndarray]]:
    """Sec. III-C rule for several segmentations at once.

    The segmentations are combined into one mixed-radix label image so that a single
    ``bincount`` per region gives the overlap with every segment of every segmentation.
    """
    labs = [np.asarray(lab) for lab in label_list]
    nls = [int(lab.max()) + 1 for lab in labs]
    prod = int(np.prod(nls)) if labs else 0
    if len(labs) > 1 and prod > (1 << 16):  # too many combinations: one at a time
        return [_candidates_multi([lab], regions, overlap, min_area_px)[0] for lab in labs]
    combo = np.zeros(labs[0].shape, np.int64) if labs else np.zeros((0, 0), np.int64)
    for lab, nl in zip(labs, nls, strict=True):
        combo = combo * nl + lab
    areas = [np.bincount(lab.ravel(), minlength=nl) for lab, nl in zip(labs, nls, strict=True)]
    lab8s = [lab.astype(np.uint8) if nl <= 256 else None for lab, nl in zip(labs, nls,
                                                                            strict=True)]
    outs: list[list[np.ndarray]] = [[] for _ in labs]
    seens: list[set[bytes]] = [set() for _ in labs]
    for reg in regions:
        h, w = reg.mask.shape
        cnt = np.bincount(combo[reg.y0:reg.y0 + h, reg.x0:reg.x0 + w][reg.mask], minlength=prod)
        table = cnt.reshape(nls)
        for i, (lab, nl) in enumerate(zip(labs, nls, strict=True)):
            axes = tuple(j for j in range(len(labs)) if j != i)
            inside = table.sum(axis=axes) if axes else table
            area = areas[i]
            sel = (inside > 0) & (inside >= overlap * area)
            sel[0] = False
            if int(area[sel].sum()) < max(1, min_area_px):
                continue
            key = np.flatnonzero(sel).tobytes()
            if key in seens[i]:
                continue
            seens[i].add(key)
            lab8 = lab8s[i]
            if lab8 is not None:  # fast table lookup for <= 256 labels
                lut = np.zeros(256, np.uint8)
                lut[:nl] = sel
                outs[i].append(cv2.LUT(lab8, lut).view(bool))
            else:
                outs[i].append(sel[lab])
    return outs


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

def _resize_labels(labels: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    if labels.shape == shape:
        return labels
    gh, gw = labels.shape
    iy = np.minimum((np.arange(shape[0]) + 0.5) * (gh / shape[0]), gh - 1).astype(np.intp)
    ix = np.minimum((np.arange(shape[1]) + 0.5) * (gw / shape[1]), gw - 1).astype(np.intp)
    return labels[iy[:, None], ix[None, :]]


def _segmentations(method: str, bgr: np.ndarray, depth: np.ndarray, intr: Intrinsics,
                   cfg: DiscoveryConfig,
                   work_shape: tuple[int, int]) -> list[tuple[str, np.ndarray]]:
    h, w = bgr.shape[:2]
    out: list[tuple[str, np.ndarray]] = []
    if method in ('M1', 'M4'):
        fs = (max(1, round(h * cfg.felz_scale)), max(1, round(w * cfg.felz_scale)))
        small = bgr if fs == (h, w) else cv2.resize(bgr, (fs[1], fs[0]),
                                                     interpolation=cv2.INTER_AREA)
        lab = felzenszwalb_segments(small, cfg.felz_k, cfg.felz_sigma, cfg.felz_min_size)
        out.append(('M1', _resize_labels(lab, work_shape)))
    if method in ('M2', 'M4'):
        out.append(('M2', surface_patches(depth, intr, cfg.surface, out_shape=work_shape)))
    if method == 'M3':
        out.append(('M3', supervoxels(bgr, depth, intr, cfg.supervoxel, out_shape=work_shape)))
    return out


def discover_objects(bgr: np.ndarray, depth_m: np.ndarray, intrinsics: Intrinsics,
                     cfg: DiscoveryConfig | None = None) -> DiscoveryResult:
    """Generate and rank object candidates from one RGB-D frame (paper Sec. III, Fig. 2).

    Parameters
    ----------
    bgr : (H, W, 3) uint8
        Colour image, BGR.
    depth_m : (H, W) float32
        Depth registered to ``bgr``, metres, NaN (or <= 0) invalid.
    intrinsics : (fx, fy, cx, cy)
        Pinhole intrinsics of the frame, pixels.
    cfg : DiscoveryConfig, optional

    Returns
    -------
    DiscoveryResult
        Saliency map and the ``top_n`` best candidates (rank 1 = best).
    """
    cfg = cfg or DiscoveryConfig()
    if bgr.ndim != 3 or bgr.shape[2] != 3 or bgr.dtype != np.uint8:
        raise ValueError(f'bgr must be (H, W, 3) uint8, got {bgr.shape} {bgr.dtype}')
    h, w = bgr.shape[:2]
    depth = np.asarray(depth_m, dtype=np.float32)
    if depth.shape != (h, w):
        raise ValueError(f'depth shape {depth.shape} != colour shape {(h, w)}')
    intr = tuple(float(v) for v in intrinsics)
    if len(intr) != 4:
        raise ValueError('intrinsics must be (fx, fy, cx, cy)')
    intr4: Intrinsics = (intr[0], intr[1], intr[2], intr[3])

    sal = vocus2_saliency(bgr, cfg.vocus2)
    ws = cfg.work_scale
    wh, ww = max(1, round(h * ws)), max(1, round(w * ws))
    sal_w = sal if (wh, ww) == (h, w) else cv2.resize(sal, (ww, wh),
                                                       interpolation=cv2.INTER_AREA)
    regions = _grow_regions(sal_w, cfg.thresholds, cfg.min_seed_saliency, cfg.max_seeds)
    segs = _segmentations(cfg.method, bgr, depth, intr4, cfg, (wh, ww))

    min_area = max(1, int(math.ceil(cfg.min_candidate_frac * wh * ww)))
    masks: list[np.ndarray] = []
    sources: list[str] = []
    per_seg = _candidates_multi([lab for _, lab in segs], regions, cfg.overlap, min_area)
    for (name, _), cands_i in zip(segs, per_seg, strict=True):
        for m in cands_i:
            masks.append(m)
            sources.append(name)

    # working-resolution geometry for R2 / R3
    sy, sx = h / wh, w / ww
    xyz_w: np.ndarray | None = None
    if cfg.ranking in ('R2', 'R3') or cfg.return_features:
        dw = cv2.resize(depth, (ww, wh), interpolation=cv2.INTER_NEAREST)
        intr_w = (intr4[0] / sx, intr4[1] / sy, (intr4[2] + 0.5) / sx - 0.5,
                  (intr4[3] + 0.5) / sy - 0.5)
        xyz_w = backproject(dw, intr_w)
    px_scale = math.sqrt(sx * sy)

    feats: list[np.ndarray | None] = [None] * len(masks)
    if cfg.ranking == 'R3' or cfg.return_features:
        assert xyz_w is not None
        zf = xyz_w[..., 2]
        max_d = float(np.nanmax(zf)) if np.isfinite(zf).any() else 0.0
        feats = [candidate_features(m, sal_w, xyz_w, max_d, float(h * w), px_scale)
                 for m in masks]
    if cfg.ranking == 'R1':
        scores = [score_r1(m, sal_w, sx * sy) for m in masks]
    elif cfg.ranking == 'R2':
        assert xyz_w is not None
        scores = [score_r2(m, xyz_w) for m in masks]
    else:
        model = _load_model(cfg.svm_model_path)
        if masks:
            x = np.stack([f for f in feats if f is not None])
            scores = [float(p) for p in model.predict_proba(x)]
        else:
            scores = []

    # stable sort by decreasing score (ties: generation order)
    order = sorted(range(len(masks)), key=lambda i: (-scores[i], i))
    masks = [masks[i] for i in order]
    keep = nms_masks(masks, cfg.dedup_iou) if cfg.dedup_iou < 1.0 else list(range(len(masks)))
    n_total = len(keep)
    cands: list[Candidate] = []
    for rank, j in enumerate(keep[:cfg.top_n], start=1):
        i = order[j]
        m = masks[j]
        full = m if m.shape == (h, w) else cv2.resize(
            m.view(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST).view(bool)
        cands.append(Candidate(mask=full, score=float(scores[i]), rank=rank,
                               bbox_xywh=_bbox(full), source=sources[i], features=feats[i]))
    return DiscoveryResult(saliency=sal, candidates=cands, n_regions=len(regions),
                           n_candidates_total=n_total)
