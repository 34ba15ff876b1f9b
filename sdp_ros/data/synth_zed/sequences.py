"""The ZED pedestrian sequences (:func:`generate`): camera motion, walking people, frames.

Per frame: the camera is pushed forward at walking pace with a slow pan and a little bob, the
world and the people are rendered, the ground truth is listed, the sensor models are applied and
the people walk on (and respawn ahead once they leave the 2-21 m band or the walkway).
"""
from __future__ import annotations

from collections.abc import Iterator
import math

import cv2
import numpy as np

from sdp_ros.data.synth_common import SynthCamera, SynthFrame
from sdp_ros.data.synth_zed.ground_truth import _frame_objects
from sdp_ros.data.synth_zed.people import _new_person
from sdp_ros.data.synth_zed.render import _Renderer
from sdp_ros.data.synth_zed.sensor import (
    _COLOR_NOISE,
    _motion_blur,
    _sensor_noise,
    _stereo_depth,
    camera_for_size,
)
from sdp_ros.data.synth_zed.world import _build_corridor, _build_outdoor

SCENES = ('corridor', 'outdoor')

_CAM_SPEED_MPS = 1.2


def generate(scene: str = 'corridor', n_frames: int = 30, seed: int = 0, fps: float = 15.0,
             width: int = 1280, height: int = 720,
             start_ns: int = 1_700_000_000_000_000_000,
             ) -> tuple[SynthCamera, Iterator[SynthFrame]]:
    """Render a ZED-style RGB-D pedestrian sequence.

    Parameters
    ----------
    scene : {'corridor', 'outdoor'}
        Indoor hallway (walls, floor, ceiling, doors, posters, bins, plants, benches) or street
        (sidewalk, road, facades, trees, poles, parked cars, sky with NaN depth).
    n_frames : int
        Number of frames (>= 1).
    seed : int
        Seed of the ``numpy.random.Generator``; same seed -> bit-identical frames.
    fps : float
        Frame rate in Hz; stamps are ``start_ns + round(i * 1e9 / fps)``.
    width, height : int
        Image size; intrinsics are :data:`ZED_CAMERA` scaled (see :func:`camera_for_size`).
    start_ns : int
        Stamp of the first frame, nanoseconds.

    Returns
    -------
    camera : SynthCamera
    frames : iterator of SynthFrame
        Lazily rendered frames: ``color_bgr`` (H, W, 3) uint8, ``depth_m`` (H, W) float32
        metres (NaN = no depth, 1 mm steps), ``disparity_px`` None, ``instance_mask`` (H, W)
        uint16 and ``objects`` (one ``'person'`` per visible pedestrian at 2-20 m with its
        full-extent box clipped to the image, and one ``'clutter'`` per visible clutter item);
        ``meta`` has ``scene``, ``frame_index``, ``seed``, ``max_range_m`` (depth cut-off of
        the frame), ``yaw_rad`` and ``camera_z_m`` (camera pan and travelled distance).
    """
    if scene not in SCENES:
        raise ValueError(f'unknown scene {scene!r}; expected one of {SCENES}')
    if n_frames < 1:
        raise ValueError(f'n_frames must be >= 1, got {n_frames}')
    if not fps > 0:
        raise ValueError(f'fps must be > 0, got {fps}')
    cam = camera_for_size(width, height)
    return cam, _frames(cam, scene, int(n_frames), int(seed), float(fps), int(start_ns))


def _frames(cam: SynthCamera, scene: str, n_frames: int, seed: int, fps: float,
            start_ns: int) -> Iterator[SynthFrame]:
    rng = np.random.default_rng(seed)
    n_people = int(rng.integers(3, 7))
    first_clutter = n_people + 1
    world = (_build_corridor if scene == 'corridor' else _build_outdoor)(rng, first_clutter)
    renderer = _Renderer(cam)
    dt = 1.0 / fps
    yaw_amp = math.radians(float(rng.uniform(4.0, 8.0)))
    yaw_per = float(rng.uniform(6.0, 10.0))
    yaw_ph = float(rng.uniform(0, 2 * math.pi))
    cam_z0 = 0.0
    # initial distances: spread over 3-16 m, most within HOG range
    base = np.array([3.5, 5.0, 6.5, 8.0, 10.5, 14.0])
    dists = np.sort(rng.choice(base, n_people, replace=False) + rng.uniform(-0.6, 0.6, n_people))
    people = [_new_person(rng, i + 1, world.x_limits, cam_z0, float(d), world.cam_x)
              for i, d in enumerate(dists)]
    cam_speed = _CAM_SPEED_MPS * float(rng.uniform(0.9, 1.1))
    for i in range(n_frames):
        t = i * dt
        cam_z = cam_z0 + cam_speed * t
        yaw = yaw_amp * math.sin(2 * math.pi * t / yaw_per + yaw_ph)
        yaw_rate = yaw_amp * 2 * math.pi / yaw_per * math.cos(2 * math.pi * t / yaw_per + yaw_ph)
        bob = 0.008 * math.sin(2 * math.pi * t * 1.8)
        cam_pos = np.array([world.cam_x, world.cam_h + bob, cam_z])
        color_f, zbuf, inst, total, bboxes, pdist = renderer.render(world, people, cam_pos, yaw)
        objects = _frame_objects(people, world, first_clutter, inst, zbuf, total, bboxes, pdist)
        # --- sensor models ---
        color = np.clip(color_f, 0, 255).astype(np.uint8)
        blur = cam.fx * abs(yaw_rate) * 0.02 + 0.6 * cam.width / 1280.0
        color = _motion_blur(color, blur)
        gray = cv2.cvtColor(color, cv2.COLOR_BGR2GRAY)
        max_range = float(rng.uniform(13.0, 20.0))
        depth = _stereo_depth(rng, cam, zbuf, gray, max_range)
        color = _sensor_noise(rng, color, _COLOR_NOISE[scene])
        yield SynthFrame(
            stamp_ns=start_ns + round(i * 1e9 / fps), color_bgr=color, depth_m=depth,
            disparity_px=None, instance_mask=inst, objects=objects,
            meta={'scene': scene, 'frame_index': i, 'seed': seed, 'max_range_m': max_range,
                  'yaw_rad': yaw, 'camera_z_m': cam_z},
        )
        # --- advance pedestrians ---
        for k, p in enumerate(people):
            p.x += p.speed * dt * math.sin(p.heading)
            p.z += p.speed * dt * math.cos(p.heading)
            p.phase = (p.phase + 2 * math.pi * p.speed * dt / 1.3) % (2 * math.pi)
            rel = p.z - (cam_z + cam_speed * dt)
            xl, xh = world.x_limits
            if rel < 2.2 or rel > 21.0 or p.x < xl - 0.8 or p.x > xh + 0.8:
                people[k] = _new_person(rng, p.inst, world.x_limits, cam_z,
                                        float(rng.uniform(9.0, 16.0)), world.cam_x)
