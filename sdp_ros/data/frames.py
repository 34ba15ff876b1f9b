"""Evaluation inputs: frames folders (real RGB-D data) and generated bags, one frame type.

Pure module (no rclpy). The evaluation commands (``sdp-evaluate``) take either ``--frames DIR``
or ``--bag PATH`` and iterate :class:`EvalFrame` objects from :func:`load_frames`.

Frames-folder formats (one file per modality per frame, the frame's name as prefix):

*object format* (e.g. mOSD, Kinect v1)
    ``<name>_rgb.png`` (8-bit colour), ``<name>_depth_mm.png`` (uint16 millimetres, 0 = no
    data), ``<name>_label_objects.png`` (uint8: 0 no data, 1 support surface, >= 2 one object
    instance each) and ``intrinsics.json`` (``fx, fy, cx, cy``, ``depth_scale_m_per_unit``).
    Objects are labels >= 2; the salient mask is their union.
*box format* (e.g. ``uois_realsense_tabletop``, ``pcl_no_people``, people recordings)
    ``<name>_rgb.png``, ``<name>_depth_mm.png`` and, instead of label images, ``boxes.json``
    (``{frame name: [[x, y, w, h], ...]}``: the target boxes in pixels, an empty list for a
    frame without targets; every frame must be listed) and optionally ``camera.json`` (``{frame
    name: {fx, fy, cx, cy, width, height}}``: each frame's own camera, checked against its
    image size). A box's distance is the median valid depth inside it (NaN if none).
    A ``boxes.json`` in another layout (mOSD's per-frame statistics) is not read.
*salient-object format* (e.g. NLPR-style RGB-D SOD)
    ``<name>_rgb.png``, ``<name>_depth.png`` (8-bit *relative* depth, smaller = nearer, not
    metric) and ``<name>_gt.png`` (255 = salient). ``depth_m`` is then a relative depth
    ``(d8 + 1) / 256`` (monotone, positive; not metres: ``metric_depth`` is False) and there
    are no intrinsics.
"""
from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
import json
from pathlib import Path
import re
from typing import Any

import cv2
import numpy as np

from sdp_ros.algorithms.camera import Intrinsics


class FramesError(ValueError):
    """A frames folder or bag that cannot be read as evaluation input."""


@dataclass
class EvalFrame:
    """One evaluation frame.

    Attributes
    ----------
    name : str
        Frame name (file prefix) or ``str(stamp_ns)`` for bag frames.
    color_bgr : ndarray (H, W, 3) uint8
    depth_m : ndarray (H, W) float32
        Metres with NaN invalid when ``metric_depth``; else relative depth (smaller = nearer).
    intrinsics : tuple (fx, fy, cx, cy) or None
        :attr:`Intrinsics.fxfycxcy <sdp_ros.algorithms.camera.Intrinsics.fxfycxcy>` of the
        camera (the algorithms take the tuple).
    instance_mask : ndarray (H, W) int32 or None
        0 = background / support, k >= 1 one object each.
    salient_mask : ndarray (H, W) bool or None
    boxes_xywh : list of (x, y, w, h)
        Ground-truth object boxes (people for ZED bags), full-resolution pixels.
    box_depths_m : list of float
        Distance of each box's object (NaN if unknown).
    metric_depth : bool
    meta : dict
    """

    name: str
    color_bgr: np.ndarray
    depth_m: np.ndarray
    intrinsics: tuple[float, float, float, float] | None
    instance_mask: np.ndarray | None
    salient_mask: np.ndarray | None
    boxes_xywh: list[tuple[int, int, int, int]] = field(default_factory=list)
    box_depths_m: list[float] = field(default_factory=list)
    metric_depth: bool = True
    meta: dict[str, Any] = field(default_factory=dict)


def _natural_key(name: str) -> list[Any]:
    return [int(t) if t.isdigit() else t for t in re.split(r'(\d+)', name)]


def _read(path: Path, flags: int) -> np.ndarray:
    img = cv2.imread(str(path), flags)
    if img is None:
        raise FramesError(f'cannot read image {path}')
    return img


