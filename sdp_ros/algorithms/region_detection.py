"""Detection on SDP regions: crop windows, boxes mapped to the frame, NMS, person boxes.

Paper Sec. IV, Fig. 1 step 6: a detector runs only on the regions of interest that
:func:`sdp_ros.algorithms.sdp.salient_depth_partitioning` proposes. :func:`detect_in_rois` turns
each region into a crop the detector accepts (:func:`crop_window`: clipped to the frame, grown
with real image context to the detector's window), runs any :class:`~sdp_ros.algorithms.
detectors.Detector` on it (or HOG's full-frame-aligned ``detect_regions``), maps the boxes back
to full-frame pixels and merges the duplicates found across overlapping crops with :func:`nms`.
:func:`to_person_boxes` converts detector windows to the person boxes a labeller draws. Kept
apart from the detector wrappers so any detector plugs into the same region handling. Pure
module (OpenCV + numpy, no rclpy).
"""
from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

from sdp_ros.algorithms.detectors import Detector, check_bgr, empty_detections, int_pair


# --------------------------------------------------------------------------------------------
# Non-maximum suppression
# --------------------------------------------------------------------------------------------
def _iou_one_to_many(box: np.ndarray, others: np.ndarray) -> np.ndarray:
    x0 = np.maximum(box[0], others[:, 0])
    y0 = np.maximum(box[1], others[:, 1])
    x1 = np.minimum(box[0] + box[2], others[:, 0] + others[:, 2])
    y1 = np.minimum(box[1] + box[3], others[:, 1] + others[:, 3])
    inter = np.clip(x1 - x0, 0, None) * np.clip(y1 - y0, 0, None)
    union = box[2] * box[3] + others[:, 2] * others[:, 3] - inter
    return np.where(union > 0, inter / np.maximum(union, 1e-12), 0.0)


def nms_numpy(boxes: npt.ArrayLike, scores: npt.ArrayLike, iou_threshold: float = 0.45
              ) -> np.ndarray:
    """Greedy NMS in numpy (same rule as ``cv2.dnn.NMSBoxes``).

    Boxes are visited by decreasing score (ties: lower index first); a box is suppressed when
    its IoU with an already kept box is ``> iou_threshold``. IoU uses areas ``w * h``.

    Returns
    -------
    ndarray of int64
        Indices of the kept boxes, by decreasing score.
    """
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    s = np.asarray(scores, dtype=np.float64).reshape(-1)
    if b.shape[0] != s.shape[0]:
        raise ValueError(f'{b.shape[0]} boxes but {s.shape[0]} scores')
    order = np.argsort(-s, kind='stable')
    keep: list[int] = []
    suppressed = np.zeros(b.shape[0], dtype=bool)
    for i in order:
        if suppressed[i]:
            continue
        keep.append(int(i))
        suppressed |= _iou_one_to_many(b[i], b) > iou_threshold
    return np.asarray(keep, dtype=np.int64)


def nms(boxes: npt.ArrayLike, scores: npt.ArrayLike, iou_threshold: float = 0.45) -> np.ndarray:
    """Non-maximum suppression of ``(x, y, w, h)`` boxes; returns kept indices (best first).

    Uses ``cv2.dnn.NMSBoxes`` when available (OpenCV >= 3.4 incl. 4.6), else
    :func:`nms_numpy` (identical rule). Scores may be negative (they are shifted before
    calling OpenCV, which requires a non-negative score threshold; order is unchanged).
    """
    if not 0.0 <= iou_threshold <= 1.0:
        raise ValueError(f'iou_threshold must be in [0, 1], got {iou_threshold!r}')
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    s = np.asarray(scores, dtype=np.float64).reshape(-1)
    if b.shape[0] != s.shape[0]:
        raise ValueError(f'{b.shape[0]} boxes but {s.shape[0]} scores')
    if b.shape[0] == 0:
        return np.zeros((0,), dtype=np.int64)
    dnn = getattr(cv2, 'dnn', None)
    fn = getattr(dnn, 'NMSBoxes', None) if dnn is not None else None
    if fn is None:
        return nms_numpy(b, s, iou_threshold)
    shifted = (s - s.min() + 1.0).tolist()
    idx = fn(b.astype(np.int32).tolist(), shifted, 0.0, float(iou_threshold))
    return np.asarray(idx, dtype=np.int64).reshape(-1)


