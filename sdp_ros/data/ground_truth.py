"""The ground-truth sidecar of sdp_ros bags: ``<bag>/ground_truth.json``, written and read.

rosbag2 has no place for per-object annotations, so the generators store them next to the
bag: the bag-level fields (name, sensor style, source, camera, topic layout) and, per frame
header stamp, every object's class, box, distance and visible fraction plus free-form tags.
ros2 bag and the rosbags readers ignore the file. It is dumped with sorted keys so the same
inputs give the same bytes. The camera is the reference (colour) camera's
:class:`~sdp_ros.algorithms.camera.Intrinsics` plus the stereo baseline. Pure module (no rclpy).
"""
from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
import json
from pathlib import Path
from typing import Any

import numpy as np

from sdp_ros.algorithms.camera import Intrinsics
from sdp_ros.data.bag_messages import BagError, one_line
from sdp_ros.data.synth_common import SynthObject

__all__ = [
    'DEFAULT_BASELINE_M', 'FrameTruth', 'GT_FILENAME', 'GT_FORMAT', 'GroundTruth',
    'frame_record', 'read_ground_truth', 'rewrite_topics', 'sidecar_record',
    'write_ground_truth',
]

GT_FILENAME = 'ground_truth.json'
GT_FORMAT = 'sdp_ros.ground_truth/1'
#: Stereo baseline, metres, assumed when a sidecar (or a bag without one) does not give it.
DEFAULT_BASELINE_M = 0.12


@dataclass
class FrameTruth:
    """Ground truth of one frame from ``ground_truth.json``."""

    stamp_ns: int
    objects: list[SynthObject]
    meta: dict[str, Any]


@dataclass
class GroundTruth:
    """Contents of a bag's ``ground_truth.json``.

    The file (UTF-8, sorted keys)::

        {
          "format": "sdp_ros.ground_truth/1",
          "name": "zed_corridor", "style": "zed" | "bumblebee" | ..., "source": "...",
          "camera": {"width", "height", "fx", "fy", "cx", "cy", "frame_id", "baseline_m"},
          "topics": {"color", "color_info", "depth", "depth_info"?, "disparity"?,
                     "instance_mask"?, "salient_mask"?},
          "frames": {"<stamp_ns>": {"objects": [SynthObject.to_json(), ...],
                                    "meta": {...}}, ...}
        }

    ``frames`` is keyed by the decimal header stamp in nanoseconds, shared by every message of
    that frame.

    Attributes
    ----------
    camera : Intrinsics
        The reference (colour) camera, pixels.
    baseline_m : float
        Stereo baseline ``T`` of the sequence, metres.
    topics : dict
        Bag key -> topic (a layout of :mod:`sdp_ros.data.bag_layouts`).
    frames : dict
        Header stamp (ns) -> :class:`FrameTruth`.
    """

    name: str
    style: str
    source: str
    camera: Intrinsics
    baseline_m: float
    topics: dict[str, str]
    frames: dict[int, FrameTruth]

    @property
    def stamps(self) -> list[int]:
        """Frame stamps in ns, ascending."""
        return sorted(self.frames)


def sidecar_record(*, name: str, style: str, camera: Intrinsics, baseline_m: float,
                   topics: dict[str, str], source: str = '') -> dict[str, Any]:
    """The bag-level fields of ``ground_truth.json`` (everything but ``frames``)."""
    return {
        'format': GT_FORMAT, 'name': name, 'style': style, 'source': source,
        'camera': _camera_to_json(camera, baseline_m), 'topics': dict(topics),
    }


def frame_record(objects: Iterable[SynthObject],
                 meta: dict[str, Any] | None = None) -> dict[str, Any]:
    """One entry of ``frames``: the objects' JSON and the frame's tags (numpy made plain)."""
    return {'objects': [o.to_json() for o in objects], 'meta': _jsonable(meta or {})}


def write_ground_truth(bag_dir: str | Path, record: dict[str, Any],
                       frames: dict[int, dict[str, Any]]) -> None:
    """Write ``<bag_dir>/ground_truth.json``: ``record`` plus ``frames`` in stamp order."""
    gt = dict(record)
    gt['frames'] = {str(k): v for k, v in sorted(frames.items())}
    _dump(Path(bag_dir) / GT_FILENAME, gt)


def rewrite_topics(bag_dir: str | Path, topics: dict[str, str]) -> None:
    """Replace the ``topics`` of ``<bag_dir>/ground_truth.json`` (everything else kept)."""
    path = Path(bag_dir) / GT_FILENAME
    gt = json.loads(path.read_text(encoding='utf-8'))
    gt['topics'] = topics
    _dump(path, gt)


def _dump(path: Path, gt: dict[str, Any]) -> None:
    """The one serialisation of the sidecar: sorted keys, one-space indent, no NaN."""
    text = json.dumps(gt, sort_keys=True, indent=1, allow_nan=False)
    path.write_text(text + '\n', encoding='utf-8')


def read_ground_truth(bag_path: str | Path) -> GroundTruth:
    """Load ``<bag>/ground_truth.json`` (raises :class:`BagError` if missing or malformed)."""
    path = Path(bag_path)
    gt_path = path / GT_FILENAME
    if not gt_path.is_file():
        raise BagError(f'{path} has no {GT_FILENAME}')
    try:
        d = json.loads(gt_path.read_text(encoding='utf-8'))
        if d.get('format') != GT_FORMAT:
            raise BagError(f'{gt_path}: format {d.get("format")!r}, expected {GT_FORMAT!r}')
        frames = {
            int(k): FrameTruth(int(k), [_object_from_json(o) for o in v.get('objects', [])],
                               dict(v.get('meta', {})))
            for k, v in d['frames'].items()
        }
        return GroundTruth(name=str(d.get('name', path.name)), style=str(d['style']),
                           source=str(d.get('source', '')), camera=_camera_from_json(d['camera']),
                           baseline_m=float(d['camera'].get('baseline_m', DEFAULT_BASELINE_M)),
                           topics=dict(d['topics']), frames=frames)
    except BagError:
        raise
    except (ValueError, KeyError, TypeError) as exc:
        raise BagError(f'malformed {gt_path}: {one_line(exc)}') from None


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


def _camera_to_json(camera: Intrinsics, baseline_m: float) -> dict[str, Any]:
    return {
        'width': int(camera.width), 'height': int(camera.height), 'fx': float(camera.fx),
        'fy': float(camera.fy), 'cx': float(camera.cx), 'cy': float(camera.cy),
        'frame_id': camera.frame_id, 'baseline_m': float(baseline_m),
    }


def _camera_from_json(d: dict[str, Any]) -> Intrinsics:
    return Intrinsics(fx=float(d['fx']), fy=float(d['fy']), cx=float(d['cx']),
                      cy=float(d['cy']), width=int(d['width']), height=int(d['height']),
                      frame_id=str(d['frame_id']))


def _object_from_json(d: dict[str, Any]) -> SynthObject:
    x, y, w, h = (int(v) for v in d['bbox_xywh'])
    return SynthObject(
        instance_id=int(d['instance_id']), category=str(d['category']), bbox_xywh=(x, y, w, h),
        distance_m=float(d['distance_m']), visible_fraction=float(d['visible_fraction']),
        salient=bool(d.get('salient', False)),
    )
