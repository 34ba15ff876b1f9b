"""The desk sequences of the paper's robot experiments (:func:`generate`).

Viewpoint, illumination and occlusion sequences: a per-frame plan of camera pose, light and
occluder position, rendered lazily into
:class:`~sdp_ros.data.synth_common.SynthFrame` objects.
"""
from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from sdp_ros.data.synth_common import SynthCamera, SynthFrame
from sdp_ros.data.synth_desk.layout import make_layout, make_occluder
from sdp_ros.data.synth_desk.render import render_rgbd_desk
from sdp_ros.data.synth_desk.scene import (
    CAMERA_HEIGHT,
    ORBIT_RADIUS,
    CameraPose,
    bumblebee_camera,
    camera_pose,
)

SEQUENCES = ('viewpoint', 'illumination', 'occlusion')
_SEQ_CODE = {name: i + 1 for i, name in enumerate(SEQUENCES)}


def _sequence_plan(sequence: str, n_frames: int, seed: int
                   ) -> list[tuple[CameraPose, str, float | None]]:
    """(pose, illumination, occluder progress or None) per frame."""
    rng = np.random.default_rng([int(seed), _SEQ_CODE[sequence], 31])
    plan: list[tuple[CameraPose, str, float | None]] = []
    if sequence == 'viewpoint':
        az = np.linspace(-0.2, 0.2, n_frames) if n_frames > 1 else np.zeros(1)
        for i in range(n_frames):
            h = CAMERA_HEIGHT + float(rng.uniform(-0.04, 0.04))
            shift = (float(rng.uniform(-0.03, 0.03)), float(rng.uniform(-0.03, 0.03)))
            radius = ORBIT_RADIUS + float(rng.uniform(-0.08, 0.08))
            plan.append((camera_pose(float(az[i]), h, radius, shift), 'bright', None))
    elif sequence == 'illumination':
        n_bright = (n_frames + 1) // 2
        n_views = max(n_bright, 1)
        az = np.linspace(-0.12, 0.12, n_views) if n_views > 1 else np.zeros(1)
        for i in range(n_frames):
            illum = 'bright' if i < n_bright else 'dim'
            j = i if i < n_bright else i - n_bright
            plan.append((camera_pose(float(az[j])), illum, None))
    elif sequence == 'occlusion':
        for i in range(n_frames):
            prog = (i / (n_frames - 1)) if n_frames > 1 else 0.5
            plan.append((camera_pose(0.0), 'bright', prog))
    return plan


def generate(sequence: str = 'viewpoint', n_frames: int = 12, seed: int = 0, fps: float = 10.0,
             width: int = 1024, height: int = 768, start_ns: int = 1_700_000_000_000_000_000
             ) -> tuple[SynthCamera, Iterator[SynthFrame]]:
    """Bumblebee-2 desk sequence of the paper's robot experiments (Section 5.2, Fig. 23).

    Parameters
    ----------
    sequence : {'viewpoint', 'illumination', 'occlusion'}
        ``'viewpoint'``: the camera orbits +-11.5 deg around the desk with small height / pan /
        distance changes (robot wheels and pan-tilt unit), bright light. ``'illumination'``: the
        same layout and a small set of viewpoints, first half ``'bright'`` (curtains open:
        lamps + daylight from the left window, hard shadows), second half ``'dim'`` (lamps only,
        warmer and darker); frame ``i`` and ``i + ceil(n/2)`` share the viewpoint.
        ``'occlusion'``: static camera, a forearm + hand sweeps right to left in front of the
        objects (instance id ``n_table_objects + 1``, category ``'hand'``, not salient).
    n_frames : int
        Number of frames (>= 1).
    seed : int
        Layout and noise seed; same arguments -> bit-identical frames.
    fps : float
        Frame rate for the stamps, Hz.
    width, height : int
        Image size; intrinsics scale with it (same field of view as
        :data:`~sdp_ros.data.synth_desk.scene.BUMBLEBEE_CAMERA`).
    start_ns : int
        Stamp of frame 0, nanoseconds.

    Returns
    -------
    camera : SynthCamera
    frames : iterator of SynthFrame
        Lazily rendered. ``disparity_px`` float32 px (0 = hole, 1/16 px steps), ``depth_m`` =
        ``fx * T / disparity`` (NaN at holes), ``instance_mask`` uint16 (0 = table / wall /
        floor), ``salient_mask`` = union of the table objects, ``objects[k].bbox_xywh`` = amodal
        box clipped to the image (see
        :func:`~sdp_ros.data.synth_desk.ground_truth.visible_bboxes` for visible boxes),
        ``meta = {'sequence', 'illumination', 'frame_index'}``.
    """
    if sequence not in SEQUENCES:
        raise ValueError(f'sequence must be one of {SEQUENCES}, got {sequence!r}')
    if n_frames < 1:
        raise ValueError('n_frames must be >= 1')
    if not fps > 0:
        raise ValueError('fps must be > 0')
    cam = bumblebee_camera(width, height)
    layout = make_layout(seed)
    plan = _sequence_plan(sequence, n_frames, seed)
    occ_id = len(layout.objects) + 1

    def frames() -> Iterator[SynthFrame]:
        for i, (pose, illum, prog) in enumerate(plan):
            extra = [make_occluder(occ_id, prog)] if prog is not None else None
            r = render_rgbd_desk(layout, pose, illum, [int(seed), _SEQ_CODE[sequence], i], cam,
                                 extra)
            yield SynthFrame(
                stamp_ns=int(start_ns + round(i * 1e9 / fps)), color_bgr=r.color_bgr,
                depth_m=r.depth_m, disparity_px=r.disparity_px, instance_mask=r.instance_mask,
                salient_mask=r.salient_mask, objects=r.objects,
                meta={'sequence': sequence, 'illumination': illum, 'frame_index': i})

    return cam, frames()
