"""Ground truth of the desk frames: amodal areas, visible fractions, boxes and salient masks.

:func:`~sdp_ros.data.synth_desk.render.render_rgbd_desk` z-buffers the objects; this module
turns its per-object bookkeeping into :class:`~sdp_ros.data.synth_common.SynthObject` entries,
and :func:`visible_bboxes` gives the boxes of the visible pixels of a frame.
"""
from __future__ import annotations

import numpy as np

from sdp_ros.data.synth_common import SynthCamera, SynthFrame, SynthObject
from sdp_ros.data.synth_desk.primitives import DeskObject
from sdp_ros.data.synth_desk.scene import CameraPose


def _outside_pixels(cam: SynthCamera, pose: CameraPose, obj: DeskObject,
                    rect: tuple[int, int, int, int], stride: int = 4) -> float:
    """Estimated number of the object's projected pixels outside the image (for the amodal
    area of :attr:`SynthObject.visible_fraction`), ray-cast on a ``stride`` grid over the part
    of its rectangle within one image size around the image."""
    W, H = cam.width, cam.height
    u0, u1, v0, v1 = rect
    u0, u1, v0, v1 = max(u0, -W), min(u1, 2 * W), max(v0, -H), min(v1, 2 * H)
    if u0 >= 0 and v0 >= 0 and u1 <= W and v1 <= H:
        return 0.0
    us = np.arange(u0, u1, stride)
    vs = np.arange(v0, v1, stride)
    outside = ((us[None, :] < 0) | (us[None, :] >= W)) | ((vs[:, None] < 0) | (vs[:, None] >= H))
    if not outside.any():
        return 0.0
    R = pose.R
    x = (us.astype(np.float64) - cam.cx) / cam.fx
    y = (vs.astype(np.float64) - cam.cy) / cam.fy
    Dr = (R[:, 0][None, None, :] * x[None, :, None] + R[:, 1][None, None, :] * y[:, None, None]
          + R[:, 2][None, None, :])
    t = obj.hit_t(pose.C, Dr)
    return float((np.isfinite(t) & outside).sum()) * stride * stride


def _frame_objects(objects: list[DeskObject],
                   amodal: dict[int, tuple[float, tuple[int, int, int, int] | None]],
                   inst: np.ndarray, pose: CameraPose) -> tuple[np.ndarray, list[SynthObject]]:
    """Salient mask (union of the salient objects' visible pixels) and the ground-truth list.

    ``amodal`` maps each instance id to its projected pixel count, occlusion ignored (inside
    the image plus :func:`_outside_pixels`), and the box of that projection clipped to the
    image (None if the projection misses the image); such objects are left out of the list.
    """
    salient_ids = [o.instance_id for o in objects if o.salient]
    salient = np.isin(inst, salient_ids)
    out_objects = []
    counts = np.bincount(inst.ravel(), minlength=max(o.instance_id for o in objects) + 1)
    for obj in objects:
        n_amodal, bbox = amodal[obj.instance_id]
        if bbox is None or n_amodal == 0:
            continue
        pc = (obj.center() - pose.C) @ pose.R
        out_objects.append(SynthObject(
            instance_id=obj.instance_id, category=obj.category, bbox_xywh=bbox,
            distance_m=float(pc[2]),
            visible_fraction=float(min(1.0, counts[obj.instance_id] / n_amodal)),
            salient=obj.salient))
    return salient, out_objects


def visible_bboxes(frame: SynthFrame) -> dict[int, tuple[int, int, int, int]]:
    """``instance_id -> (x, y, w, h)`` box of the *visible* pixels of each instance."""
    out = {}
    for obj in frame.objects:
        m = frame.instance_mask == obj.instance_id
        if not m.any():
            continue
        rows = np.nonzero(m.any(axis=1))[0]
        cols = np.nonzero(m.any(axis=0))[0]
        out[obj.instance_id] = (int(cols[0]), int(rows[0]), int(cols[-1] - cols[0] + 1),
                                int(rows[-1] - rows[0] + 1))
    return out
