"""Labelled candidate pools of evaluation frames, and the scenes that keep cross-validation
folds disjoint (ICRA 2015 object discovery, training and evaluation of R3).

Training and evaluation rank the same candidates many ways, so :func:`collect_pools` generates
each frame's pools once (masks bit-packed, :class:`PackedMasks`) with the ground truth beside
them. Labels follow the evaluation's criterion (:func:`label_boxes`: box IoU > 0.5, the paper's
Pascal rule on boxes). Frames are grouped into scenes by the camera pose relative to the
support surface (:func:`scene_groups`): in mOSD the camera stayed put while the objects were
rearranged, and the learn and test splits were recorded from the same poses, so a fold split by
frame index or by split would put one scene on both sides. The table plane (label 1) of each
frame is fitted in the camera frame (:func:`support_plane`); two frames whose planes differ by
< 1 deg and < 1 cm belong to the same scene and the groups are the connected components (single
linkage: a chain of small differences joins, the conservative side); frames without a support
label form one group per folder. Evaluation-side: needs labelled frames.
"""
from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
import math
from pathlib import Path
import time
from typing import Any

import cv2
import numpy as np

from sdp_ros.algorithms.discovery import DiscoveryConfig, generate_candidates
from sdp_ros.algorithms.discovery_candidates import CandidatePool
from sdp_ros.algorithms.discovery_features import DEFAULT_FEATURE_NAMES
from sdp_ros.algorithms.discovery_fusion import box_iou
from sdp_ros.data.frames import EvalFrame, FramesError

__all__ = ['IOU', 'FramePools', 'PackedMasks', 'collect_pools', 'gt_boxes_of', 'label_boxes',
           'scene_groups', 'support_mask', 'support_plane']


IOU = 0.5


def support_plane(depth_m: np.ndarray, support: np.ndarray,
                  intrinsics: Sequence[float]) -> tuple[np.ndarray, float] | None:
    """Least-squares plane ``n . X = d`` of the support pixels in the camera frame.

    Parameters
    ----------
    depth_m : (H, W) float32
        Metres, NaN invalid.
    support : (H, W) bool
        Pixels of the support surface.
    intrinsics : (fx, fy, cx, cy)

    Returns
    -------
    (normal, d) or None
        Unit normal (``n_y < 0``: pointing up in the camera's y-down frame) and offset in
        metres; None with fewer than 100 valid support pixels.
    """
    fx, fy, cx, cy = (float(v) for v in intrinsics)
    v, u = np.nonzero(support & np.isfinite(depth_m) & (depth_m > 0))
    if v.size < 100:
        return None
    z = depth_m[v, u].astype(np.float64)
    pts = np.stack([(u - cx) * z / fx, (v - cy) * z / fy, z], axis=1)
    c = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - c, full_matrices=False)
    n = vt[2]
    if n[1] > 0:
        n = -n
    return n, float(n @ c)


def scene_groups(planes: Sequence[tuple[np.ndarray, float] | None], folders: Sequence[str],
                 angle_deg: float = 1.0, dist_m: float = 0.01) -> list[int]:
    """Scene group of every frame: connected components of "same camera pose" (see the
    module docstring), numbered 0.. in order of first appearance.

    Parameters
    ----------
    planes : sequence of (normal, d) or None
        Support plane per frame (:func:`support_plane`).
    folders : sequence of str
        Frames folder of each frame (frames without a plane are grouped per folder).
    angle_deg, dist_m : float
        Largest normal angle and offset difference of one pose.
    """
    n = len(planes)
    parent = list(range(n))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    cos_t = math.cos(math.radians(angle_deg))
    for i in range(n):
        for j in range(i + 1, n):
            pi, pj = planes[i], planes[j]
            if pi is None or pj is None:
                same = pi is None and pj is None and folders[i] == folders[j]
            else:
                same = float(pi[0] @ pj[0]) > cos_t and abs(pi[1] - pj[1]) < dist_m
            if same:
                ri, rj = find(i), find(j)
                if ri != rj:
                    parent[max(ri, rj)] = min(ri, rj)
    ids: dict[int, int] = {}
    return [ids.setdefault(find(i), len(ids)) for i in range(n)]


@dataclass
class FramePools:
    """Candidate pools of one labelled frame (:func:`collect_pools`).

    Attributes
    ----------
    folder, name : str
        Frames folder (its name) and frame name.
    gt_boxes : (k, 4) float64
        Inclusive ``(x0, y0, x1, y1)`` ground-truth boxes.
    gt_masks : list of (H, W) bool
    pools : dict
        Method ('M4', 'M3', ...) -> :class:`CandidatePool` (an M4 pool holds M1 and M2).
    plane : (normal, d) or None
        Support plane (scene grouping).
    cpu_ms, wall_ms : dict
        Per method, time of :func:`generate_candidates`.
    """

    folder: str
    name: str
    gt_boxes: np.ndarray
    gt_masks: list[np.ndarray]
    pools: dict[str, CandidatePool]
    plane: tuple[np.ndarray, float] | None = None
    cpu_ms: dict[str, float] = field(default_factory=dict)
    wall_ms: dict[str, float] = field(default_factory=dict)

    @property
    def key(self) -> str:
        return f'{self.folder}/{self.name}' if self.folder else self.name


