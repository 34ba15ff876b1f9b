"""Pedestrian detectors run on full frames or on SDP regions (paper Sec. IV, Fig. 1 step 6).

Pure module (OpenCV + numpy, no rclpy). Two classical CPU detectors are wrapped behind one
interface, ``detect(bgr) -> (boxes (N, 4) int32 xywh, scores (N,) float64)``:

- :class:`HogPeopleDetector` - Dalal & Triggs HOG + linear SVM (the paper's "HOG and SVM",
  OpenCV's default people detector, 64 x 128 window).
- :class:`HaarFullBodyDetector` - Viola-Jones cascade ``haarcascade_fullbody.xml`` shipped with
  opencv-python(-headless) 4.x (14 x 28 window), a cheap extra baseline.

:func:`detect_in_rois` runs a detector on the crops given by
:func:`sdp_ros.algorithms.sdp.salient_depth_partitioning`, maps the boxes back to full-frame
coordinates and merges duplicates with :func:`nms`.
"""
from __future__ import annotations

import os
from typing import Protocol

import cv2
import numpy as np
import numpy.typing as npt


class Detector(Protocol):
    """Anything with ``detect(bgr) -> (boxes (N, 4) int32 xywh, scores (N,) float64)``."""

    def detect(self, bgr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ...


def _empty() -> tuple[np.ndarray, np.ndarray]:
    return np.zeros((0, 4), dtype=np.int32), np.zeros((0,), dtype=np.float64)


def _as_arrays(rects: object, weights: object) -> tuple[np.ndarray, np.ndarray]:
    boxes = np.asarray(rects, dtype=np.int64).reshape(-1, 4).astype(np.int32)
    scores = np.asarray(weights, dtype=np.float64).reshape(-1)
    if scores.shape[0] != boxes.shape[0]:
        scores = np.ones(boxes.shape[0], dtype=np.float64)
    return boxes, scores


def _check_bgr(bgr: np.ndarray) -> np.ndarray:
    img = np.asarray(bgr)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise ValueError(f'expected an (H, W, 3) uint8 BGR image, got {img.shape} {img.dtype}')
    return img


def _pair(name: str, v: tuple[int, int], lo: int) -> tuple[int, int]:
    if len(v) != 2 or not all(isinstance(a, (int, np.integer)) and a >= lo for a in v):
        raise ValueError(f'{name} must be two ints >= {lo}, got {v!r}')
    return int(v[0]), int(v[1])


class HogPeopleDetector:
    """OpenCV HOG + linear SVM people detector (Dalal & Triggs; paper's "HOG and SVM").

    Parameters
    ----------
    win_stride : (int, int)
        Sliding-window step in pixels (multiple of the 8 px block stride).
    padding : (int, int)
        Padding added around the image by ``detectMultiScale``.
    scale : float
        Pyramid scale step (> 1).
    hit_threshold : float
        SVM decision threshold passed to OpenCV.
    min_score : float
        Detections with an SVM weight below this are dropped.
    group_threshold : int
        OpenCV's rectangle-grouping threshold (``groupThreshold``; 0 disables grouping).
    """

    window = (64, 128)  # (w, h) detection window in pixels

    def __init__(self, win_stride: tuple[int, int] = (8, 8), padding: tuple[int, int] = (8, 8),
                 scale: float = 1.05, hit_threshold: float = 0.0, min_score: float = 0.0,
                 group_threshold: int = 2) -> None:
        self.win_stride = _pair('win_stride', win_stride, 1)
        self.padding = _pair('padding', padding, 0)
        if not (np.isfinite(scale) and scale > 1.0):
            raise ValueError(f'scale must be > 1, got {scale!r}')
        if not np.isfinite(hit_threshold) or not np.isfinite(min_score):
            raise ValueError('hit_threshold and min_score must be finite')
        if not isinstance(group_threshold, (int, np.integer)) or group_threshold < 0:
            raise ValueError(f'group_threshold must be an int >= 0, got {group_threshold!r}')
        self.scale = float(scale)
        self.hit_threshold = float(hit_threshold)
        self.min_score = float(min_score)
        self.group_threshold = int(group_threshold)
        self._hog = cv2.HOGDescriptor()
        # Static method: class attribute on recent OpenCV, module-level function on older ones.
        get_default = getattr(cv2.HOGDescriptor, 'getDefaultPeopleDetector', None)
        if get_default is None:
            get_default = getattr(cv2, 'HOGDescriptor_getDefaultPeopleDetector')  # noqa: B009
        self._hog.setSVMDetector(np.asarray(get_default(), dtype=np.float32))

    def detect(self, bgr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Detect people; returns ``(boxes (N, 4) int32 xywh, scores (N,) float64)``."""
        img = _check_bgr(bgr)
        if img.shape[1] < self.window[0] or img.shape[0] < self.window[1]:
            return _empty()
        # Positional: the last keyword is 'finalThreshold' on older OpenCV, 'groupThreshold' now.
        rects, weights = self._hog.detectMultiScale(
            img, self.hit_threshold, self.win_stride, self.padding, self.scale,
            float(self.group_threshold))
        boxes, scores = _as_arrays(rects, weights)
        keep = scores >= self.min_score
        return boxes[keep], scores[keep]


def haar_fullbody_path() -> str:
    """Path of ``haarcascade_fullbody.xml`` in the installed OpenCV package."""
    data = getattr(cv2, 'data')  # noqa: B009 (cv2.data is missing from the type stubs)
    return os.path.join(data.haarcascades, 'haarcascade_fullbody.xml')


class HaarFullBodyDetector:
    """Viola-Jones full-body cascade (``haarcascade_fullbody.xml``).

    Parameters
    ----------
    scale_factor : float
        Pyramid scale step (> 1).
    min_neighbors : int
        Neighbouring raw detections required to keep a detection.
    min_size : (int, int)
        Smallest object (w, h) searched, pixels.
    equalize_hist : bool
        Histogram-equalise the grey image first (off by default so that a crop and the full
        frame see the same pixel values).

    Scores are the cascade's final-stage level weights (``detectMultiScale3``).
    """

    window = (14, 28)  # (w, h) of the trained cascade

    def __init__(self, scale_factor: float = 1.1, min_neighbors: int = 3,
                 min_size: tuple[int, int] = (32, 64), equalize_hist: bool = False,
                 cascade_path: str | None = None) -> None:
        if not (np.isfinite(scale_factor) and scale_factor > 1.0):
            raise ValueError(f'scale_factor must be > 1, got {scale_factor!r}')
        if not isinstance(min_neighbors, (int, np.integer)) or min_neighbors < 0:
            raise ValueError(f'min_neighbors must be an int >= 0, got {min_neighbors!r}')
        self.scale_factor = float(scale_factor)
        self.min_neighbors = int(min_neighbors)
        self.min_size = _pair('min_size', min_size, 1)
        self.equalize_hist = bool(equalize_hist)
        path = cascade_path if cascade_path is not None else haar_fullbody_path()
        if not os.path.isfile(path):
            raise FileNotFoundError(f'Haar cascade not found: {path}')
        self._cascade = cv2.CascadeClassifier(path)
        if self._cascade.empty():
            raise ValueError(f'could not load Haar cascade {path}')

    def detect(self, bgr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Detect full bodies; returns ``(boxes (N, 4) int32 xywh, scores (N,) float64)``."""
        img = _check_bgr(bgr)
        if img.shape[1] < self.min_size[0] or img.shape[0] < self.min_size[1]:
            return _empty()
        gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        if self.equalize_hist:
            gray = cv2.equalizeHist(gray)
        rects, _levels, weights = self._cascade.detectMultiScale3(
            gray, scaleFactor=self.scale_factor, minNeighbors=self.min_neighbors,
            minSize=self.min_size, outputRejectLevels=True)
        return _as_arrays(rects, weights)


def make_detector(name: str, **kwargs: object) -> HogPeopleDetector | HaarFullBodyDetector:
    """Detector by name: ``'hog'`` or ``'haar'`` (keyword arguments go to the constructor)."""
    if name == 'hog':
        return HogPeopleDetector(**kwargs)  # type: ignore[arg-type]
    if name == 'haar':
        return HaarFullBodyDetector(**kwargs)  # type: ignore[arg-type]
    raise ValueError(f"unknown detector {name!r} (expected 'hog' or 'haar')")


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
                   context_px: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Run ``detector`` on the SDP crops of ``bgr`` and return full-frame detections.

    Parameters
    ----------
    detector : Detector
        Object with ``detect(bgr) -> (boxes, scores)``.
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
        ~16 * s px for a person detected at pyramid scale s, and SDP partitions are tight
        around the depth edges (a person's feet meet the floor without a depth edge).

    Returns
    -------
    boxes : ndarray, shape (N, 4), int32
        ``(x, y, w, h)`` in full-frame pixels, clipped to the frame, by decreasing score.
    scores : ndarray, shape (N,), float64
    """
    img = _check_bgr(bgr)
    H, W = img.shape[:2]
    mw, mh = _pair('min_size', min_size, 1)
    if not isinstance(context_px, (int, np.integer)) or context_px < 0:
        raise ValueError(f'context_px must be an int >= 0, got {context_px!r}')
    c = int(context_px)
    all_boxes: list[np.ndarray] = []
    all_scores: list[np.ndarray] = []
    for roi in rois:
        rx, ry, rw, rh = (int(v) for v in roi)
        win = crop_window((rx - c, ry - c, rw + 2 * c, rh + 2 * c), img.shape, (mw, mh))
        if win is None:
            continue
        x, y, w, h = win
        crop = img[y:y + h, x:x + w]
        if w < mw or h < mh:
            crop = cv2.copyMakeBorder(crop, 0, max(0, mh - h), 0, max(0, mw - w),
                                      cv2.BORDER_CONSTANT, value=(0, 0, 0))
        boxes, scores = detector.detect(np.ascontiguousarray(crop))
        boxes = np.asarray(boxes, dtype=np.int64).reshape(-1, 4)
        scores = np.asarray(scores, dtype=np.float64).reshape(-1)
        if boxes.shape[0] == 0:
            continue
        bx0 = np.clip(boxes[:, 0] + x, 0, W)
        by0 = np.clip(boxes[:, 1] + y, 0, H)
        bx1 = np.clip(boxes[:, 0] + boxes[:, 2] + x, 0, W)
        by1 = np.clip(boxes[:, 1] + boxes[:, 3] + y, 0, H)
        mapped = np.stack([bx0, by0, bx1 - bx0, by1 - by0], axis=1)
        ok = (mapped[:, 2] > 0) & (mapped[:, 3] > 0)
        all_boxes.append(mapped[ok])
        all_scores.append(scores[ok])
    if not all_boxes:
        return _empty()
    boxes = np.concatenate(all_boxes).astype(np.int32)
    scores = np.concatenate(all_scores)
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