def boxes_from_instances(instances: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Inclusive-bounds boxes of each instance id >= 1, as (x, y, w, h), in id order."""
    boxes = []
    for k in np.unique(instances):
        if k <= 0:
            continue
        ys, xs = np.nonzero(instances == k)
        boxes.append((int(xs.min()), int(ys.min()), int(xs.max() - xs.min() + 1),
                      int(ys.max() - ys.min() + 1)))
    return boxes


def iter_frames_folder(root: str | Path, limit: int | None = None) -> Iterator[EvalFrame]:
    """Frames of a frames folder in natural name order (see module docstring)."""
    root = Path(root)
    if not root.is_dir():
        raise FramesError(f'frames folder {root} does not exist')
    rgbs = sorted(root.glob('*_rgb.png'), key=lambda p: _natural_key(p.name))
    if not rgbs:
        raise FramesError(f'no *_rgb.png frames in {root}')
    intr = None
    scale = 0.001
    if (root / 'intrinsics.json').is_file():
        d = json.loads((root / 'intrinsics.json').read_text())
        try:
            camera = Intrinsics(float(d['fx']), float(d['fy']), float(d['cx']), float(d['cy']))
        except ValueError as exc:
            raise FramesError(f'{root / "intrinsics.json"}: {exc}') from None
        intr = camera.fxfycxcy
        scale = float(d.get('depth_scale_m_per_unit', 0.001))
    target_boxes = _read_target_boxes(root)
    cameras = _read_cameras(root)
    for i, rgb_path in enumerate(rgbs):
        if limit is not None and i >= limit:
            return
        name = rgb_path.name[:-len('_rgb.png')]
        color = _read(rgb_path, cv2.IMREAD_COLOR)
        depth_mm = root / f'{name}_depth_mm.png'
        labels = root / f'{name}_label_objects.png'
        if depth_mm.is_file():
            raw = _read(depth_mm, cv2.IMREAD_UNCHANGED).astype(np.float32)
            depth = np.where(raw > 0, raw * scale, np.nan).astype(np.float32)
            frame_intr = _frame_camera(cameras, name, depth.shape, root) or intr
            if target_boxes is not None and not labels.is_file():
                if name not in target_boxes:
                    raise FramesError(f'{root / "boxes.json"} has no entry for frame {name!r}')
                tb = target_boxes[name]
                yield EvalFrame(name, color, depth, frame_intr, None, None, tb,
                                [_box_depth(depth, b) for b in tb], True, {'format': 'boxes'})
                continue
            inst = None
            if labels.is_file():
                lab = _read(labels, cv2.IMREAD_UNCHANGED).astype(np.int32)
                inst = np.where(lab >= 2, lab - 1, 0).astype(np.int32)
            boxes = boxes_from_instances(inst) if inst is not None else []
            dists = []
            for k in range(1, (int(inst.max()) if inst is not None and inst.size else 0) + 1):
                if inst is not None and (inst == k).any():
                    vals = depth[(inst == k) & np.isfinite(depth)]
                    dists.append(float(np.median(vals)) if vals.size else float('nan'))
            yield EvalFrame(name, color, depth, frame_intr, inst,
                            None if inst is None else inst > 0, boxes, dists, True,
                            {'format': 'objects'})
        else:
            d8 = _read(root / f'{name}_depth.png', cv2.IMREAD_GRAYSCALE).astype(np.float32)
            depth = (d8 + 1.0) / 256.0
            gt_path = root / f'{name}_gt.png'
            sal = _read(gt_path, cv2.IMREAD_GRAYSCALE) > 127 if gt_path.is_file() else None
            yield EvalFrame(name, color, depth, None, None, sal, [], [], False,
                            {'format': 'salient_objects'})


def _read_json(path: Path) -> Any:
    """The JSON document at ``path``, None if there is no such file."""
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except ValueError as exc:
        raise FramesError(f'{path}: {exc}') from None


def _read_target_boxes(root: Path) -> dict[str, list[tuple[int, int, int, int]]] | None:
    """``boxes.json`` of the box format (None: no such file, or another layout)."""
    path = root / 'boxes.json'
    data = _read_json(path)
    if not isinstance(data, dict) or not all(isinstance(v, list) for v in data.values()):
        return None  # e.g. mOSD's per-frame statistics: its labels are the ground truth
    out: dict[str, list[tuple[int, int, int, int]]] = {}
    for name, boxes in data.items():
        parsed = []
        for b in boxes:
            if (not isinstance(b, list) or len(b) != 4
                    or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                               for v in b) or not (b[2] > 0 and b[3] > 0)):
                raise FramesError(f'{path}: frame {name!r}: a box must be [x, y, w, h] with '
                                  f'w, h > 0, got {b!r}')
            parsed.append(tuple(int(round(v)) for v in b))
        out[str(name)] = parsed  # type: ignore[assignment]
    return out


def _read_cameras(root: Path) -> dict[str, Any] | None:
    """``camera.json``: per frame ``fx, fy, cx, cy, width, height`` (None: no file)."""
    path = root / 'camera.json'
    data = _read_json(path)
    if data is None:
        return None
    if not isinstance(data, dict):
        raise FramesError(f'{path}: expected {{frame name: camera}}')
    return data


def _frame_camera(cameras: dict[str, Any] | None, name: str, shape: tuple[int, ...],
                  root: Path) -> tuple[float, float, float, float] | None:
    """The frame's camera from ``camera.json`` (None: no entry), checked against its size."""
    if cameras is None or name not in cameras:
        return None
    c = cameras[name]
    try:
        camera = Intrinsics(float(c['fx']), float(c['fy']), float(c['cx']), float(c['cy']))
        size = (int(c['height']), int(c['width']))
    except (KeyError, TypeError, ValueError) as exc:
        raise FramesError(f'{root / "camera.json"}: frame {name!r}: {exc}') from None
    if size != tuple(shape[:2]):
        raise FramesError(f'{root / "camera.json"}: frame {name!r} is {size[1]}x{size[0]}, '
                          f'its depth image {shape[1]}x{shape[0]}')
    return camera.fxfycxcy


def _box_depth(depth: np.ndarray, box: tuple[int, int, int, int]) -> float:
    """Median valid depth inside a box (clipped to the image), NaN if none."""
    x, y, w, h = box
    vals = depth[max(y, 0):max(y + h, 0), max(x, 0):max(x + w, 0)]
    vals = vals[np.isfinite(vals)]
    return float(np.median(vals)) if vals.size else float('nan')


def iter_bag_frames(bag_path: str | Path, limit: int | None = None) -> Iterator[EvalFrame]:
    """Frames of a generated bag with its ground truth (see :mod:`sdp_ros.data.bags`)."""
    from sdp_ros.data import bags

    for i, f in enumerate(bags.iter_frames(bag_path)):
        if limit is not None and i >= limit:
            return
        intr = f.intrinsics.fxfycxcy
        people = [o for o in f.objects if o.category == 'person']
        chosen = people or list(f.objects)
        boxes: list[tuple[int, int, int, int]] = [
            (int(o.bbox_xywh[0]), int(o.bbox_xywh[1]), int(o.bbox_xywh[2]), int(o.bbox_xywh[3]))
            for o in chosen]
        dists = [float(o.distance_m) for o in chosen]
        depth = f.depth_m if f.depth_m is not None else np.full(
            f.color_bgr.shape[:2], np.nan, np.float32)
        inst = None if f.instance_mask is None else f.instance_mask.astype(np.int32)
        sal = f.salient_mask
        if sal is None and inst is not None:
            sal = inst > 0
        yield EvalFrame(str(f.stamp_ns), f.color_bgr, depth, intr, inst, sal,
                        boxes, dists, True, {'objects': f.objects, **(f.meta or {})})


def load_frames(frames: str | Path | None = None, bag: str | Path | None = None,
                limit: int | None = None) -> Iterator[EvalFrame]:
    """Either a frames folder or a bag (exactly one)."""
    if (frames is None) == (bag is None):
        raise FramesError('give exactly one of --frames DIR or --bag PATH')
    if frames is not None:
        return iter_frames_folder(frames, limit)
    return iter_bag_frames(bag, limit)  # type: ignore[arg-type]