def support_mask(frames_dir: Path | None, name: str) -> np.ndarray | None:
    """The support surface (label 1) of an object-format frame, None without labels."""
    if frames_dir is None:
        return None
    p = frames_dir / f'{name}_label_objects.png'
    if not p.is_file():
        return None
    lab = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
    return None if lab is None else lab == 1


def gt_boxes_of(instance_mask: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """Inclusive boxes and masks of every instance id >= 1."""
    ids = [int(k) for k in np.unique(instance_mask) if k > 0]
    masks = [instance_mask == k for k in ids]
    boxes = np.zeros((len(ids), 4))
    for i, m in enumerate(masks):
        ys = np.flatnonzero(m.any(axis=1))
        xs = np.flatnonzero(m.any(axis=0))
        boxes[i] = (xs[0], ys[0], xs[-1], ys[-1])
    return boxes, masks


class PackedMasks(Sequence[np.ndarray]):
    """Read-only list of equal-shape boolean masks stored bit-packed (8x less memory)."""

    def __init__(self, masks: Sequence[np.ndarray]) -> None:
        self.shape = (tuple(masks[0].shape) if len(masks) else (0, 0))
        self._packed = [np.packbits(m) for m in masks]

    def __len__(self) -> int:
        return len(self._packed)

    def __getitem__(self, i: Any) -> Any:
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        n = self.shape[0] * self.shape[1]
        return np.unpackbits(self._packed[i], count=n).view(bool).reshape(self.shape)


def collect_pools(frames: Iterable[tuple[Path | None, EvalFrame]], cfg: DiscoveryConfig,
                  methods: Sequence[str] = ('M4', 'M3'),
                  feature_names: Sequence[str] = DEFAULT_FEATURE_NAMES,
                  progress: Any = None, pack: bool = False) -> list[FramePools]:
    """Candidate pools (with R3 features) of every labelled frame.

    Parameters
    ----------
    frames : iterable of (frames_dir or None, EvalFrame)
        Frames with ground-truth instances, metric depth and intrinsics.
    cfg : DiscoveryConfig
        Pipeline parameters (``method`` is replaced by each of ``methods``).
    methods : sequence of str
        Pools to generate per frame ('M4' holds the M1 and M2 candidates).
    feature_names : sequence of str
    progress : callable, optional
        ``progress(frame_pools)`` after each frame (progress bars).
    pack : bool
        Store the masks bit-packed (:class:`PackedMasks`) and drop the full-size saliency:
        an evaluation of many frames then fits in a few hundred MB.
    """
    from dataclasses import replace

    out: list[FramePools] = []
    for frames_dir, fr in frames:
        if fr.instance_mask is None:
            continue
        if fr.intrinsics is None or not fr.metric_depth:
            raise FramesError(f'frame {fr.name}: discovery needs metric depth and intrinsics')
        boxes, masks = gt_boxes_of(fr.instance_mask)
        sup = support_mask(frames_dir, fr.name)
        plane = None if sup is None else support_plane(fr.depth_m, sup, fr.intrinsics)
        fp = FramePools(frames_dir.name if frames_dir is not None else '', fr.name, boxes,
                        masks, {}, plane)
        for m in methods:
            c = replace(cfg, method=m)
            t0, c0 = time.perf_counter(), time.process_time()
            fp.pools[m] = generate_candidates(fr.color_bgr, fr.depth_m, fr.intrinsics, c,
                                              feature_names=feature_names)
            fp.wall_ms[m] = (time.perf_counter() - t0) * 1e3
            fp.cpu_ms[m] = (time.process_time() - c0) * 1e3
            if pack:
                pool = fp.pools[m]
                pool.masks = PackedMasks(pool.masks)  # type: ignore[assignment]
                pool.saliency = pool.saliency_work
        out.append(fp)
        if progress is not None:
            progress(fp)
    return out


def label_boxes(boxes: np.ndarray, gt_boxes: np.ndarray, iou: float = IOU) -> np.ndarray:
    """1 where a candidate box overlaps some ground-truth box by IoU > ``iou``."""
    if len(boxes) == 0 or len(gt_boxes) == 0:
        return np.zeros(len(boxes), np.int64)
    return (box_iou(boxes, gt_boxes).max(axis=1) > iou).astype(np.int64)
