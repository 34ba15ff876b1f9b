"""Pedestrian detectors run on full frames or on SDP regions (paper Sec. IV, Fig. 1 step 6).

Pure module (OpenCV + numpy, no rclpy). Two classical CPU detectors are wrapped behind one
interface, ``detect(bgr) -> (boxes (N, 4) int32 xywh, scores (N,) float64)``:

- :class:`HogPeopleDetector` - Dalal & Triggs HOG + linear SVM (the paper's "HOG and SVM",
  OpenCV's default people detector, 64 x 128 window).
- :class:`HaarFullBodyDetector` - Viola-Jones cascade ``haarcascade_fullbody.xml`` shipped with
  opencv-python(-headless) 4.x (14 x 28 window), a cheap extra baseline.

:class:`DetectorConfig` holds a detector's settings (the ``people_detector`` parameters) and
:func:`build_detector` makes the detector from it. Running a detector on SDP regions (crop
windows, NMS, person boxes) is :mod:`sdp_ros.algorithms.region_detection`.

HOG on crops, aligned with the full frame
-----------------------------------------
A sliding-window detector run on a crop does not see what it sees on the full frame: OpenCV
resizes the *crop* for each pyramid level (another resampling of the pixels) and lays its
window grid from the crop's corner, so near-threshold windows flip and OpenCV's grouping
(>= 3 raw hits per person) loses or gains people at random (measured on the ZED-style bags:
2-3 of 22 HOG detections lost whatever the context). :meth:`HogPeopleDetector.detect_regions`
runs the full frame's pyramid instead: every level is the full frame resized exactly as
``detectMultiScale`` resizes it (only the part up to the regions' far corner is resized), the
regions are cut from the level at multiples of the window stride, so each window inside a
region sees the same pixels at the same grid position as on the full frame, and the raw hits of
all regions are grouped once. A region that covers the frame gives exactly ``detectMultiScale``'s
boxes and scores (tested); smaller regions give exactly the full-frame detections whose windows
(and grouped neighbours) lie inside them.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
import math
import os
from typing import Any, Protocol

import cv2
import numpy as np
import numpy.typing as npt

from sdp_ros.algorithms.params import config_params, param
from sdp_ros.algorithms.person_height import (
    DEFAULT_MAX_PERSON_HEIGHT_M,
    DEFAULT_MIN_PERSON_HEIGHT_M,
)


class Detector(Protocol):
    """Anything with ``detect(bgr) -> (boxes (N, 4) int32 xywh, scores (N,) float64)``."""

    def detect(self, bgr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ...


def empty_detections() -> tuple[np.ndarray, np.ndarray]:
    """No detections: ``(boxes (0, 4) int32, scores (0,) float64)``."""
    return np.zeros((0, 4), dtype=np.int32), np.zeros((0,), dtype=np.float64)


def _as_arrays(rects: object, weights: object) -> tuple[np.ndarray, np.ndarray]:
    boxes = np.asarray(rects, dtype=np.int64).reshape(-1, 4).astype(np.int32)
    scores = np.asarray(weights, dtype=np.float64).reshape(-1)
    if scores.shape[0] != boxes.shape[0]:
        scores = np.ones(boxes.shape[0], dtype=np.float64)
    return boxes, scores


def check_bgr(bgr: np.ndarray) -> np.ndarray:
    """``bgr`` as an array; ValueError unless it is ``(H, W, 3) uint8``."""
    img = np.asarray(bgr)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise ValueError(f'expected an (H, W, 3) uint8 BGR image, got {img.shape} {img.dtype}')
    return img


def int_pair(name: str, v: tuple[int, int], lo: int) -> tuple[int, int]:
    """``v`` as two Python ints, each ``>= lo`` (ValueError naming ``name`` otherwise)."""
    if len(v) != 2 or not all(isinstance(a, (int, np.integer)) and a >= lo for a in v):
        raise ValueError(f'{name} must be two ints >= {lo}, got {v!r}')
    return int(v[0]), int(v[1])


#: Interpolation OpenCV's ``HOGDescriptor.detectMultiScale`` resizes pyramid levels with (4.x).
HOG_LEVEL_INTERPOLATION = cv2.INTER_LINEAR_EXACT


def hog_scales(width: int, height: int, scale: float, window: tuple[int, int] = (64, 128),
               max_levels: int = 64) -> list[float]:
    """Pyramid scales ``detectMultiScale`` evaluates on a ``width x height`` image.

    ``1, scale, scale**2, ...`` up to and including the first level whose resized image
    (``round(size / s)``) is smaller than the window (OpenCV's loop; that last level holds no
    window), at most ``max_levels``.
    """
    out: list[float] = []
    s = 1.0
    for _ in range(max_levels):
        out.append(s)
        if (_cv_round(width / s) < window[0] or _cv_round(height / s) < window[1]
                or scale <= 1.0):
            break
        s *= scale
    return out


def _cv_round(v: float) -> int:
    """``cvRound``: nearest integer, halves to even (the FPU's default mode, as ``round``)."""
    return int(round(v))


def group_rectangles(rects: npt.ArrayLike, weights: npt.ArrayLike, group_threshold: int,
                     eps: float = 0.2) -> tuple[np.ndarray, np.ndarray]:
    """Group raw sliding-window hits the way OpenCV's HOG ``detectMultiScale`` does.

    Rectangles are *similar* when every side differs by at most
    ``eps * (min(w1, w2) + min(h1, h2)) / 2``; clusters are the connected components of that
    relation. A cluster with more than ``group_threshold`` members gives the rounded mean of
    its rectangles and the largest weight of its members; a cluster rectangle lying (within
    ``eps`` of the other's size) inside another cluster's rectangle is dropped when the other
    has more than ``max(3, n)`` members or its own count ``n`` is below 3.
    ``group_threshold <= 0`` returns the input unchanged.

    Returns
    -------
    rects : ndarray, shape (N, 4), int32
    weights : ndarray, shape (N,), float64
    """
    r = np.asarray(rects, dtype=np.int64).reshape(-1, 4)
    wts = np.asarray(weights, dtype=np.float64).reshape(-1)
    if wts.shape[0] != r.shape[0]:
        raise ValueError(f'{r.shape[0]} rectangles but {wts.shape[0]} weights')
    if group_threshold <= 0 or r.shape[0] == 0:
        return r.astype(np.int32), wts
    n = r.shape[0]
    x, y, w, h = (r[:, i] for i in range(4))
    delta = eps * (np.minimum(w[:, None], w[None, :]) + np.minimum(h[:, None], h[None, :])) * 0.5
    similar = ((np.abs(x[:, None] - x[None, :]) <= delta)
               & (np.abs(y[:, None] - y[None, :]) <= delta)
               & (np.abs((x + w)[:, None] - (x + w)[None, :]) <= delta)
               & (np.abs((y + h)[:, None] - (y + h)[None, :]) <= delta))
    parent = list(range(n))

    def root(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    ii, jj = np.nonzero(np.triu(similar, 1))
    for a, b in zip(ii.tolist(), jj.tolist(), strict=True):
        ra, rb = root(a), root(b)
        if ra != rb:
            parent[rb] = ra
    _, labels = np.unique([root(i) for i in range(n)], return_inverse=True)
    nc = int(labels.max()) + 1
    count = np.bincount(labels, minlength=nc)
    sums = np.zeros((nc, 4), np.float64)
    np.add.at(sums, labels, r)
    best = np.full(nc, -np.inf)
    np.maximum.at(best, labels, wts)
    mean = np.rint(sums / count[:, None]).astype(np.int64)  # saturate_cast<int> rounds
    keep_r: list[np.ndarray] = []
    keep_w: list[float] = []
    for i in range(nc):
        n1 = int(count[i])
        if n1 <= group_threshold:
            continue
        r1 = mean[i]
        inside = False
        for j in range(nc):
            n2 = int(count[j])
            if j == i or n2 <= group_threshold:
                continue
            r2 = mean[j]
            dx, dy = _cv_round(r2[2] * eps), _cv_round(r2[3] * eps)
            if (r1[0] >= r2[0] - dx and r1[1] >= r2[1] - dy
                    and r1[0] + r1[2] <= r2[0] + r2[2] + dx
                    and r1[1] + r1[3] <= r2[1] + r2[3] + dy and (n2 > max(3, n1) or n1 < 3)):
                inside = True
                break
        if not inside:
            keep_r.append(r1)
            keep_w.append(float(best[i]))
    return (np.asarray(keep_r, dtype=np.int32).reshape(-1, 4),
            np.asarray(keep_w, dtype=np.float64))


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
        self.win_stride = int_pair('win_stride', win_stride, 1)
        self.padding = int_pair('padding', padding, 0)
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
        img = check_bgr(bgr)
        if img.shape[1] < self.window[0] or img.shape[0] < self.window[1]:
            return empty_detections()
        # Positional: the last keyword is 'finalThreshold' on older OpenCV, 'groupThreshold' now.
        rects, weights = self._hog.detectMultiScale(
            img, self.hit_threshold, self.win_stride, self.padding, self.scale,
            float(self.group_threshold))
        boxes, scores = _as_arrays(rects, weights)
        keep = scores >= self.min_score
        return boxes[keep], scores[keep]

    def detect_regions(self, bgr: np.ndarray, regions: list[tuple[int, int, int, int]]
                       ) -> tuple[np.ndarray, np.ndarray]:
        """Full-frame-aligned detection restricted to ``regions`` (module docstring).

        Parameters
        ----------
        bgr : ndarray, shape (H, W, 3), uint8
            The full frame (pixels outside the regions are read only within one window
            stride of them, by the level resampling).
        regions : list of (x, y, w, h)
            Full-frame rectangles; a window is evaluated when the level pixels it and its
            gradients read are resampled from inside one of them (>= 2 level pixels inside a
            region edge that is not the image border), so pixels outside the regions never
            matter (people_detector pastes crops into a black frame and gets the same boxes).

        Returns
        -------
        boxes : ndarray, shape (N, 4), int32
            Full-frame ``(x, y, w, h)`` detection windows, grouped as by ``detectMultiScale``.
        scores : ndarray, shape (N,), float64
        """
        img = check_bgr(bgr)
        H, W = img.shape[:2]
        ww, wh = self.window
        sx, sy = self.win_stride
        px, py = self.padding
        regs = []
        for reg in regions:
            x, y, w, h = (int(v) for v in reg)
            x0, y0, x1, y1 = max(x, 0), max(y, 0), min(x + w, W), min(y + h, H)
            if x1 > x0 and y1 > y0:
                regs.append((x0, y0, x1, y1))
        if not regs:
            return empty_detections()
        full = regs == [(0, 0, W, H)]
        ext_x = max(r[2] for r in regs)
        ext_y = max(r[3] for r in regs)
        rects: list[tuple[int, int, int, int]] = []
        weights: list[float] = []
        for s in hog_scales(W, H, self.scale, self.window):
            lw, lh = _cv_round(W / s), _cv_round(H / s)
            if lw < ww or lh < wh:
                continue
            if (lw, lh) == (W, H):
                level = img
            else:
                # Resize only the frame part the regions need: with explicit fx / fy OpenCV
                # maps destination to source pixels exactly as for the whole frame.
                cw = min(W, int(math.ceil((math.ceil(ext_x / s) + 2 * sx) * s)) + 2)
                ch = min(H, int(math.ceil((math.ceil(ext_y / s) + 2 * sy) * s)) + 2)
                src = img if (cw, ch) == (W, H) else img[:ch, :cw]
                if (cw, ch) == (W, H):
                    level = cv2.resize(src, (lw, lh), interpolation=HOG_LEVEL_INTERPOLATION)
                else:
                    level = cv2.resize(src, None, fx=lw / W, fy=lh / H,
                                       interpolation=HOG_LEVEL_INTERPOLATION)
            # Windows whose pixels (and gradient neighbours) come from inside a region:
            # level columns [ceil(x0 / s) + 2, floor(x1 / s) - 2], or up to the padding at
            # the image border. Each level crop starts one stride before the first of them on
            # the stride grid (hog.detect's own border gradients stay outside); overlapping
            # crops are scanned once, as their bounding box when that is not larger.
            limits, crops = [], []
            for x0, y0, x1, y1 in regs:
                lo_x = -px if x0 == 0 else int(math.ceil(x0 / s)) + 2
                lo_y = -py if y0 == 0 else int(math.ceil(y0 / s)) + 2
                hi_x = (lw + px if x1 >= W else int(math.floor(x1 / s)) - 2) - ww
                hi_y = (lh + py if y1 >= H else int(math.floor(y1 / s)) - 2) - wh
                if hi_x < lo_x or hi_y < lo_y:
                    continue
                a0 = 0 if x0 == 0 else max(0, (lo_x // sx - 1) * sx)
                b0 = 0 if y0 == 0 else max(0, (lo_y // sy - 1) * sy)
                a1 = min(level.shape[1], lw if x1 >= W else hi_x + ww + 2 * sx)
                b1 = min(level.shape[0], lh if y1 >= H else hi_y + wh + 2 * sy)
                limits.append((lo_x, hi_x, lo_y, hi_y))
                crops.append(([len(limits) - 1], (a0, b0, a1, b1)))
            for members, (a0, b0, a1, b1) in _merge_crops(crops):
                if a1 - a0 < ww or b1 - b0 < wh:
                    continue
                crop = level if full else np.ascontiguousarray(level[b0:b1, a0:a1])
                found, found_w = self._hog.detect(crop, self.hit_threshold, self.win_stride,
                                                  self.padding)
                if len(found) == 0:
                    continue
                pts = np.asarray(found).reshape(-1, 2).tolist()
                ws = np.asarray(found_w, dtype=np.float64).reshape(-1).tolist()
                for (qx, qy), wv in zip(pts, ws, strict=True):
                    if not (a0 == 0 or qx >= sx) or not (b0 == 0 or qy >= sy):
                        continue  # the crop's own border gradients
                    gx, gy = qx + a0, qy + b0
                    if not any(lim[0] <= gx <= lim[1] and lim[2] <= gy <= lim[3]
                               for lim in (limits[i] for i in members)):
                        continue
                    rects.append((_cv_round(gx * s), _cv_round(gy * s),
                                  _cv_round(ww * s), _cv_round(wh * s)))
                    weights.append(wv)
        boxes, scores = group_rectangles(rects, weights, self.group_threshold)
        keep = scores >= self.min_score
        return boxes[keep], scores[keep]


def _merge_crops(crops: list[tuple[list[int], tuple[int, int, int, int]]]
                 ) -> list[tuple[list[int], tuple[int, int, int, int]]]:
    """Merge overlapping ``(x0, y0, x1, y1)`` crops whose bounding box is no larger than the
    two crops together (a shared area is then scanned once); members are concatenated."""
    out = list(crops)
    merged = True
    while merged and len(out) > 1:
        merged = False
        for i in range(len(out)):
            for j in range(i + 1, len(out)):
                (mi, (a0, b0, a1, b1)), (mj, (c0, d0, c1, d1)) = out[i], out[j]
                if a0 >= c1 or c0 >= a1 or b0 >= d1 or d0 >= b1:
                    continue
                box = (min(a0, c0), min(b0, d0), max(a1, c1), max(b1, d1))
                area = (box[2] - box[0]) * (box[3] - box[1])
                if area <= (a1 - a0) * (b1 - b0) + (c1 - c0) * (d1 - d0):
                    out[i] = (mi + mj, box)
                    del out[j]
                    merged = True
                    break
            if merged:
                break
    return out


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
        self.min_size = int_pair('min_size', min_size, 1)
        self.equalize_hist = bool(equalize_hist)
        path = cascade_path if cascade_path is not None else haar_fullbody_path()
        if not os.path.isfile(path):
            raise FileNotFoundError(f'Haar cascade not found: {path}')
        self._cascade = cv2.CascadeClassifier(path)
        if self._cascade.empty():
            raise ValueError(f'could not load Haar cascade {path}')

    def detect(self, bgr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Detect full bodies; returns ``(boxes (N, 4) int32 xywh, scores (N,) float64)``."""
        img = check_bgr(bgr)
        if img.shape[1] < self.min_size[0] or img.shape[0] < self.min_size[1]:
            return empty_detections()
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


#: Names :func:`make_detector` and :class:`DetectorConfig` accept.
DETECTOR_NAMES = ('hog', 'haar')
#: ``box_mode`` values (:func:`sdp_ros.algorithms.region_detection.to_person_boxes`).
BOX_MODES = ('person', 'window')


@dataclass(frozen=True)
class DetectorConfig:
    """A people detector's settings and the post-processing of its boxes.

    The fields are the ``people_detector`` node's detector parameters (one declaration: the
    node builds its parameter list from them). Only the fields of the chosen ``detector``
    matter; :func:`build_detector` makes the detector. Raises ValueError for a value outside
    its declared range or choices, and for a HOG window stride that is not a multiple of 8.
    """

    detector: str = param(
        'hog', "detector: 'hog' (Dalal & Triggs HOG + linear SVM, OpenCV's default people "
        "detector, 64 x 128 window: the paper's HOG and SVM, Sec. IV) or 'haar' (Viola-Jones "
        'full-body cascade haarcascade_fullbody.xml, 14 x 28 window)', choices=DETECTOR_NAMES)
    hog_win_stride_px: int = param(
        8, 'HOG sliding-window step, px (a multiple of 8, the HOG block stride)', min=8, max=64)
    hog_padding_px: int = param(8, 'HOG detectMultiScale padding around the image, px',
                                min=0, max=64)
    hog_scale: float = param(1.05, 'HOG pyramid scale step (1.2 is ~3x faster and finds fewer '
                             'people)', min=1.01, max=2.0)
    hog_hit_threshold: float = param(0.0, 'HOG SVM decision threshold of a raw window hit',
                                     min=-10.0, max=10.0)
    hog_aligned_crops: bool = param(
        False, "rois / crops modes: true = HOG on the full frame's pyramid restricted to the "
        'regions (every window sees the pixels it sees on the full frame; one core), false = '
        'detectMultiScale on each region (default: 2.0x the full-frame rate at the same ACC '
        'behind sdp_node margin_px 64, docs/results/benchmark.md)')
    hog_group_threshold: int = param(2, 'HOG rectangle-grouping threshold (OpenCV '
                                     'groupThreshold: raw hits a person needs; 0 = no '
                                     'grouping)', min=0, max=20)
    haar_scale_factor: float = param(1.1, 'Haar pyramid scale step', min=1.01, max=2.0)
    haar_min_neighbors: int = param(3, 'Haar neighbouring raw detections required to keep one',
                                    min=0, max=50)
    haar_min_width_px: int = param(32, 'Haar smallest object width searched, px',
                                   min=1, max=4096)
    haar_min_height_px: int = param(64, 'Haar smallest object height searched, px',
                                    min=1, max=4096)
    haar_equalize_hist: bool = param(False, 'Haar: histogram-equalise the grey image first '
                                     '(off: a crop and the full frame see the same pixels)')
    nms_iou: float = param(0.45, 'IoU above which NMS suppresses the lower-scored box (all '
                           'modes; merges duplicates across crops in rois / crops)',
                           min=0.0, max=1.0)
    min_score: float = param(0.0, 'drop detections scoring below this (HOG SVM margin, '
                             'Haar final-stage weight: not a probability)', min=-100.0,
                             max=100.0)
    box_mode: str = param('person', "'person' (the person box inside the detector window, "
                          'PERSON_IN_WINDOW of sdp_ros.algorithms.region_detection) or '
                          "'window' (raw detector window)", choices=BOX_MODES)
    min_person_height_m: float = param(
        DEFAULT_MIN_PERSON_HEIGHT_M, 'reject a detection whose person box is shorter than this '
        'at its torso depth (h_px * Z / fy; needs registered depth and camera_info, '
        'sdp_ros.algorithms.person_height; boxes touching the top / bottom border and boxes '
        'without valid depth are kept), m; 0 = off', min=0.0, max=10.0)
    max_person_height_m: float = param(
        DEFAULT_MAX_PERSON_HEIGHT_M, 'reject a detection whose person box is taller than this '
        'at its torso depth (boxes without valid depth are kept), m; 0 = off',
        min=0.0, max=10.0)

    def __post_init__(self) -> None:
        for spec in config_params(DetectorConfig):
            reason = spec.check(getattr(self, spec.name))
            if reason:
                raise ValueError(reason)
        if self.detector == 'hog' and self.hog_win_stride_px % 8:
            raise ValueError('hog_win_stride_px must be a multiple of 8, '
                             f'got {self.hog_win_stride_px}')
        lo, hi = self.min_person_height_m, self.max_person_height_m
        if lo and hi and lo >= hi:
            raise ValueError(f'min_person_height_m ({lo}) must be below max_person_height_m '
                             f'({hi}) unless one is 0 (off)')

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> DetectorConfig:
        """The config of the fields' entries of a parameter ``values`` dict (others ignored)."""
        return cls(**{f.name: values[f.name] for f in fields(cls) if f.name in values})


def build_detector(cfg: DetectorConfig) -> HogPeopleDetector | HaarFullBodyDetector:
    """The detector ``cfg`` describes (:func:`make_detector` with its settings)."""
    if cfg.detector == 'hog':
        s, p = int(cfg.hog_win_stride_px), int(cfg.hog_padding_px)
        return make_detector('hog', win_stride=(s, s), padding=(p, p),
                             scale=float(cfg.hog_scale),
                             hit_threshold=float(cfg.hog_hit_threshold),
                             group_threshold=int(cfg.hog_group_threshold))
    return make_detector('haar', scale_factor=float(cfg.haar_scale_factor),
                         min_neighbors=int(cfg.haar_min_neighbors),
                         min_size=(int(cfg.haar_min_width_px), int(cfg.haar_min_height_px)),
                         equalize_hist=bool(cfg.haar_equalize_hist))