# --------------------------------------------------------------------------------------------
# Detection on SDP regions
# --------------------------------------------------------------------------------------------
def crop_window(roi: tuple[int, int, int, int], image_shape: tuple[int, ...],
                min_size: tuple[int, int]) -> tuple[int, int, int, int] | None:
    """Crop window ``(x, y, w, h)`` used for one ROI.

    The ROI is clipped to the image; if it is smaller than ``min_size`` (w, h) it is grown
    symmetrically around its centre with real image context, shifted to stay inside the
    frame; a dimension can only stay below ``min_size`` if the frame itself is smaller.
    Returns None for an ROI that does not intersect the image.
    """
    H, W = int(image_shape[0]), int(image_shape[1])
    x, y, w, h = (int(v) for v in roi)
    x0, y0, x1, y1 = max(x, 0), max(y, 0), min(x + w, W), min(y + h, H)
    if x1 <= x0 or y1 <= y0:
        return None
    x0, x1 = _grow(x0, x1, min_size[0], W)
    y0, y1 = _grow(y0, y1, min_size[1], H)
    return x0, y0, x1 - x0, y1 - y0


def _grow(a0: int, a1: int, need: int, size: int) -> tuple[int, int]:
    if a1 - a0 >= need:
        return a0, a1
    need = min(need, size)
    extra = need - (a1 - a0)
    a0 -= extra // 2
    a1 = a0 + need
    if a0 < 0:
        a0, a1 = 0, need
    if a1 > size:
        a0, a1 = size - need, size
    return a0, a1


