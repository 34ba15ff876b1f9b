"""Per-frame 3-D lists as ``vision_msgs/msg/Detection3DArray`` and the gaze point. No rclpy.

The 3-D outputs (``~/candidates_3d``, ``~/foci_3d``, ``~/rois_3d``, ``~/gaze``) carry the
geometry of :mod:`sdp_ros.algorithms.geometry3d` in the **camera optical frame** of the colour
image (its header is copied: ``frame_id`` names the frame, the stamp is the image's), metres:

* ``bbox``: the axis-aligned box of the region's cleaned points, ``bbox.center.position`` =
  box centre, ``bbox.center.orientation`` = identity, ``bbox.size`` = extent along x, y, z
  (the z extent is the depth range of the visible surface).
* ``results``: one ``ObjectHypothesisWithPose`` with the ``class_id`` and ``score`` of the 2-D
  detection of the same ``id``; ``pose.pose.position`` = the robust centre point (per-axis
  median of the points: the point to look at or approach), orientation identity, covariance
  left at zero (not estimated).
* ``id``: the 2-D detection's ``id``. A region without valid depth (fewer than
  ``Geometry3dConfig.min_points`` points) has no 3-D detection: the 3-D array holds the 2-D
  array's detections that have depth, in the same order.

The node-side builders (:func:`candidate_detections_3d`, :func:`focus_detections_3d`,
:func:`roi_detections_3d`) turn each node's regions into such an array.
"""
from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from geometry_msgs.msg import PointStamped
import numpy as np
from std_msgs.msg import Header
from vision_msgs.msg import (
    BoundingBox3D,
    Detection3D,
    Detection3DArray,
    ObjectHypothesis,
    ObjectHypothesisWithPose,
)

from sdp_ros.algorithms.camera import Intrinsics
from sdp_ros.algorithms.geometry3d import Geometry3dConfig, RegionGeometry, region_geometry
from sdp_ros.messages.image_io import copy_header

__all__ = ['ROI_GEOMETRY', 'Region', 'candidate_crop', 'candidate_detections_3d', 'detection_3d',
           'detection_array_3d', 'focus_detections_3d', 'gaze_point', 'region_detections_3d',
           'roi_detections_3d']

#: SDP ROIs are rectangles that hold a foreground surface and what lies around and behind it:
#: no MAD outlier removal and no percentile trim, so the depth range spans every surface in the
#: rectangle (a trimmed range missed a small far person behind a near one on the ZED bags).
ROI_GEOMETRY = Geometry3dConfig(mad_k=0.0, trim_percent=0.0)


@dataclass(frozen=True)
class Region:
    """One 2-D detection's region: mask crop at ``origin`` plus the detection's labels."""

    mask: np.ndarray  # (h, w) bool crop
    origin: tuple[int, int]  # (x, y) of mask[0, 0] in the image
    class_id: str
    score: float
    id: str


def detection_3d(header: Header | None, geom: RegionGeometry, class_id: str, score: float,
                 det_id: str) -> Detection3D:
    """One ``Detection3D`` (conventions in the module docstring)."""
    box = BoundingBox3D()
    p = box.center.position
    p.x, p.y, p.z = (float(v) for v in geom.center)
    s = box.size
    s.x, s.y, s.z = (float(v) for v in geom.size)
    hyp = ObjectHypothesisWithPose(
        hypothesis=ObjectHypothesis(class_id=str(class_id), score=float(score)))
    q = hyp.pose.pose.position
    q.x, q.y, q.z = (float(v) for v in geom.centroid)
    return Detection3D(header=copy_header(header), results=[hyp], bbox=box, id=str(det_id))


def detection_array_3d(header: Header | None,
                       items: Iterable[tuple[RegionGeometry | None, str, float, str]]
                       ) -> Detection3DArray:
    """A ``Detection3DArray`` of ``(geometry, class_id, score, id)`` items, in order.

    Items whose geometry is None (no valid depth) are left out.
    """
    head = copy_header(header)
    return Detection3DArray(header=head, detections=[
        detection_3d(head, g, c, s, i) for g, c, s, i in items if g is not None])


