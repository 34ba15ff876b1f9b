"""Ground truth and region statistics of the SDP evaluation: which objects SDP's ROIs keep.

``sdp-evaluate sdp`` (:mod:`sdp_ros.evaluation.sdp`) measures SDP by the share of ground-truth
objects that lie fully inside one ROI and by how much of each object's box the ROIs cover; this
module holds those two measures, the per-frame ground truth they are taken against (people in
range for the ZED-style bags, salient objects for desk bags, labelled boxes for frames folders)
and the configuration of each ROI mode. Pure: numpy + OpenCV.
"""
from __future__ import annotations

from collections.abc import Sequence
import math
from typing import Any

import cv2
import numpy as np

from sdp_ros.algorithms.sdp_config import SdpConfig
from sdp_ros.data.frames import EvalFrame

__all__ = ['ROI_MODES', 'bag_targets', 'box_coverage', 'boxes_inside', 'centre_crop',
           'frame_ground_truth', 'mode_config']

#: ROI modes of ``--roi-modes``: the default configuration and the paper's literal algorithm.
ROI_MODES = ('support', 'paper')


def mode_config(mode: str, **kwargs: Any) -> SdpConfig:
    """SDP configuration of an ROI mode: ``'support'`` = ``SdpConfig(**kwargs)`` (the defaults),
    ``'paper'`` = ``SdpConfig.paper(**kwargs)`` (the paper's literal algorithm)."""
    if mode == 'support':
        return SdpConfig(**kwargs)
    if mode == 'paper':
        return SdpConfig.paper(**kwargs)
    raise ValueError(f'roi mode must be one of {ROI_MODES}, got {mode!r}')


def bag_targets(bag: Any) -> str:
    """``--targets auto`` of a generated bag: ``'person'`` when it shows people (the ZED bags,
    the Kinect corridor), else its salient ``'objects'`` (the desk bags)."""
    from sdp_ros.data.ground_truth import read_ground_truth

    gt = read_ground_truth(bag)
    people = any(o.category == 'person' for f in gt.frames.values() for o in f.objects)
    return 'person' if gt.style == 'zed' or people else 'objects'


def boxes_inside(boxes: np.ndarray, rois: Sequence[Sequence[int]]) -> np.ndarray:
    """Bool per box: lies fully inside at least one ROI (all ``(x, y, w, h)``)."""
    b = np.asarray(boxes, dtype=np.int64).reshape(-1, 4)
    r = np.asarray(rois, dtype=np.int64).reshape(-1, 4)
    if b.shape[0] == 0 or r.shape[0] == 0:
        return np.zeros(b.shape[0], dtype=bool)
    inside = ((b[:, None, 0] >= r[None, :, 0]) & (b[:, None, 1] >= r[None, :, 1])
              & (b[:, None, 0] + b[:, None, 2] <= r[None, :, 0] + r[None, :, 2])
              & (b[:, None, 1] + b[:, None, 3] <= r[None, :, 1] + r[None, :, 3]))
    return np.asarray(inside.any(axis=1))


def centre_crop(shape: tuple[int, int], share: float) -> tuple[int, int, int, int]:
    """The centred ``(x, y, w, h)`` crop of the image's aspect ratio holding ``share`` of its
    pixels (the same-budget baseline of SDP's ROIs; ``share`` clipped to [0, 1])."""
    H, W = int(shape[0]), int(shape[1])
    k = math.sqrt(min(max(float(share), 0.0), 1.0))
    w, h = int(round(W * k)), int(round(H * k))
    return (W - w) // 2, (H - h) // 2, w, h


def box_coverage(boxes: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Share of each box's (image-clipped) area where ``mask`` is non-zero."""
    b = np.asarray(boxes, dtype=np.int64).reshape(-1, 4)
    H, W = mask.shape[:2]
    ii = cv2.integral((mask > 0).astype(np.uint8))
    out = np.zeros(b.shape[0], dtype=np.float64)
    for k, (x, y, w, h) in enumerate(b):
        x0, y0, x1, y1 = max(x, 0), max(y, 0), min(x + w, W), min(y + h, H)
        if x1 <= x0 or y1 <= y0:
            continue
        s = ii[y1, x1] - ii[y0, x1] - ii[y1, x0] + ii[y0, x0]
        out[k] = s / float((x1 - x0) * (y1 - y0))
    return out


def frame_ground_truth(frame: EvalFrame, max_depth_m: float | None, min_visible: float,
                       targets: str = 'person') -> np.ndarray:
    """Evaluation ground truth of one frame, ``(G, 4)`` int boxes.

    Bag frames (``meta['objects']`` present): with ``targets='person'`` the ``'person'``
    objects at distance <= ``max_depth_m`` with ``visible_fraction >= min_visible`` (clutter
    is never ground truth); with ``targets='objects'`` every salient object with
    ``visible_fraction >= min_visible`` (desk scenes; the range is not applied). Frames
    folders: ``frame.boxes_xywh`` (with ``box_depths_m`` <= ``max_depth_m`` when the depth is
    metric and known).
    """
    if targets not in ('person', 'objects'):
        raise ValueError(f"targets must be 'person' or 'objects', got {targets!r}")
    objs = frame.meta.get('objects')
    boxes: list[tuple[int, int, int, int]] = []
    if objs is not None:
        for o in objs:
            if o.visible_fraction < min_visible:
                continue
            if targets == 'person':
                if o.category != 'person':
                    continue
                if max_depth_m is not None and not o.distance_m <= max_depth_m:
                    continue
            elif not o.salient:
                continue
            boxes.append(tuple(int(v) for v in o.bbox_xywh))  # type: ignore[arg-type]
    else:
        depths = list(frame.box_depths_m) + [math.nan] * len(frame.boxes_xywh)
        for box, z in zip(frame.boxes_xywh, depths, strict=False):
            if (max_depth_m is not None and frame.metric_depth and math.isfinite(z)
                    and z > max_depth_m):
                continue
            boxes.append(tuple(int(v) for v in box))  # type: ignore[arg-type]
    return np.asarray(boxes, dtype=np.int64).reshape(-1, 4)