def detect_in_rois(detector: Detector, bgr: np.ndarray,
                   rois: list[tuple[int, int, int, int]] | np.ndarray,
                   min_size: tuple[int, int] = (64, 128), iou_threshold: float | None = 0.45,
                   context_px: int = 0, aligned: bool = True, context_frac: float = 0.0
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Run ``detector`` on the SDP crops of ``bgr`` and return full-frame detections.

    Parameters
    ----------
    detector : Detector
        Object with ``detect(bgr) -> (boxes, scores)``; if it also has
        ``detect_regions(bgr, regions)`` (:class:`HogPeopleDetector`) and ``aligned`` is
        true, that is used (module docstring: the full frame's pyramid restricted to the crops).
    bgr : ndarray, shape (H, W, 3), uint8
        Colour frame (BGR).
    rois : list of (x, y, w, h)
        Regions of interest (full-resolution pixels), e.g. from SDP.
    min_size : (int, int)
        Smallest crop (w, h) given to the detector (default HOG's 64 x 128 window). Smaller
        ROIs are enlarged with surrounding image context (:func:`crop_window`), not padded;
        if the frame itself is smaller than ``min_size`` the crop is zero-padded at the
        bottom/right and the boxes are clipped back to the frame.
    iou_threshold : float or None
        IoU of :func:`nms` merging duplicates across crop borders (None: no merging).
    context_px : int
        Extra image context added on every side of each ROI before cropping (clipped to the
        frame; crops may then overlap, duplicates are merged by NMS). Sliding-window detectors
        need it: HOG's window holds the person with ~16 px margins *at its own scale*, i.e.
        ~16 * s px for a person detected at pyramid scale s.
    aligned : bool
        Use the detector's ``detect_regions`` when it has one. A single ROI covering the whole
        frame always runs plain ``detect`` (identical result, OpenCV's own threading).
    context_frac : float
        More context in proportion to each ROI's height: ``round(context_frac * h)`` pixels on
        every side, added to ``context_px``. A person as tall as the ROI is found by windows
        ~1.3 times their height and their grouped neighbours at the next pyramid scales and
        strides, so the context a sliding-window detector needs grows with the object size.

    Returns
    -------
    boxes : ndarray, shape (N, 4), int32
        ``(x, y, w, h)`` in full-frame pixels, clipped to the frame, by decreasing score.
    scores : ndarray, shape (N,), float64
    """
    img = check_bgr(bgr)
    H, W = img.shape[:2]
    mw, mh = int_pair('min_size', min_size, 1)
    if not isinstance(context_px, (int, np.integer)) or context_px < 0:
        raise ValueError(f'context_px must be an int >= 0, got {context_px!r}')
    if not (np.isfinite(context_frac) and context_frac >= 0):
        raise ValueError(f'context_frac must be >= 0, got {context_frac!r}')
    windows = []
    for roi in rois:
        rx, ry, rw, rh = (int(v) for v in roi)
        c = int(context_px) + int(round(context_frac * rh))
        win = crop_window((rx - c, ry - c, rw + 2 * c, rh + 2 * c), img.shape, (mw, mh))
        if win is not None:
            windows.append(win)
    if not windows:
        return empty_detections()
    regions_fn = getattr(detector, 'detect_regions', None) if aligned else None
    whole = windows == [(0, 0, W, H)]
    if W >= mw and H >= mh and (whole or regions_fn is not None):
        if whole:
            boxes, scores = detector.detect(img)
        else:
            boxes, scores = regions_fn(img, windows)  # type: ignore[misc]
        all_boxes = [np.asarray(boxes, dtype=np.int64).reshape(-1, 4)]
        all_scores = [np.asarray(scores, dtype=np.float64).reshape(-1)]
    else:
        all_boxes, all_scores = [], []
        for x, y, w, h in windows:
            crop = img[y:y + h, x:x + w]
            if w < mw or h < mh:
                crop = cv2.copyMakeBorder(crop, 0, max(0, mh - h), 0, max(0, mw - w),
                                          cv2.BORDER_CONSTANT, value=(0, 0, 0))
            boxes, scores = detector.detect(np.ascontiguousarray(crop))
            b = np.asarray(boxes, dtype=np.int64).reshape(-1, 4)
            all_boxes.append(b + np.array([x, y, 0, 0], dtype=np.int64))
            all_scores.append(np.asarray(scores, dtype=np.float64).reshape(-1))
    boxes = np.concatenate(all_boxes)
    scores = np.concatenate(all_scores)
    bx0 = np.clip(boxes[:, 0], 0, W)
    by0 = np.clip(boxes[:, 1], 0, H)
    bx1 = np.clip(boxes[:, 0] + boxes[:, 2], 0, W)
    by1 = np.clip(boxes[:, 1] + boxes[:, 3], 0, H)
    boxes = np.stack([bx0, by0, bx1 - bx0, by1 - by0], axis=1)
    ok = (boxes[:, 2] > 0) & (boxes[:, 3] > 0)
    boxes, scores = boxes[ok].astype(np.int32), scores[ok]
    if boxes.shape[0] == 0:
        return empty_detections()
    if iou_threshold is not None:
        keep = nms(boxes, scores, iou_threshold)
    else:
        keep = np.argsort(-scores, kind='stable')
    return boxes[keep], scores[keep]


#: Detector name -> id written into the people_detector ``detector`` column.
DETECTOR_IDS = {'hog': 0, 'haar': 1}

#: Detector name -> ``(x, y, w, h)`` fractions of its output box holding the person.
#: HOG: the INRIA 64 x 128 window holds a ~96 px person with 16 px margins above and below
#: and ~38 px wide (fitted medians on the ZED-style renders: 0.21, 0.13, 0.56, 0.75; see
#: :func:`sdp_ros.data.synth_zed.hog_window_to_person_box`). Haar full body: medians over the 9
#: detections matched to people in bags/zed_corridor (0.29, 0.19, 0.505, 0.706), x symmetrised.
PERSON_IN_WINDOW: dict[str, tuple[float, float, float, float]] = {
    'hog': (0.2, 0.125, 0.6, 0.75),
    'haar': (0.25, 0.19, 0.5, 0.71),
}


def to_person_boxes(boxes: np.ndarray, detector: str, mode: str = 'person') -> np.ndarray:
    """Detector boxes -> person boxes (``mode='person'``) or unchanged (``'window'``).

    Parameters
    ----------
    boxes : array, shape (N, 4)
        ``(x, y, w, h)`` detector output, pixels.
    detector : str
        Key of :data:`PERSON_IN_WINDOW`.
    mode : {'person', 'window'}

    Returns
    -------
    ndarray, shape (N, 4), int32
        ``x + fx * w, y + fy * h, fw * w, fh * h`` rounded to whole pixels (w, h >= 1).
    """
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    if mode == 'window':
        return np.round(b).astype(np.int32)
    if mode != 'person':
        raise ValueError(f"box mode must be 'person' or 'window', got {mode!r}")
    fx, fy, fw, fh = PERSON_IN_WINDOW[detector]
    out = np.stack([b[:, 0] + fx * b[:, 2], b[:, 1] + fy * b[:, 3],
                    np.maximum(fw * b[:, 2], 1.0), np.maximum(fh * b[:, 3], 1.0)], axis=1)
    return np.round(out).astype(np.int32)