def region_detections_3d(header: Header | None, regions: Sequence[Region], depth_m: np.ndarray,
                         intrinsics: Intrinsics, config: Geometry3dConfig | None = None
                         ) -> tuple[Detection3DArray, list[RegionGeometry | None]]:
    """The 3-D array of ``regions`` and each region's geometry (None: no valid depth)."""
    geoms = [region_geometry(r.mask, depth_m, intrinsics, config, r.origin) for r in regions]
    msg = detection_array_3d(header, [(g, r.class_id, r.score, r.id)
                                      for g, r in zip(geoms, regions, strict=True)])
    return msg, geoms


def candidate_crop(cand: Any) -> tuple[np.ndarray, tuple[int, int]]:
    """A candidate's mask cut to its box, and the box's top-left ``(x, y)``.

    With a working-resolution mask (``work_mask`` and ``work_maps``: full-resolution pixels
    per working row / column) only the box is up-sampled, which equals cutting the full
    up-sampled ``mask`` without building it (20 full masks cost more than the geometry).
    """
    x, y, w, h = (int(v) for v in cand.bbox_xywh)
    work, maps = getattr(cand, 'work_mask', None), getattr(cand, 'work_maps', None)
    if work is None or maps is None:
        return np.asarray(cand.mask[y:y + h, x:x + w], dtype=bool), (x, y)
    rows, cols = maps
    ri = np.repeat(np.arange(len(rows)), rows)[y:y + h]
    ci = np.repeat(np.arange(len(cols)), cols)[x:x + w]
    return np.asarray(work, dtype=bool)[np.ix_(ri, ci)], (x, y)


def candidate_detections_3d(header: Header | None, cands: Sequence, depth_m: np.ndarray,
                            intrinsics: Intrinsics) -> Detection3DArray:
    """``~/candidates_3d`` of discovery candidates (``mask``, ``bbox_xywh``, ``source``,
    ``score``, ``rank``): id = ``str(rank)``, class = source, as ``~/candidates``."""
    regions = []
    for c in cands:
        mask, origin = candidate_crop(c)
        regions.append(Region(mask, origin, str(c.source), float(c.score), str(c.rank)))
    return region_detections_3d(header, regions, depth_m, intrinsics)[0]


def focus_detections_3d(header: Header | None, labels: np.ndarray, foci: Sequence,
                        ids: Sequence[int], class_id: str, depth_m: np.ndarray,
                        intrinsics: Intrinsics
                        ) -> tuple[Detection3DArray, RegionGeometry | None]:
    """``~/foci_3d`` of saliency foci (``label``, ``bbox_xywh``, ``score``) in attention order
    with their message ids, and the first focus's geometry (the gaze target; None without
    foci or without valid depth)."""
    lab = np.asarray(labels)
    regions = []
    for f, i in zip(foci, ids, strict=True):
        x, y, w, h = (int(v) for v in f.bbox_xywh)
        regions.append(Region(lab[y:y + h, x:x + w] == f.label, (x, y), class_id,
                              float(f.score), str(int(i))))
    msg, geoms = region_detections_3d(header, regions, depth_m, intrinsics)
    return msg, (geoms[0] if geoms else None)


def roi_detections_3d(header: Header | None, rois: Sequence[Sequence[int]], class_id: str,
                      score: float, depth_m: np.ndarray, intrinsics: Intrinsics
                      ) -> Detection3DArray:
    """``~/rois_3d`` of SDP rectangles ``(x, y, w, h)``: id = ``str(k)`` as ``~/rois``; every
    valid pixel of the rectangle away from depth edges counts (:data:`ROI_GEOMETRY`)."""
    regions = [Region(np.ones((int(h), int(w)), bool), (int(x), int(y)), class_id, score,
                      str(k)) for k, (x, y, w, h) in enumerate(rois)]
    return region_detections_3d(header, regions, depth_m, intrinsics, ROI_GEOMETRY)[0]


def gaze_point(header: Header | None, geom: RegionGeometry) -> PointStamped:
    """``~/gaze``: the robust centre point of ``geom`` with the image's header."""
    msg = PointStamped(header=copy_header(header))
    msg.point.x, msg.point.y, msg.point.z = (float(v) for v in geom.centroid)
    return msg
