"""Per-thread scratch buffers of the SDP pipeline, one set per downscaled map shape.

SDP works on a ~320 x 180 map, where the Python overhead of each numpy / OpenCV call and the
page faults of fresh ~0.2 MB temporaries cost as much as the arithmetic; the stages (the
invalid-depth push-pull pyramid, the Sobel edges, the support extension) therefore write into
buffers allocated once per map shape and thread and never returned to callers, so results stay
independent of each other and multi-threaded executors are safe. Pure: numpy only.
"""
from __future__ import annotations

import threading

import numpy as np

__all__ = ['Workspace', 'workspace']

_WORKSPACE = threading.local()


class Workspace:
    """The buffers of all stages and the push-pull pyramid's level sizes for one map shape
    (float32; the comments say which stage uses which buffer)."""

    def __init__(self, shape: tuple[int, int]) -> None:
        h, w = shape
        self.shape = shape
        self.f = np.empty(shape, np.float32)  # 1 / Z (edges, support extension)
        self.gx = np.empty(shape, np.float32)  # Sobel x; before it the push-pull's last level
        self.gy = np.empty(shape, np.float32)  # Sobel y; before it the known weights
        sizes: list[tuple[int, int]] = []  # push-pull levels as cv2 (width, height)
        while True:
            w, h = max(1, (w + 1) // 2), max(1, (h + 1) // 2)
            sizes.append((w, h))
            if (w, h) == (1, 1):
                break
        self.sizes = sizes
        self.zw = [np.empty((sh, sw), np.float32) for sw, sh in sizes]
        self.w = [np.empty((sh, sw), np.float32) for sw, sh in sizes]
        self.val = [np.empty((sh, sw), np.float32) for sw, sh in sizes]
        self.up = [np.empty((sh, sw), np.float32) for sw, sh in sizes]
        self.consts: dict[float, np.ndarray] = {}
        self.band_ext: dict[int, np.ndarray] = {}

    def constant(self, value: float) -> np.ndarray:
        """A float32 map filled with ``value`` (read-only use)."""
        c = self.consts.get(value)
        if c is None:
            if len(self.consts) > 8:
                self.consts.clear()
            c = self.consts[value] = np.full(self.shape, value, dtype=np.float32)
        return c


def workspace(shape: tuple[int, int]) -> Workspace:
    """The calling thread's :class:`Workspace` for ``shape``."""
    spaces = getattr(_WORKSPACE, 'spaces', None)
    if spaces is None:
        spaces = _WORKSPACE.spaces = {}
    ws = spaces.get(shape)
    if ws is None:
        if len(spaces) > 8:  # many different image sizes: start over
            spaces.clear()
        ws = spaces[shape] = Workspace(shape)
    return ws
