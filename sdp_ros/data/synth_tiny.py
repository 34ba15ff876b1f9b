"""A deterministic toy RGB-D sequence: a grey floor/wall with two moving coloured boxes.

Fast at any image size and independent of the rendered ZED / desk scenes, it feeds the soak
and benchmark tools their synthetic frames and gives the tests small bags and frames whose
content is known exactly. ``style='zed'`` fills metric depth (NaN in a corner),
``'bumblebee'`` disparity (0.0 holes) and the salient mask.
"""
from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from sdp_ros.data.synth_common import SynthCamera, SynthFrame, SynthObject


@dataclass
class _Blob:
    instance_id: int
    category: str
    x: float
    y: float
    w: float
    h: float
    z: float
    vx: float
    color: tuple[int, int, int] = field(default=(0, 0, 255))


def tiny_scene(n_frames: int = 4, seed: int = 0, width: int = 64, height: int = 48,
               fps: float = 15.0, start_ns: int = 1_000_000_000, style: str = 'zed',
               frame_id: str = 'tiny_optical') -> tuple[SynthCamera, Iterator[SynthFrame]]:
    """Deterministic toy RGB-D sequence: a grey floor/wall with two moving coloured boxes.

    ``style='zed'`` fills ``depth_m`` (NaN in a corner), ``'bumblebee'`` fills
    ``disparity_px`` (0.0 holes) and ``salient_mask``.
    """
    rng = np.random.default_rng(seed)
    f = 0.9 * width
    cam = SynthCamera(f, f, (width - 1) / 2, (height - 1) / 2, width, height, frame_id, 0.12)
    blobs = [
        _Blob(1, 'person', width * 0.1, height * 0.2, width * 0.2, height * 0.6, 2.0,
              width * 0.02, (40, 60, 200)),
        _Blob(2, 'box', width * 0.6, height * 0.5, width * 0.25, height * 0.3, 1.2,
              -width * 0.01, (200, 120, 30)),
    ]
    period = int(round(1e9 / fps))
    base_noise = rng.integers(0, 12, size=(height, width, 3), dtype=np.uint8)

    def gen() -> Iterator[SynthFrame]:
        for i in range(n_frames):
            color = np.full((height, width, 3), 110, dtype=np.uint8) + base_noise
            depth = np.full((height, width), 4.0, dtype=np.float32)
            inst = np.zeros((height, width), dtype=np.uint16)
            objects = []
            for b in sorted(blobs, key=lambda b: -b.z):
                x0 = int(round(b.x + b.vx * i))
                y0 = int(round(b.y))
                x1, y1 = min(width, x0 + int(b.w)), min(height, y0 + int(b.h))
                x0c, y0c = max(0, x0), max(0, y0)
                if x1 <= x0c or y1 <= y0c:
                    continue
                color[y0c:y1, x0c:x1] = b.color
                depth[y0c:y1, x0c:x1] = b.z
                inst[y0c:y1, x0c:x1] = b.instance_id
                objects.append((b, (x0c, y0c, x1 - x0c, y1 - y0c)))
            out_objs = []
            for b, box in objects:
                total = max(1, box[2] * box[3])
                vis = float((inst == b.instance_id).sum()) / total
                out_objs.append(SynthObject(b.instance_id, b.category, box, b.z, vis,
                                            salient=b.category == 'box'))
            depth[:2, :2] = np.nan
            stamp = start_ns + i * period
            if style == 'zed':
                yield SynthFrame(stamp, color, depth, None, inst, None, out_objs,
                                 {'index': i, 'scene': 'tiny'})
            else:
                disp = np.where(np.isfinite(depth), f * 0.12 / depth, 0.0).astype(np.float32)
                sal = inst == 2
                yield SynthFrame(stamp, color, None, disp, inst, sal, out_objs,
                                 {'index': i, 'sequence': 'tiny'})
    return cam, gen()
