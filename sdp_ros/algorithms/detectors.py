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

import math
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
        img = _check_bgr(bgr)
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
            return _empty()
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
    img = _check_bgr(bgr)
    H, W = img.shape[:2]
    mw, mh = _pair('min_size', min_size, 1)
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
        return _empty()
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
        return _empty()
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
