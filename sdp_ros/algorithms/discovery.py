"""Saliency-based object discovery on RGB-D with late fusion (ICRA 2015 paper, Sec. III, Fig. 2).

:func:`discover_objects` = :func:`generate_candidates` (VOCUS2 saliency,
:mod:`~sdp_ros.algorithms.vocus2`; salient blobs, :mod:`~sdp_ros.algorithms.salient_regions`;
segmentations M1 colour Felzenszwalb-Huttenlocher, M2 depth surface patches
(:mod:`~sdp_ros.algorithms.segmentation3d`), M3 RGB-D supervoxels
(:mod:`~sdp_ros.algorithms.supervoxels`), M4 the candidates of M1 and M2 together; candidates
by the 30 % overlap rule, :mod:`~sdp_ros.algorithms.segment_selection`) followed by
:func:`rank_candidates` (R1 saliency x sqrt(area), R2 3D convexity, R3 SVM,
:mod:`~sdp_ros.algorithms.discovery_ranking`; late fusion,
:mod:`~sdp_ros.algorithms.discovery_fusion`). This module holds the configuration and the
pipeline that joins the steps, because the steps share one working resolution: frames wider
than ``work_width`` are scaled down first (intrinsics by :meth:`Intrinsics.scaled`), blobs and
masks work at ``work_scale`` of that, and the candidates are mapped back to the input size
(:mod:`~sdp_ros.algorithms.discovery_candidates`). Where the paper's version measured worse on
real clutter, the default departs from it by a config value that keeps the paper's version
available (``fusion``, ``segment_candidates``, ``SurfaceClusterConfig.fill_gaps``; measured in
docs/results/discovery.md). Pure: numpy, OpenCV, scikit-image and SciPy.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
import math
from pathlib import Path

import cv2
import numpy as np

from sdp_ros.algorithms.camera import Intrinsics
from sdp_ros.algorithms.depth_geometry import backproject
from sdp_ros.algorithms.discovery_candidates import (
    Candidate,
    CandidatePool,
    DiscoveryResult,
    upsample_counts,
)
from sdp_ros.algorithms.discovery_features import FEATURE_NAMES, pool_features
from sdp_ros.algorithms.discovery_fusion import fuse_ranking, lead_ranking, nms_masks
from sdp_ros.algorithms.discovery_ranking import (
    SvmModel,
    default_svm_model_path,
    score_r1,
    score_r2,
)
from sdp_ros.algorithms.params import param
from sdp_ros.algorithms.salient_regions import _grow_regions
from sdp_ros.algorithms.segment_selection import _candidates_multi, _region_matrix
from sdp_ros.algorithms.segmentation3d import SurfaceClusterConfig, surface_segmentation
from sdp_ros.algorithms.supervoxels import SupervoxelConfig, supervoxel_segmentation
from sdp_ros.algorithms.vocus2 import Vocus2Config, vocus2_saliency

__all__ = [
    'FUSIONS',
    'LEADS',
    'METHODS',
    'RANKINGS',
    'DiscoveryConfig',
    'discover_objects',
    'felzenszwalb_segments',
    'generate_candidates',
    'rank_candidates',
]

METHODS = ('M1', 'M2', 'M3', 'M4')
RANKINGS = ('R1', 'R2', 'R3')
FUSIONS = ('lead', 'nms', 'pool')
#: Sources that can lead the ``fusion='lead'`` ranking of M4.
LEADS = ('M2', 'M1')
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
        'lead' (default): the ``fusion_lead`` source's own ranking, then the other source's
        candidates that duplicate none of its candidates (:func:`lead_ranking`); 'nms':
        sorted by score (R3: with the model's source offsets), candidates whose box IoU with
        a better-ranked kept one exceeds ``nms_iou`` are moved behind all kept ones; 'pool':
        the paper's merged pool sorted by score (:mod:`~sdp_ros.algorithms.discovery_fusion`).
        Chosen leave-one-dataset-out (docs/results/discovery.md).
    fusion_lead : str
        ``fusion='lead'``: the source whose ranking M4 keeps whole ('M2' depth: the better
        source on Kinect depth; 'M1' colour for depth much worse than the colour, e.g. noisy
        stereo).
    nms_iou : float
        Box IoU above which a candidate is a duplicate of a better one (``fusion='nms'`` and
        ``'lead'``).
    min_score : float
        R3 with ``fusion='nms'`` or ``'lead'``: distinct candidates whose object probability
        is below this are ranked among the duplicates, by score (:func:`fuse_ranking`).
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
    fusion: str = param('lead', "ranking of the candidates: 'lead' = the fusion_lead "
                        "source's own ranking, then the other source's candidates that "
                        'duplicate none of its candidates (default), '
                        "'nms' = by score, a candidate whose box "
                        'IoU with a better-ranked kept one exceeds nms_iou is a duplicate, '
                        "ranked after all distinct ones, 'pool' = the paper's merged "
                        'pool sorted by score', choices=FUSIONS)
    fusion_lead: str = param('M2', "fusion 'lead': the source whose ranking M4 keeps whole, "
                             "'M2' depth or 'M1' colour (for depth much worse than the colour, "
                             'e.g. noisy stereo)', choices=LEADS)
    nms_iou: float = param(0.5, "box IoU above which a candidate duplicates a better one "
                           "(fusion 'lead' and 'nms'), (0, 1]", min=0.0, max=1.0)
    min_score: float = param(0.1, "R3 with fusion 'lead' or 'nms': distinct candidates whose "
                             'object probability is below this rank among the duplicates, by '
                             'score, [0, 1]', min=0.0, max=1.0)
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
        if self.fusion_lead not in LEADS:
            raise ValueError(f'fusion_lead must be one of {LEADS}, got {self.fusion_lead!r}')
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


# ----------------------------------------------------------------------------- salient blobs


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


# ----------------------------------------------------------------------------- ranking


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


# ----------------------------------------------------------------------------- pipeline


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

    Notes
    -----
    Choices the paper does not specify: identical candidates (same segment set) are merged;
    the saliency map is computed on the whole working frame, blobs and candidate masks at
    ``work_scale`` of it (160x120 for VGA), Felzenszwalb at ``felz_scale`` (labels up-sampled,
    nearest), M2 / M3 on a 4x subsampled depth grid; seeds need ``sal >= min_seed_saliency``
    and at most ``max_seeds`` maxima (most salient first) are grown; candidates smaller than
    ``min_candidate_frac`` of the image are dropped; Felzenszwalb ``sigma = 0.5`` and
    ``min_size = 20`` are the authors' reference values (the paper gives only k). Frames too
    small for a segmentation grid give no candidates; an empty (0-pixel) frame is a
    ``ValueError``.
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
    # The source offsets calibrate the score order across sources ('nms' only).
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
    floor = cfg.min_score if cfg.ranking == 'R3' else -math.inf
    if cfg.fusion == 'lead':
        if order:
            order = lead_ranking(pool.boxes, sc, pool.sources, cfg.fusion_lead, cfg.nms_iou,
                                 floor)
    elif cfg.fusion == 'nms':
        if order:
            first, rest = fuse_ranking(pool.boxes[order], sc[order], cfg.nms_iou, floor)
            order = [order[j] for j in first + rest]
    elif cfg.dedup_iou < 1.0:
        order = [order[j] for j in nms_masks([pool.masks[i] for i in order], cfg.dedup_iou)]
    h, w = pool.shape
    cands: list[Candidate] = []
    if order:
        wh, ww = pool.masks[0].shape
        maps = (upsample_counts(wh, h), upsample_counts(ww, w))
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
