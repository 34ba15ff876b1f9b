"""Scene geometry and cameras of the desk scenes.

World frame: X right, Y forward (away from the robot), Z up, metres; the table top is the plane
``Z = 0``, the wall behind it the plane ``Y = WALL_Y``, the floor ``Z = FLOOR_Z``. Holds the
Bumblebee-2 camera, the kinds of static surface (table, wall, floor) with their texel sizes, and
the camera poses on the orbit around the desk.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from sdp_ros.data.synth_common import SynthCamera

#: Bumblebee-2 (BB2-08S2, 1024x768, 12 cm baseline, ~66 deg horizontal field of view).
BUMBLEBEE_CAMERA = SynthCamera(
    width=1024, height=768, fx=800.0, fy=800.0, cx=512.0, cy=384.0,
    frame_id='camera_left_optical_frame', baseline_m=0.12,
)


# Scene geometry (metres, world frame described in the module docstring).
TABLE_X = (-1.0, 1.0)
TABLE_Y = (0.0, 1.6)
WALL_Y = 2.45
FLOOR_Z = -0.75
CAMERA_HEIGHT = 0.45          # 1.2 m eye height above a 0.75 m desk (paper Section 5.1)
LOOK_AT = np.array([0.0, 0.62, 0.0])
ORBIT_RADIUS = 1.0            # horizontal camera distance from LOOK_AT

_KIND_NONE, _KIND_TABLE, _KIND_WALL, _KIND_FLOOR, _KIND_OBJECT = 0, 1, 2, 3, 4
_TEX_RES = {_KIND_TABLE: 0.002, _KIND_WALL: 0.005, _KIND_FLOOR: 0.01}   # metres per texel


def bumblebee_camera(width: int = 1024, height: int = 768) -> SynthCamera:
    """:data:`BUMBLEBEE_CAMERA` resampled to ``width x height`` (same field of view)."""
    if width < 16 or height < 16:
        raise ValueError('width and height must be >= 16')
    sx = width / BUMBLEBEE_CAMERA.width
    sy = height / BUMBLEBEE_CAMERA.height
    return SynthCamera(
        width=int(width), height=int(height), fx=BUMBLEBEE_CAMERA.fx * sx,
        fy=BUMBLEBEE_CAMERA.fy * sy, cx=width / 2.0, cy=height / 2.0,
        frame_id=BUMBLEBEE_CAMERA.frame_id, baseline_m=BUMBLEBEE_CAMERA.baseline_m,
    )


@dataclass(frozen=True)
class CameraPose:
    """Left-camera pose: centre ``C`` (world, m) and ``R`` whose columns are the optical axes
    x (right), y (down), z (forward) expressed in the world frame."""

    C: np.ndarray
    R: np.ndarray


def look_at(C: np.ndarray, target: np.ndarray) -> CameraPose:
    """Level (no roll) camera at ``C`` looking at ``target``."""
    f = target - C
    f = f / np.linalg.norm(f)
    r = np.cross(f, np.array([0.0, 0.0, 1.0]))
    r = r / np.linalg.norm(r)
    d = np.cross(f, r)
    return CameraPose(C=np.asarray(C, dtype=np.float64), R=np.stack([r, d, f], axis=1))


def camera_pose(azimuth_rad: float = 0.0, height_m: float = CAMERA_HEIGHT,
                radius_m: float = ORBIT_RADIUS, target_shift: tuple[float, float] = (0.0, 0.0)
                ) -> CameraPose:
    """Pose on the orbit around the desk centre (robot wheels + pan-tilt, paper Section 5.2)."""
    target = LOOK_AT + np.array([target_shift[0], target_shift[1], 0.0])
    C = target + np.array([radius_m * math.sin(azimuth_rad),
                           -radius_m * math.cos(azimuth_rad), height_m])
    return look_at(C, target)
