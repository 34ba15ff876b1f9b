"""Per-frame lists of things as ``vision_msgs/msg/Detection2DArray``. No rclpy.

Every structured result of sdp_ros (SDP ROIs, people detections, discovery candidates,
attention foci) is a ``Detection2DArray`` with the header of the colour image it was computed
on, one ``Detection2D`` per item, in the node's order (documented per node), and:

* ``bbox``: the axis-aligned box in **full-resolution pixels**, centre + size as vision_msgs
  defines them. The box of integer columns ``x .. x + w - 1`` and rows ``y .. y + h - 1``
  (top-left ``(x, y)``, ``w x h`` pixels) is written in pixel-edge coordinates:
  ``center.position = (x + w / 2, y + h / 2)``, ``size_x = w``, ``size_y = h``,
  ``center.theta = 0``. So ``x = center.position.x - size_x / 2`` exactly
  (:func:`box_xywh`).
* ``results``: one ``ObjectHypothesisWithPose`` whose ``hypothesis.class_id`` and ``score``
  are documented per node; the pose is left at its default (sdp_ros estimates none).
* ``id``: links the detection to its other outputs (its crop, its value in a label image);
  documented per node. ``detection.header`` repeats the array's header.

Consumers need nothing from sdp_ros: ``vision_msgs`` and the rules above are the interface.
The helpers here are the producer side and a convenience for Python consumers.
"""
from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from std_msgs.msg import Header
from vision_msgs.msg import (
    BoundingBox2D,
    Detection2D,
    Detection2DArray,
    ObjectHypothesis,
    ObjectHypothesisWithPose,
)

from sdp_ros.messages.image_io import copy_header

__all__ = ['Box', 'DetectionError', 'Item', 'box_xywh', 'boxes_xywh', 'detection',
           'detection_array', 'int_box', 'items_of']

#: ``(x, y, w, h)``: top-left pixel and size in pixels (full resolution).
Box = tuple[int, int, int, int]


class DetectionError(ValueError):
    """A Detection2DArray does not follow the sdp_ros conventions (e.g. no results)."""


@dataclass(frozen=True)
class Item:
    """One detection before it becomes a message (or after :func:`items_of` decoded it)."""

    box: tuple[float, float, float, float]  # x, y, w, h (pixels, top-left + size)
    class_id: str
    score: float
    id: str


def detection(header: Header | None, box: Sequence[float], class_id: str, score: float,
              det_id: str) -> Detection2D:
    """One ``Detection2D`` (conventions in the module docstring).

    Parameters
    ----------
    header : std_msgs.msg.Header or None
        Copied (the colour image's header; not restamped).
    box : (x, y, w, h)
        Top-left corner and size, full-resolution pixels (``w, h >= 0``).
    class_id, score, det_id
        ``results[0].hypothesis.class_id``, ``.score`` and ``id``.
    """
    x, y, w, h = (float(v) for v in box)
    if not (w >= 0.0 and h >= 0.0):
        raise DetectionError(f'box size must be >= 0, got {w} x {h}')
    bbox = BoundingBox2D(size_x=w, size_y=h)
    bbox.center.position.x = x + w / 2.0
    bbox.center.position.y = y + h / 2.0
    hyp = ObjectHypothesisWithPose(
        hypothesis=ObjectHypothesis(class_id=str(class_id), score=float(score)))
    return Detection2D(header=copy_header(header), results=[hyp], bbox=bbox, id=str(det_id))


def detection_array(header: Header | None, items: Iterable[Item]) -> Detection2DArray:
    """A ``Detection2DArray`` of ``items`` in the given order (may be empty)."""
    head = copy_header(header)
    return Detection2DArray(header=head, detections=[
        detection(head, it.box, it.class_id, it.score, it.id) for it in items])


def box_xywh(det: Detection2D) -> tuple[float, float, float, float]:
    """``(x, y, w, h)`` of a detection's box: top-left corner and size, pixels.

    Raises
    ------
    DetectionError
        The box is rotated (``theta != 0``) or has a negative size.
    """
    b = det.bbox
    if float(b.center.theta) != 0.0:
        raise DetectionError(f'detection {det.id!r}: rotated box (theta {b.center.theta})')
    w, h = float(b.size_x), float(b.size_y)
    if not (w >= 0.0 and h >= 0.0):
        raise DetectionError(f'detection {det.id!r}: negative box size {w} x {h}')
    return float(b.center.position.x) - w / 2.0, float(b.center.position.y) - h / 2.0, w, h


def int_box(box: Sequence[float]) -> Box:
    """A float ``(x, y, w, h)`` rounded to the nearest integer pixel box."""
    x, y, w, h = (float(v) for v in box)
    x0, y0 = int(round(x)), int(round(y))
    return x0, y0, int(round(x + w)) - x0, int(round(y + h)) - y0


def boxes_xywh(msg: Detection2DArray) -> np.ndarray:
    """``(N, 4) float64`` array of the ``(x, y, w, h)`` boxes, in message order."""
    return np.array([box_xywh(d) for d in msg.detections], dtype=np.float64).reshape(-1, 4)


def items_of(msg: Detection2DArray) -> list[Item]:
    """The detections as :class:`Item` (first hypothesis), in message order.

    Raises
    ------
    DetectionError
        A detection without results, or with a rotated / negative box.
    """
    out = []
    for d in msg.detections:
        if not d.results:
            raise DetectionError(f'detection {d.id!r} has no results')
        hyp = d.results[0].hypothesis
        out.append(Item(box_xywh(d), str(hyp.class_id), float(hyp.score), str(d.id)))
    return out
