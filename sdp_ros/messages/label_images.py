"""Masks of a Detection2DArray as images people and programs can read. No rclpy.

Two representations, both keyed by ``Detection2D.id`` (a decimal integer, 1..65535):

**Label image** (``mono16``, full resolution, always viewable): pixel = id of the first
detection in array order (the best-ranked) whose mask covers it, :data:`NO_LABEL` (0) where
none does. Exact for every detection whose mask no better one overlaps; where masks overlap the
better one wins. :func:`label_image` builds it, ``labels == id`` is the visible part of a mask.

**Mask atlas** (``mono8``, on demand): every detection's own mask, cropped to its integer box
(:func:`sdp_ros.messages.detections.int_box` of its bbox), stacked top to bottom in array
order, left-aligned, 255 inside, 0 outside, padded with 0 to the widest box::

    rows [o_k, o_k + h_k), columns [0, w_k)  = mask of detection k,  o_k = h_0 + ... + h_(k-1)

so the atlas is ``sum(h_k)`` rows by ``max(w_k)`` columns (a few percent of ``N * H * W``) and
needs no other metadata than the detections of the same frame (same header). With no detection
(or only empty boxes) it is an Image of ``height = 0`` and empty data. :func:`mask_atlas`
builds it, :func:`decode_mask_atlas` / :func:`full_masks` read it back, exactly.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from sensor_msgs.msg import Image
from std_msgs.msg import Header
from vision_msgs.msg import Detection2DArray

from sdp_ros.messages import image_io
from sdp_ros.messages.detections import Box, box_xywh, int_box

__all__ = ['MAX_LABEL', 'NO_LABEL', 'atlas_to_image', 'decode_mask_atlas', 'full_masks',
           'label_image', 'mask_atlas']

#: Label image value where no mask covers the pixel.
NO_LABEL = 0
#: Largest id a mono16 label image can hold.
MAX_LABEL = 65535


def label_image(masks: Sequence[np.ndarray], ids: Sequence[int],
                shape: tuple[int, int]) -> np.ndarray:
    """``(H, W) uint16`` label image: first (best) mask covering a pixel gives its id.

    Parameters
    ----------
    masks : sequence of (H, W) bool arrays
        In array order (best first).
    ids : sequence of int
        Id of each mask, in ``1 .. MAX_LABEL``.
    shape : (H, W)
    """
    if len(masks) != len(ids):
        raise ValueError(f'{len(masks)} masks but {len(ids)} ids')
    out = np.zeros(shape, np.uint16)
    for mask, label in zip(reversed(masks), reversed(ids), strict=True):  # best painted last
        if not 0 < int(label) <= MAX_LABEL:
            raise ValueError(f'label id {label} outside 1..{MAX_LABEL}')
        m = np.asarray(mask, dtype=bool)
        if m.shape != tuple(shape):
            raise ValueError(f'mask shape {m.shape} != image shape {tuple(shape)}')
        out[m] = int(label)
    return out


def _clipped(box: Box, shape: tuple[int, int]) -> Box:
    x, y, w, h = box
    x0, y0 = max(x, 0), max(y, 0)
    x1, y1 = min(x + w, shape[1]), min(y + h, shape[0])
    return x0, y0, max(x1 - x0, 0), max(y1 - y0, 0)


def mask_atlas(masks: Sequence[np.ndarray], boxes: Sequence[Box]) -> np.ndarray:
    """``(sum h, max w) uint8`` atlas of the masks cropped to their boxes (module docstring).

    ``boxes`` are the integer boxes the detections carry (inside the image); pixels of a mask
    outside its box are not represented.
    """
    if len(masks) != len(boxes):
        raise ValueError(f'{len(masks)} masks but {len(boxes)} boxes')
    heights = [int(b[3]) for b in boxes]
    width = max((int(b[2]) for b in boxes), default=0)
    out = np.zeros((sum(heights), width if sum(heights) else 0), np.uint8)
    row = 0
    for mask, (x, y, w, h) in zip(masks, boxes, strict=True):
        m = np.asarray(mask, dtype=bool)
        if (x, y, w, h) != _clipped((x, y, w, h), m.shape):
            raise ValueError(f'box {(x, y, w, h)} outside the {m.shape[1]}x{m.shape[0]} mask')
        out[row:row + h, :w][m[y:y + h, x:x + w]] = 255
        row += h
    return out


def atlas_to_image(atlas: np.ndarray, header: Header | None) -> Image:
    """mono8 Image of an atlas; ``height = 0`` and empty data when it has no rows."""
    if atlas.size == 0:
        return Image(header=image_io.copy_header(header), height=0, width=0, encoding='mono8',
                     is_bigendian=0, step=0, data=b'')
    return image_io.mono8_to_image(atlas, header)


def decode_mask_atlas(detections: Detection2DArray, atlas: Image) -> list[tuple[Box, np.ndarray]]:
    """Consumer side: ``[(box (x, y, w, h), mask (h, w) bool), ...]`` in detection order.

    ``detections`` and ``atlas`` must be of the same frame (same ``header.stamp``).

    Raises
    ------
    ValueError
        Different stamps, or an atlas that does not hold the detections' boxes.
    """
    if atlas.header.stamp != detections.header.stamp:
        raise ValueError('detections and mask atlas are from different frames')
    boxes = [int_box(box_xywh(d)) for d in detections.detections]
    rows = sum(b[3] for b in boxes)
    width = max((b[2] for b in boxes), default=0)
    if rows == 0:
        if int(atlas.height) != 0:
            raise ValueError(f'no mask rows expected, the atlas has height {atlas.height}')
        return [(b, np.zeros((b[3], b[2]), bool)) for b in boxes]
    if atlas.encoding != 'mono8' or int(atlas.height) != rows or int(atlas.width) < width:
        raise ValueError(f'atlas {atlas.encoding} {atlas.width}x{atlas.height} does not hold '
                         f'{len(boxes)} masks of {rows} rows, up to {width} wide')
    arr = image_io.image_to_array(atlas)
    out = []
    row = 0
    for b in boxes:
        out.append((b, arr[row:row + b[3], :b[2]] > 127))
        row += b[3]
    return out


def full_masks(detections: Detection2DArray, atlas: Image,
               shape: tuple[int, int]) -> list[np.ndarray]:
    """The detections' masks as full ``(H, W) bool`` images, in detection order."""
    out = []
    for (x, y, w, h), crop in decode_mask_atlas(detections, atlas):
        m = np.zeros(shape, bool)
        cx, cy, cw, ch = _clipped((x, y, w, h), shape)
        m[cy:cy + ch, cx:cx + cw] = crop[cy - y:cy - y + ch, cx - x:cx - x + cw]
        out.append(m)
    return out
