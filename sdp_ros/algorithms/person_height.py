"""Metric height check of person detections against depth (false positives on people-free scenes).

Pure module (numpy, no rclpy). A person detector's box of height ``h`` pixels whose torso lies
at depth ``Z`` metres spans ``h * Z / fy`` metres (pinhole camera, ``fy`` the focal length in
pixels): a box that cannot be a person at its depth -- a 0.3 m high "person" on a desk at 1 m,
a 4 m high one on a facade -- is rejected. This is a physical test, not a learned one: the
limits are a person's standing height widened by the detector's box-size error
(:data:`DEFAULT_MIN_PERSON_HEIGHT_M`, :data:`DEFAULT_MAX_PERSON_HEIGHT_M`), nothing is fitted
to data. A box without valid depth on its torso is kept (no evidence against it), and a box
touching the top or bottom image border is only checked against the upper limit (the person
may continue outside the image, so the visible part can be short). ``fy`` is the colour
camera's, and the depth must be registered to the colour image (the same pixel grid).
"""
from __future__ import annotations

import numpy as np
import numpy.typing as npt

#: Lower limit, m: a standing child of ~1.0 m, less the ~20 % by which a HOG person box
#: (:data:`sdp_ros.algorithms.region_detection.PERSON_IN_WINDOW`) can under-size a person.
DEFAULT_MIN_PERSON_HEIGHT_M = 0.8
#: Upper limit, m: a tall adult of ~2.1 m plus the same ~20 % box-size error.
DEFAULT_MAX_PERSON_HEIGHT_M = 2.5


def torso_depths_m(boxes: npt.ArrayLike, depth_m: np.ndarray, center_frac: float = 0.5
                   ) -> np.ndarray:
    """Median valid depth of each box's central region (the torso of a full-body box).

    Parameters
    ----------
    boxes : array_like, shape (N, 4)
        ``(x, y, w, h)`` pixel boxes on the depth image's grid (clipped to it).
    depth_m : ndarray, shape (H, W)
        Depth in metres; NaN, +-inf and values <= 0 are invalid.
    center_frac : float
        Side share of the central region (0.5 = the middle half in x and in y), in (0, 1].

    Returns
    -------
    ndarray, shape (N,), float64
        Metres; NaN where the region holds no valid depth.
    """
    if not 0.0 < center_frac <= 1.0:
        raise ValueError(f'center_frac must be in (0, 1], got {center_frac!r}')
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    d = np.asarray(depth_m, dtype=np.float64)
    if d.ndim != 2:
        raise ValueError(f'depth_m must be (H, W), got shape {d.shape}')
    H, W = d.shape
    out = np.full(b.shape[0], np.nan)
    margin = 0.5 * (1.0 - center_frac)
    for i, (x, y, w, h) in enumerate(b):
        c0 = int(np.clip(np.floor(x + margin * w), 0, W))
        c1 = int(np.clip(np.ceil(x + (1.0 - margin) * w), 0, W))
        r0 = int(np.clip(np.floor(y + margin * h), 0, H))
        r1 = int(np.clip(np.ceil(y + (1.0 - margin) * h), 0, H))
        region = d[r0:r1, c0:c1]
        valid = region[np.isfinite(region) & (region > 0.0)]
        if valid.size:
            out[i] = float(np.median(valid))
    return out


def metric_heights_m(boxes: npt.ArrayLike, depth_m: np.ndarray, fy: float) -> np.ndarray:
    """Height in metres of each box at its torso depth: ``h_px * Z / fy``.

    Parameters
    ----------
    boxes : array_like, shape (N, 4)
        ``(x, y, w, h)`` pixel boxes.
    depth_m : ndarray, shape (H, W)
        Registered depth, metres (NaN invalid).
    fy : float
        Vertical focal length, pixels (> 0).

    Returns
    -------
    ndarray, shape (N,), float64
        Metres; NaN for boxes without valid torso depth (:func:`torso_depths_m`).
    """
    if not (np.isfinite(fy) and fy > 0.0):
        raise ValueError(f'fy must be a positive focal length in pixels, got {fy!r}')
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    return b[:, 3] * torso_depths_m(b, depth_m) / float(fy)


def plausible_person_mask(boxes: npt.ArrayLike, depth_m: np.ndarray, fy: float,
                          min_height_m: float = DEFAULT_MIN_PERSON_HEIGHT_M,
                          max_height_m: float = DEFAULT_MAX_PERSON_HEIGHT_M) -> np.ndarray:
    """Which person boxes can be a person at their depth (module docstring).

    Parameters
    ----------
    boxes : array_like, shape (N, 4)
        ``(x, y, w, h)`` person boxes (not detector windows), pixels of the depth grid.
    depth_m : ndarray, shape (H, W)
        Registered depth, metres (NaN invalid).
    fy : float
        Vertical focal length, pixels.
    min_height_m, max_height_m : float
        Plausible metric height range, m; 0 turns that side off. A box touching the top or
        bottom image row is not checked against ``min_height_m`` (clipped person).

    Returns
    -------
    ndarray, shape (N,), bool
        True = keep (plausible, or no valid depth to judge by).
    """
    if min_height_m < 0.0 or max_height_m < 0.0:
        raise ValueError('min_height_m and max_height_m must be >= 0 (0 = off)')
    if min_height_m and max_height_m and min_height_m >= max_height_m:
        raise ValueError(f'min_height_m ({min_height_m}) must be below max_height_m '
                         f'({max_height_m})')
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    keep = np.ones(b.shape[0], dtype=bool)
    if b.shape[0] == 0 or (not min_height_m and not max_height_m):
        return keep
    heights = metric_heights_m(b, depth_m, fy)
    known = np.isfinite(heights)
    if max_height_m:
        keep &= ~(known & (heights > max_height_m))
    if min_height_m:
        H = np.asarray(depth_m).shape[0]
        clipped = (b[:, 1] <= 0.0) | (b[:, 1] + b[:, 3] >= H)
        keep &= ~(known & ~clipped & (heights < min_height_m))
    return keep
