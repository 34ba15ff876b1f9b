"""Generated RGB-D frames on which every node parameter changes the result.

The runtime parameter tests (``test/nodes/test_runtime_params.py``) need one frame per node
whose output depends on each parameter at some value: :func:`sdp_scene` (ground plane, boxes
near and far, a window beyond 20 m, holes and a blind band), :func:`rich_scene` (textured
coloured objects, sparse depth) for the saliency node and :func:`discovery_scene` (plus a
dome and depth noise growing with Z^2, so the M2 plane tolerances matter).
"""
from __future__ import annotations

import numpy as np


def sdp_scene(w: int = 640, h: int = 480) -> tuple[np.ndarray, np.ndarray]:
    """``(bgr uint8, depth float32 m, NaN unknown)`` for SDP."""
    rows = np.arange(h, dtype=np.float32)[:, None]
    depth = np.full((h, w), 9.0, np.float32)  # back wall
    horizon = h // 3
    floor = 1.2 * 300.0 / np.maximum(rows - horizon, 1.0)  # ground plane, camera 1.2 m high
    depth = np.where(rows > horizon, np.minimum(floor, 9.0), depth).astype(np.float32)
    depth[20:140, 420:600] = 25.0  # a window: beyond 20 m
    depth[100:300, 60:160] = 3.0  # a person-sized box
    depth[200:280, 200:300] = 2.0  # a table-top box
    depth[150:200, 210:260] = 1.6  # a smaller box on it
    depth[250:330, 340:420] = 0.2  # something very near
    depth[300:420, 450:560] = np.nan  # a large hole
    depth[120:128, 330:338] = np.nan  # a small hole
    depth[:, :40] = np.nan  # the left blind band
    rng = np.random.default_rng(3)
    bgr = rng.integers(60, 160, size=(h, w, 3), dtype=np.uint8)
    return bgr, depth


def rich_scene(w: int = 320, h: int = 240, seed: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """Textured coloured objects on a floor, sparse depth in one corner."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    bgr = np.stack([90 + 40 * xx / w, 100 + 30 * yy / h, 120 - 20 * xx / w], -1)
    depth = np.where(yy > h / 3, 100.0 / np.maximum(yy - h / 3, 1.0), 6.0)
    depth = np.minimum(depth, 6.0).astype(np.float32)
    objs = [((30, 60, 70, 120), (40, 60, 210), 2.0), ((150, 110, 80, 60), (200, 120, 30), 1.4),
            ((250, 40, 50, 50), (30, 200, 60), 3.0), ((120, 20, 30, 30), (220, 220, 230), 5.0)]
    for (x, y, bw, bh), col, z in objs:
        bgr[y:y + bh, x:x + bw] = col
        bgr[y:y + bh:6, x:x + bw] = np.array(col) * 0.6  # stripes: two colours
        depth[y:y + bh, x:x + bw] = z
    bgr = bgr + rng.normal(0, 6, bgr.shape)
    sprinkle = (rng.random((h, w)) < 0.4) & (xx > 200) & (yy > 150)
    depth[sprinkle] = np.nan
    depth[:12, :30] = np.nan
    return np.clip(bgr, 0, 255).astype(np.uint8), depth


def discovery_scene(w: int = 320, h: int = 240, seed: int = 7) -> tuple[np.ndarray, np.ndarray]:
    """:func:`rich_scene` with a dome on the floor and depth noise ~ 4 mm * Z^2."""
    bgr, depth = rich_scene(w, h, seed)
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    r2 = ((xx - 80) ** 2 + (yy - 200) ** 2) / 30.0 ** 2
    dome = r2 < 1
    depth[dome] = (1.2 - 0.15 * np.sqrt(1 - r2[dome])).astype(np.float32)
    bgr[dome] = (150, 40, 160)
    depth += (rng.normal(0, 1, depth.shape) * 0.004 * depth ** 2).astype(np.float32)
    return bgr, depth


def shifted(bgr: np.ndarray, depth: np.ndarray, dx: int) -> tuple[np.ndarray, np.ndarray]:
    """The frame with its content moved ``dx`` pixels right (edge columns repeated)."""
    idx = np.clip(np.arange(bgr.shape[1]) - dx, 0, bgr.shape[1] - 1)
    return np.ascontiguousarray(bgr[:, idx]), np.ascontiguousarray(depth[:, idx])
