"""Deterministic Bumblebee-style stereo RGB-D desk scenes, plus the real Motorcycle stereo pair.

Pure module (no rclpy). Two sources of :class:`~sdp_ros.data.synth_common.SynthFrame` sequences:

* :func:`generate` ray-casts an indoor desk scene modelled on the robot experiments of the
  background-distribution saliency paper (Section 5, Figs. 21-23: a Bumblebee-2 stereo camera at
  the height of a child, 1.2 m, looking at objects on a desk; three experiments: different
  viewpoints, two illumination conditions (curtains closed / open) and partial occlusions).
  A z-buffer gives exact instance masks and metric depth; the disparity image ``d = fx * T / Z``
  (pixels) gets the holes a real correlation stereo matcher has (right-camera occlusion shadows
  left of depth discontinuities, pixels that leave the right image, textureless regions, random
  speckle) and small spatially correlated noise, quantised to 1/16 px like SGBM / Triclops.
* :func:`motorcycle` runs OpenCV StereoSGBM on scikit-image's copy of the Middlebury 2014
  Motorcycle pair, so the nodes can also be fed real stereo.

Conventions (``docs/DESIGN.md``): colour ``(H, W, 3) uint8`` BGR; depth ``(H, W) float32`` metres
along the optical axis, NaN invalid; disparity ``(H, W) float32`` pixels, ``0.0`` = hole (the
``stereo_msgs/DisparityImage`` reading ``d <= min_disparity`` = invalid); instance mask
``(H, W) uint16`` with 0 = background (table, wall, floor). Every random draw comes from
``numpy.random.default_rng`` seeded by ``(seed, ...)`` so the same arguments give bit-identical
frames.

World frame of the desk scene: X right, Y forward (away from the robot), Z up, metres; the table
top is the plane ``Z = 0``, the wall behind it the plane ``Y = WALL_Y``.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
import functools
import math

import cv2
import numpy as np

from sdp_ros.data.synth_common import SynthCamera, SynthFrame, SynthObject

__all__ = [
    'BUMBLEBEE_CAMERA',
    'CameraPose',
    'DeskLayout',
    'DeskRender',
    'DeskRenderConfig',
    'MOTORCYCLE_BASELINE_M',
    'MOTORCYCLE_DOFFS_PX',
    'MOTORCYCLE_FX_PX',
    'SEQUENCES',
    'bumblebee_camera',
    'camera_pose',
    'generate',
    'make_layout',
    'make_occluder',
    'motorcycle',
    'motorcycle_camera',
    'motorcycle_ground_truth_disparity',
    'render_rgbd_desk',
    'visible_bboxes',
]

#: Bumblebee-2 (BB2-08S2, 1024x768, 12 cm baseline, ~66 deg horizontal field of view).
BUMBLEBEE_CAMERA = SynthCamera(
    width=1024, height=768, fx=800.0, fy=800.0, cx=512.0, cy=384.0,
    frame_id='camera_left_optical_frame', baseline_m=0.12,
)

SEQUENCES = ('viewpoint', 'illumination', 'occlusion')
_SEQ_CODE = {name: i + 1 for i, name in enumerate(SEQUENCES)}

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
_EPS = 1e-6


# ----------------------------------------------------------------------------------------------
# configuration and cameras
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class DeskRenderConfig:
    """Sensor-model parameters of :func:`render_rgbd_desk`.

    Attributes
    ----------
    colour_noise_sigma : float
        Std of the per-pixel luminance noise added to the 8-bit image (grey levels). Kept mild
        because i.i.d. noise is what makes bags big (zstd cannot compress it).
    disparity_noise_px : float
        Std of the spatially correlated disparity noise, pixels (SGBM-like 0.1-0.3 px).
    disparity_noise_scale_px : int
        Correlation length of that noise, pixels (the matcher's aggregation window).
    disparity_quantum_px : float
        Disparity quantisation step (SGBM and Triclops report 1/16 px).
    occlusion_tolerance_px : float
        A left pixel is occluded in the right view if a surface lands on its right-image column
        with a disparity larger by more than this.
    texture_window : int
        Side of the box window in which horizontal texture energy is measured, pixels (odd),
        at 1024 px image width (scaled with the width).
    texture_threshold : float
        Mean absolute horizontal Sobel response (grey levels) below which matching fails, at
        1024 px width (divided by ``sqrt(width / 1024)`` for smaller images so that the hole
        share stays roughly resolution independent).
    speckle_fraction : float
        Approximate share of pixels dropped by random blob-shaped speckle.
    """

    colour_noise_sigma: float = 0.0
    disparity_noise_px: float = 0.15
    disparity_noise_scale_px: int = 6
    disparity_quantum_px: float = 1.0 / 16.0
    occlusion_tolerance_px: float = 1.0
    texture_window: int = 11
    texture_threshold: float = 1.5
    speckle_fraction: float = 0.015

    def __post_init__(self) -> None:
        if self.colour_noise_sigma < 0:
            raise ValueError('colour_noise_sigma must be >= 0')
        if self.disparity_noise_px < 0:
            raise ValueError('disparity_noise_px must be >= 0')
        if self.disparity_noise_scale_px < 1:
            raise ValueError('disparity_noise_scale_px must be >= 1')
        if not self.disparity_quantum_px > 0:
            raise ValueError('disparity_quantum_px must be > 0')
        if self.occlusion_tolerance_px < 0:
            raise ValueError('occlusion_tolerance_px must be >= 0')
        if self.texture_window < 3 or self.texture_window % 2 == 0:
            raise ValueError('texture_window must be an odd integer >= 3')
        if self.texture_threshold < 0:
            raise ValueError('texture_threshold must be >= 0')
        if not 0.0 <= self.speckle_fraction < 0.5:
            raise ValueError('speckle_fraction must be in [0, 0.5)')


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


# ----------------------------------------------------------------------------------------------
# geometry: primitives and ray casting
# ----------------------------------------------------------------------------------------------
# pattern(local_xyz_normalised (..., 3), face (...)) -> linear albedo (..., 3)
PatternFn = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass
class Box:
    """Oriented box: centre (world), rotation (columns = local axes), half extents, albedo."""

    center: np.ndarray
    R: np.ndarray
    half: np.ndarray
    pattern: PatternFn
    specular: float = 0.0

    def corners(self) -> np.ndarray:
        s = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
        return self.center + (s * self.half) @ self.R.T

    def hit_t(self, orig: np.ndarray, D: np.ndarray) -> np.ndarray:
        """Nearest hit ``t`` of rays ``orig + t D`` (inf = miss); slab method in box frame."""
        Ol = (orig - self.center) @ self.R
        Dl = D @ self.R
        Dl = np.where(np.abs(Dl) < 1e-12, 1e-12, Dl)
        inv = 1.0 / Dl
        t1 = (-self.half - Ol) * inv
        t2 = (self.half - Ol) * inv
        tnear = np.minimum(t1, t2).max(axis=-1)
        tfar = np.maximum(t1, t2).min(axis=-1)
        return np.where((tnear <= tfar) & (tnear > _EPS), tnear, np.inf)

    def shade(self, orig: np.ndarray, D: np.ndarray, t: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
        """World normals and linear albedo at the hits ``orig + t D`` (``D`` is (N, 3))."""
        pl = ((orig - self.center) @ self.R + t[:, None] * (D @ self.R)) / self.half
        axis = np.argmax(np.abs(pl), axis=1)
        sign = np.where(pl[np.arange(len(t)), axis] > 0, 1.0, -1.0)
        normal = self.R[:, axis].T * sign[:, None]
        face = axis * 2 + (sign > 0)
        return normal, self.pattern(pl, face)


@dataclass
class Cylinder:
    """Upright cylinder (axis = world Z) with a top cap; ``cap_pattern`` paints the cap."""

    cx: float
    cy: float
    z0: float
    z1: float
    radius: float
    pattern: PatternFn
    cap_pattern: PatternFn
    specular: float = 0.0

    def corners(self) -> np.ndarray:
        r = self.radius
        return np.array([[self.cx + i * r, self.cy + j * r, z]
                         for i in (-1, 1) for j in (-1, 1) for z in (self.z0, self.z1)])

    def hit_t(self, orig: np.ndarray, D: np.ndarray) -> np.ndarray:
        """Nearest hit ``t`` (inf = miss): outer side surface or top cap."""
        ox = orig[..., 0] - self.cx
        oy = orig[..., 1] - self.cy
        oz = orig[..., 2]
        dx, dy, dz = D[..., 0], D[..., 1], D[..., 2]
        a = np.maximum(dx * dx + dy * dy, 1e-12)
        b = 2.0 * (ox * dx + oy * dy)
        c = ox * ox + oy * oy - self.radius ** 2
        disc = b * b - 4.0 * a * c
        ts = (-b - np.sqrt(np.maximum(disc, 0.0))) / (2.0 * a)
        zs = oz + ts * dz
        side = (disc >= 0) & (ts > _EPS) & (zs >= self.z0) & (zs <= self.z1)
        with np.errstate(divide='ignore', invalid='ignore'):
            tc = (self.z1 - oz) / dz
            px = ox + tc * dx
            py = oy + tc * dy
            cap = (tc > _EPS) & (px * px + py * py <= self.radius ** 2) & np.isfinite(tc)
        return np.minimum(np.where(side, ts, np.inf), np.where(cap, tc, np.inf))

    def shade(self, orig: np.ndarray, D: np.ndarray, t: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
        """Normals and albedo at hits; pattern coordinates (angle / pi, height in [-1, 1],
        radius fraction)."""
        h = orig + t[:, None] * D
        hx, hy, hz = h[:, 0] - self.cx, h[:, 1] - self.cy, h[:, 2]
        rad = np.sqrt(hx * hx + hy * hy) / self.radius
        use_cap = (self.z1 - hz < 1e-7) & (rad < 1.0 - 1e-7)
        normal = np.stack([np.where(use_cap, 0.0, hx / self.radius),
                           np.where(use_cap, 0.0, hy / self.radius),
                           np.where(use_cap, 1.0, 0.0)], axis=-1)
        ang = np.arctan2(hy, hx) / math.pi
        hgt = 2.0 * (hz - self.z0) / (self.z1 - self.z0) - 1.0
        pl = np.stack([ang, hgt, rad], axis=-1)
        face = np.where(use_cap, 0, 1)
        albedo = np.where(use_cap[:, None], self.cap_pattern(pl, face), self.pattern(pl, face))
        return normal, albedo


Primitive = Box | Cylinder


@dataclass
class DeskObject:
    """One object instance made of primitives."""

    instance_id: int
    category: str
    salient: bool
    primitives: list[Primitive]

    def corners(self) -> np.ndarray:
        return np.concatenate([p.corners() for p in self.primitives], axis=0)

    def center(self) -> np.ndarray:
        c = self.corners()
        return 0.5 * (c.min(axis=0) + c.max(axis=0))

    def hit_t(self, orig: np.ndarray, D: np.ndarray) -> np.ndarray:
        """Nearest hit over the primitives (inf = miss)."""
        t = self.primitives[0].hit_t(orig, D)
        for p in self.primitives[1:]:
            t = np.minimum(t, p.hit_t(orig, D))
        return t

    def intersect(self, orig: np.ndarray, D: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Camera rays ``orig (3,) + t D (H, W, 3)``: t (inf = miss), normal, linear albedo and
        specular coefficient (zeros where missed)."""
        ts = np.stack([p.hit_t(orig, D) for p in self.primitives], axis=0)
        which = np.argmin(ts, axis=0)
        t = np.min(ts, axis=0)
        normal = np.zeros(t.shape + (3,))
        albedo = np.zeros(t.shape + (3,))
        spec = np.zeros(t.shape)
        hit = np.isfinite(t)
        for k, p in enumerate(self.primitives):
            m = hit & (which == k)
            if m.any():
                normal[m], albedo[m] = p.shade(orig, D[m], t[m])
                spec[m] = p.specular
        return t, normal, albedo, spec


@dataclass
class DeskLayout:
    """A seeded desk: table objects (salient), textures of the static surfaces."""

    objects: list[DeskObject]
    atlas: np.ndarray                         # (Ha, Wa, 3) float32 linear albedo, all surfaces
    atlas_rows: dict[int, tuple[int, int, int, float, float]] = field(default_factory=dict)
    # kind -> (row0, height, width, origin_u_m, origin_v_m)


# ----------------------------------------------------------------------------------------------
# colours and albedo patterns (sRGB-ish 0..1 inputs, linear albedo outputs)
# ----------------------------------------------------------------------------------------------
def _lin(rgb: tuple[float, float, float] | np.ndarray) -> np.ndarray:
    return np.clip(np.asarray(rgb, dtype=np.float64), 0.0, 1.0) ** 2.2


def _solid(rgb: np.ndarray) -> PatternFn:
    def pat(pl: np.ndarray, face: np.ndarray) -> np.ndarray:
        return np.broadcast_to(rgb, pl.shape).copy()
    return pat


def _book_pattern(cover: np.ndarray, band: np.ndarray, pages: np.ndarray) -> PatternFn:
    """Book lying flat (local x = length, y = width, z = thickness). Top: cover with a title band
    and a title block; sides: page edges (fine stripes) except the spine (face -x)."""
    def pat(pl: np.ndarray, face: np.ndarray) -> np.ndarray:
        x, y, z = pl[..., 0], pl[..., 1], pl[..., 2]
        out = np.broadcast_to(cover, pl.shape).copy()
        top = face == 5
        band_m = top & (np.abs(x - 0.35) < 0.12)
        out[band_m] = band
        title = top & (np.abs(x + 0.35) < 0.18) & (np.abs(y) < 0.55)
        out[title] = 0.5 * band + 0.5 * cover
        edge = (face == 1) | (face == 2) | (face == 3)
        stripes = (np.floor((z + 1.0) * 6.0) % 2) == 0
        out[edge] = pages
        out[edge & stripes & (np.abs(z) < 0.8)] = pages * 0.82
        return out
    return pat


def _box_pattern(body: np.ndarray, tape: np.ndarray, label: np.ndarray) -> PatternFn:
    """Carton: tape strip across the top (face +z), a printed label on the side faces."""
    def pat(pl: np.ndarray, face: np.ndarray) -> np.ndarray:
        x, y, z = pl[..., 0], pl[..., 1], pl[..., 2]
        out = np.broadcast_to(body, pl.shape).copy()
        out[(face == 5) & (np.abs(y) < 0.18)] = tape
        side = (face == 0) | (face == 1) | (face == 2) | (face == 3)
        u = np.where(face < 2, y, x)
        lab = side & (np.abs(u) < 0.45) & (np.abs(z - 0.15) < 0.35)
        out[lab] = label
        bars = lab & (np.floor((u + 1.0) * 14.0) % 3 == 0) & (np.abs(z - 0.1) < 0.12)
        out[bars] = body * 0.55
        return out
    return pat


def _cup_pattern(body: np.ndarray, logo: np.ndarray) -> tuple[PatternFn, PatternFn]:
    def side(pl: np.ndarray, face: np.ndarray) -> np.ndarray:
        out = np.broadcast_to(body, pl.shape).copy()
        out[(np.abs(pl[..., 1] - 0.1) < 0.25) & (np.abs(pl[..., 0] + 0.5) < 0.22)] = logo
        return out

    def cap(pl: np.ndarray, face: np.ndarray) -> np.ndarray:
        out = np.broadcast_to(body, pl.shape).copy()
        out[pl[..., 2] < 0.86] = _lin((0.23, 0.14, 0.09))      # coffee / dark interior
        return out
    return side, cap


def _bottle_pattern(glass: np.ndarray, label: np.ndarray, stripe: np.ndarray) -> PatternFn:
    def pat(pl: np.ndarray, face: np.ndarray) -> np.ndarray:
        out = np.broadcast_to(glass, pl.shape).copy()
        h = pl[..., 1]
        lab = np.abs(h + 0.05) < 0.38
        out[lab] = label
        out[lab & (np.abs(h + 0.05) < 0.1)] = stripe
        out[lab & (np.abs(pl[..., 0] - 0.5) < 0.08)] = stripe * 0.7
        return out
    return pat


def _laptop_base_pattern(body: np.ndarray) -> PatternFn:
    """Laptop base (local x = width, y = depth): keyboard grid and touchpad on the top face."""
    keys_col = body * 0.28

    def pat(pl: np.ndarray, face: np.ndarray) -> np.ndarray:
        x, y = pl[..., 0], pl[..., 1]
        out = np.broadcast_to(body, pl.shape).copy()
        top = face == 5
        kb = top & (np.abs(x) < 0.86) & (y > -0.05) & (y < 0.82)
        kx = (x + 0.86) * 14.0
        ky = (y + 0.05) * 6.9
        key = kb & ((kx - np.floor(kx)) < 0.78) & ((ky - np.floor(ky)) < 0.74)
        out[key] = keys_col
        pad = top & (np.abs(x) < 0.25) & (y < -0.2) & (y > -0.8)
        out[pad] = body * 0.85
        return out
    return pat


def _laptop_screen_pattern(body: np.ndarray, display: np.ndarray) -> PatternFn:
    """Screen lid (local x = width, z = height, y = thickness); display on the face towards -y."""
    def pat(pl: np.ndarray, face: np.ndarray) -> np.ndarray:
        x, z = pl[..., 0], pl[..., 2]
        out = np.broadcast_to(body, pl.shape).copy()
        disp = (face == 2) & (np.abs(x) < 0.92) & (np.abs(z + 0.02) < 0.86)
        out[disp] = display
        win = disp & (np.abs(x + 0.3) < 0.45) & (np.abs(z - 0.15) < 0.45)
        out[win] = display * 2.6
        lines = win & (np.floor((z + 1.0) * 22.0) % 2 == 0) & (np.abs(x + 0.35) < 0.32)
        out[lines] = display * 1.4
        return out
    return pat


def _rot_z(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _jitter(rng: np.random.Generator, rgb: tuple[float, float, float], amount: float = 0.03
            ) -> np.ndarray:
    return _lin(np.asarray(rgb) + rng.uniform(-amount, amount, 3))


# ----------------------------------------------------------------------------------------------
# layout
# ----------------------------------------------------------------------------------------------
def _value_noise(rng: np.random.Generator, shape: tuple[int, int], cell: float) -> np.ndarray:
    """Smooth noise (zero mean, ~unit std) of ``shape`` with feature size ``cell`` texels."""
    h = max(2, int(math.ceil(shape[0] / cell)) + 2)
    w = max(2, int(math.ceil(shape[1] / cell)) + 2)
    small = rng.standard_normal((h, w)).astype(np.float32)
    big = cv2.resize(small, (int(w * cell), int(h * cell)), interpolation=cv2.INTER_CUBIC)
    return big[:shape[0], :shape[1]].astype(np.float64)


def _wood_texture(rng: np.random.Generator) -> np.ndarray:
    """Table top albedo, texel = 2 mm, planks along +Y (so the grain gives horizontal image
    texture for stereo)."""
    w = int(round((TABLE_X[1] - TABLE_X[0]) / _TEX_RES[_KIND_TABLE]))
    h = int(round((TABLE_Y[1] - TABLE_Y[0]) / _TEX_RES[_KIND_TABLE]))
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    plank_w = 90.0                                   # 18 cm planks
    plank = np.floor(xx / plank_w)
    tone = rng.uniform(-0.06, 0.06, int(plank.max()) + 2)[plank.astype(int)]
    warp = 6.0 * _value_noise(rng, (h, w), 60.0)
    grain = np.sin(2.0 * math.pi * (xx + warp + 0.03 * yy) / 7.0)
    grain2 = np.sin(2.0 * math.pi * (xx + 1.7 * warp) / 23.0)
    base = np.array([0.56, 0.40, 0.27]) + rng.uniform(-0.03, 0.03, 3)
    lum = 1.0 + tone + 0.03 * grain + 0.025 * grain2 + 0.015 * _value_noise(rng, (h, w), 25.0)
    gap = (xx - plank * plank_w) < 1.0
    lum[gap] *= 0.6
    tex = base[None, None, :] * lum[..., None]
    return _lin(tex).astype(np.float32)


def _wall_texture(rng: np.random.Generator) -> np.ndarray:
    """Painted wall (texel = 5 mm, u = X from -4 m, v = Z from the floor), with a poster and a
    cork board as non-salient background clutter."""
    res = _TEX_RES[_KIND_WALL]
    w, h = int(8.0 / res), int((2.5 - FLOOR_Z) / res)
    paint = np.array([0.80, 0.78, 0.72]) + rng.uniform(-0.03, 0.03, 3)
    lum = 1.0 + 0.012 * _value_noise(rng, (h, w), 80.0) + 0.007 * _value_noise(rng, (h, w), 3.0)
    tex = paint[None, None, :] * lum[..., None]

    def rect(x0: float, z0: float, x1: float, z1: float) -> tuple[slice, slice]:
        return (slice(int((z0 - FLOOR_Z) / res), int((z1 - FLOOR_Z) / res)),
                slice(int((x0 + 4.0) / res), int((x1 + 4.0) / res)))

    # skirting board
    tex[rect(-4.0, FLOOR_Z, 4.0, FLOOR_Z + 0.1)] = (0.45, 0.42, 0.38)
    # floor-length curtain of the lab window (paper Fig. 21B: window 1 with curtains), folds
    cx0 = rng.uniform(-2.3, -1.9)
    cs = rect(cx0, FLOOR_Z + 0.02, cx0 + 1.0, 2.5)
    xs = np.arange(cs[1].stop - cs[1].start, dtype=np.float64) * res
    fold = (1.0 + 0.10 * np.sin(2.0 * math.pi * xs / 0.11)
            + 0.04 * np.sin(2.0 * math.pi * xs / 0.047))
    tex[cs] = np.array([0.66, 0.62, 0.52])[None, None, :] * fold[None, :, None]
    # radiator panel (vertical fins) on the right, below the desk-top height
    rx0 = rng.uniform(0.9, 1.3)
    rs = rect(rx0, -0.62, rx0 + 1.2, -0.02)
    xs = np.arange(rs[1].stop - rs[1].start, dtype=np.float64) * res
    fins = 0.86 + 0.08 * (np.floor(xs / 0.025) % 2)
    tex[rs] = np.array([0.86, 0.86, 0.84])[None, None, :] * fins[None, :, None]
    # poster: muted blocks
    px = rng.uniform(-1.1, -0.3)
    pz = rng.uniform(0.1, 0.3)
    tex[rect(px, pz, px + 0.55, pz + 0.75)] = (0.36, 0.42, 0.50)
    tex[rect(px + 0.05, pz + 0.42, px + 0.50, pz + 0.70)] = (0.70, 0.66, 0.55)
    tex[rect(px + 0.05, pz + 0.05, px + 0.26, pz + 0.36)] = (0.55, 0.30, 0.25)
    tex[rect(px + 0.29, pz + 0.05, px + 0.50, pz + 0.36)] = (0.30, 0.48, 0.38)
    # cork board with pinned notes
    bx = rng.uniform(0.35, 1.0)
    bz = rng.uniform(0.0, 0.25)
    tex[rect(bx, bz, bx + 0.8, bz + 0.55)] = (0.62, 0.47, 0.32)
    sl = rect(bx, bz, bx + 0.8, bz + 0.55)
    cork = 1.0 + 0.08 * _value_noise(rng, (sl[0].stop - sl[0].start,
                                           sl[1].stop - sl[1].start), 3.0)
    tex[sl] *= cork[..., None]
    for _ in range(5):
        nx = bx + rng.uniform(0.03, 0.62)
        nz = bz + rng.uniform(0.03, 0.38)
        col = [(0.92, 0.88, 0.55), (0.85, 0.85, 0.82), (0.70, 0.82, 0.88)][int(rng.integers(3))]
        tex[rect(nx, nz, nx + 0.14, nz + 0.13)] = col
    return _lin(np.clip(tex, 0, 1)).astype(np.float32)


def _floor_texture(rng: np.random.Generator) -> np.ndarray:
    res = _TEX_RES[_KIND_FLOOR]
    w, h = int(8.0 / res), int(6.0 / res)
    lum = 1.0 + 0.05 * _value_noise(rng, (h, w), 4.0)
    tex = np.array([0.42, 0.42, 0.44])[None, None, :] * lum[..., None]
    return _lin(tex).astype(np.float32)


def _build_atlas(parts: dict[int, np.ndarray], origins: dict[int, tuple[float, float]]
                 ) -> tuple[np.ndarray, dict[int, tuple[int, int, int, float, float]]]:
    pad = 4
    width = max(p.shape[1] for p in parts.values())
    rows = {}
    blocks = []
    r0 = 0
    for kind, tex in parts.items():
        padded = cv2.copyMakeBorder(tex, pad, pad, 0, width - tex.shape[1],
                                    cv2.BORDER_REPLICATE)
        rows[kind] = (r0 + pad, tex.shape[0], tex.shape[1], origins[kind][0], origins[kind][1])
        blocks.append(padded)
        r0 += padded.shape[0]
    return np.concatenate(blocks, axis=0), rows


def _place(rng: np.random.Generator, radii: list[float], zones: list[tuple[float, float, float,
           float]]) -> list[tuple[float, float]]:
    """Rejection-sample non-overlapping footprint circles (x, y) in the given zones."""
    for _attempt in range(200):
        pts: list[tuple[float, float]] = []
        ok = True
        for r, (x0, x1, y0, y1) in zip(radii, zones, strict=True):
            for _ in range(200):
                p = (float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1)))
                if all(math.hypot(p[0] - q[0], p[1] - q[1]) > r + rq + 0.03
                       for q, rq in zip(pts, radii, strict=False)):
                    pts.append(p)
                    break
            else:
                ok = False
                break
        if ok:
            return pts
    raise RuntimeError('could not place the desk objects')  # pragma: no cover


def make_layout(seed: int = 0) -> DeskLayout:
    """Seeded desk layout: a notebook (laptop), two books, a cup, a carton and a bottle.

    Colours are distinct but muted (sRGB albedo <= ~0.85, saturation moderate); sizes jitter
    by ~10 %; positions are sampled without overlap on the front 1 m of the table, i.e. at
    0.7-1.4 m from the camera along its optical axis.
    """
    rng = np.random.default_rng([int(seed), 7919])
    specs = [  # category, footprint radius, zone (x0, x1, y0, y1)
        ('notebook', 0.20, (-0.50, -0.25, 0.70, 0.95)),
        ('book', 0.15, (0.15, 0.50, 0.75, 0.95)),
        ('cup', 0.06, (-0.15, 0.15, 0.45, 0.65)),
        ('box', 0.13, (-0.10, 0.30, 0.85, 0.98)),
        ('bottle', 0.05, (0.30, 0.55, 0.45, 0.65)),
        ('book', 0.13, (-0.45, -0.10, 0.40, 0.55)),
    ]
    pts = _place(rng, [s[1] for s in specs], [s[2] for s in specs])
    objects: list[DeskObject] = []
    book_cols = [((0.62, 0.20, 0.17), (0.85, 0.78, 0.55)),
                 ((0.20, 0.32, 0.55), (0.80, 0.80, 0.78))]
    n_book = 0
    for k, ((cat, _r, _zone), (x, y)) in enumerate(zip(specs, pts, strict=True)):
        iid = k + 1
        s = float(rng.uniform(0.92, 1.08))
        yaw = float(rng.uniform(-0.35, 0.35))
        Rz = _rot_z(yaw)
        prims: list[Primitive] = []
        if cat == 'notebook':
            body = _jitter(rng, (0.66, 0.67, 0.70), 0.02)
            disp = _jitter(rng, (0.10, 0.12, 0.17), 0.01)
            hw, hd, ht = 0.16 * s, 0.11 * s, 0.009
            prims.append(Box(np.array([x, y, ht]), Rz, np.array([hw, hd, ht]),
                             _laptop_base_pattern(body), specular=0.05))
            tilt = 0.26                              # lid opened ~105 deg
            Rl = Rz @ _rot_x(-tilt)
            hh = 0.105 * s
            hinge = np.array([x, y, 2 * ht]) + Rz @ np.array([0.0, hd, 0.0])
            centre = hinge + Rl @ np.array([0.0, -0.005, hh])
            prims.append(Box(centre, Rl, np.array([hw, 0.005, hh]),
                             _laptop_screen_pattern(body, disp), specular=0.15))
        elif cat == 'book':
            cover, band = book_cols[n_book % 2]
            n_book += 1
            hl, hwid, ht = 0.12 * s, 0.085 * s, 0.018 * s * (1.6 if n_book == 2 else 1.0)
            prims.append(Box(np.array([x, y, ht]), Rz, np.array([hl, hwid, ht]),
                             _book_pattern(_jitter(rng, cover), _jitter(rng, band),
                                           _lin((0.88, 0.86, 0.80))), specular=0.03))
        elif cat == 'cup':
            body = _jitter(rng, (0.86, 0.70, 0.22), 0.03)      # the paper's yellow cup
            side, cap = _cup_pattern(body, _lin((0.55, 0.30, 0.18)))
            r, h = 0.042 * s, 0.10 * s
            prims.append(Cylinder(x, y, 0.0, h, r, side, cap, specular=0.35))
            hx, hy = x + (r + 0.012) * math.cos(yaw), y + (r + 0.012) * math.sin(yaw)
            prims.append(Box(np.array([hx, hy, 0.55 * h]), Rz, np.array([0.014, 0.005, 0.03]),
                             _solid(body), specular=0.35))
        elif cat == 'box':
            body = _jitter(rng, (0.30, 0.52, 0.50), 0.03)      # teal gift box / carton
            hx_, hy_, hz_ = 0.09 * s, 0.07 * s, 0.06 * s
            prims.append(Box(np.array([x, y, hz_]), Rz, np.array([hx_, hy_, hz_]),
                             _box_pattern(body, _lin((0.82, 0.76, 0.58)),
                                          _lin((0.90, 0.90, 0.86))), specular=0.02))
        elif cat == 'bottle':
            glass = _jitter(rng, (0.22, 0.45, 0.30), 0.03)
            label = _lin((0.88, 0.86, 0.78))
            stripe = _jitter(rng, (0.65, 0.25, 0.22), 0.03)
            r, hb = 0.034 * s, 0.17 * s
            pat = _bottle_pattern(glass, label, stripe)
            prims.append(Cylinder(x, y, 0.0, hb, r, pat, _solid(glass), specular=0.5))
            prims.append(Cylinder(x, y, hb, hb + 0.05, 0.016, _solid(glass), _solid(glass),
                                  specular=0.5))
            capc = _lin((0.85, 0.85, 0.82))
            prims.append(Cylinder(x, y, hb + 0.05, hb + 0.07, 0.018, _solid(capc), _solid(capc),
                                  specular=0.2))
        objects.append(DeskObject(iid, cat, True, prims))
    parts = {_KIND_TABLE: _wood_texture(rng), _KIND_WALL: _wall_texture(rng),
             _KIND_FLOOR: _floor_texture(rng)}
    origins = {_KIND_TABLE: (TABLE_X[0], TABLE_Y[0]), _KIND_WALL: (-4.0, FLOOR_Z),
               _KIND_FLOOR: (-4.0, -2.0)}
    atlas, rows = _build_atlas(parts, origins)
    return DeskLayout(objects=objects, atlas=atlas, atlas_rows=rows)


def make_occluder(instance_id: int, progress: float) -> DeskObject:
    """A forearm + hand reaching in from the right, hovering 10-20 cm above the table ~0.6 m
    in front of the camera; ``progress`` 0 -> 1 sweeps the hand from the right image edge to the
    left of the table centre."""
    skin = _lin((0.80, 0.60, 0.48))
    sleeve = _lin((0.32, 0.34, 0.40))
    hand = np.array([0.75 - 1.15 * progress, 0.62, 0.16])
    shoulder = np.array([hand[0] + 0.9, 0.05, 0.45])
    axis = shoulder - hand
    length = float(np.linalg.norm(axis))
    ax = axis / length
    side = np.cross(np.array([0.0, 0.0, 1.0]), ax)
    side /= np.linalg.norm(side)
    up = np.cross(ax, side)
    R = np.stack([ax, side, up], axis=1)
    fore = Box(hand + ax * (0.06 + 0.14), R, np.array([0.14, 0.035, 0.032]), _solid(skin), 0.1)
    arm = Box(hand + ax * (0.34 + 0.5 * (length - 0.34)), R,
              np.array([0.5 * (length - 0.34) + 0.01, 0.05, 0.045]), _solid(sleeve), 0.02)
    palm = Box(hand, R, np.array([0.06, 0.045, 0.014]), _solid(skin), 0.1)
    return DeskObject(instance_id, 'hand', False, [palm, fore, arm])


# ----------------------------------------------------------------------------------------------
# illumination
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Light:
    direction: tuple[float, float, float]     # towards the light, world frame
    colour: tuple[float, float, float]        # linear RGB irradiance
    shadow_blur_px: float
    falloff_x: float = 0.0                    # irradiance *= 1 - falloff_x * X (window on left)


def _lights(illumination: str) -> tuple[np.ndarray, list[Light]]:
    """Paper Section 5.2: condition 1 (curtains closed: fluorescent lamps, little daylight) =
    ``'dim'``; condition 2 (curtains open: the same lamps plus strong daylight from the window
    on the left) = ``'bright'``. Returns (ambient RGB, lights)."""
    lamp = Light((0.15, -0.25, 1.0), (0.62, 0.58, 0.48), 6.0)
    if illumination == 'dim':
        return np.array([0.13, 0.12, 0.11]), [lamp]
    if illumination == 'bright':
        sun = Light((-0.9, 0.35, 0.6), (0.95, 1.00, 1.06), 2.0, falloff_x=0.35)
        return np.array([0.24, 0.26, 0.29]), [lamp, sun]
    raise ValueError(f"illumination must be 'bright' or 'dim', got {illumination!r}")


# ----------------------------------------------------------------------------------------------
# rendering
# ----------------------------------------------------------------------------------------------
@dataclass
class DeskRender:
    """Everything :func:`render_rgbd_desk` computes (the frame plus diagnostics)."""

    color_bgr: np.ndarray            # (H, W, 3) uint8
    depth_true_m: np.ndarray         # (H, W) float32, exact z-buffer depth (no holes)
    disparity_px: np.ndarray         # (H, W) float32, 0 = hole
    depth_m: np.ndarray              # (H, W) float32, fx*T/disparity, NaN at holes
    instance_mask: np.ndarray        # (H, W) uint16
    salient_mask: np.ndarray         # (H, W) bool
    objects: list[SynthObject]
    holes: dict[str, np.ndarray]     # cause -> (H, W) bool


def _rays(cam: SynthCamera, pose: CameraPose, u0: int, u1: int, v0: int, v1: int,
          dtype: type = np.float64) -> np.ndarray:
    """World ray directions (scaled so the optical-axis component is 1) for pixel rectangle."""
    u: np.ndarray = ((np.arange(u0, u1, dtype=np.float64) - cam.cx) / cam.fx).astype(dtype)
    v: np.ndarray = ((np.arange(v0, v1, dtype=np.float64) - cam.cy) / cam.fy).astype(dtype)
    R: np.ndarray = pose.R.astype(dtype)
    return (R[:, 0][None, None, :] * u[None, :, None] + R[:, 1][None, None, :] * v[:, None, None]
            + R[:, 2][None, None, :])


def _project(cam: SynthCamera, pose: CameraPose, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pc = (P - pose.C) @ pose.R
    z = pc[:, 2]
    with np.errstate(divide='ignore', invalid='ignore'):
        uv = np.stack([cam.fx * pc[:, 0] / z + cam.cx, cam.fy * pc[:, 1] / z + cam.cy], axis=1)
    return uv, z


def _object_rect(cam: SynthCamera, pose: CameraPose, obj: DeskObject
                 ) -> tuple[int, int, int, int] | None:
    """Unclipped pixel rectangle [u0, u1) x [v0, v1) of the object's projection (bounded)."""
    uv, z = _project(cam, pose, obj.corners())
    W, H = cam.width, cam.height
    if np.all(z <= 0.02):
        return None
    if np.any(z <= 0.02):
        return -W, 2 * W, -H, 2 * H
    u0 = int(math.floor(uv[:, 0].min())) - 1
    u1 = int(math.ceil(uv[:, 0].max())) + 2
    v0 = int(math.floor(uv[:, 1].min())) - 1
    v1 = int(math.ceil(uv[:, 1].max())) + 2
    u0, u1 = max(u0, -2 * W), min(u1, 3 * W)
    v0, v1 = max(v0, -2 * H), min(v1, 3 * H)
    if u1 <= u0 or v1 <= v0:
        return None
    return u0, u1, v0, v1


def _static_surfaces(pose: CameraPose, D: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Depth t, kind and hit point of table / wall / floor for full-frame rays ``D``."""
    C = pose.C.astype(D.dtype)
    dz, dy = D[..., 2], D[..., 1]
    with np.errstate(divide='ignore', invalid='ignore'):
        t_table = np.where(dz < -1e-9, (0.0 - C[2]) / dz, np.inf)
        t_wall = np.where(dy > 1e-9, (WALL_Y - C[1]) / dy, np.inf)
        t_floor = np.where(dz < -1e-9, (FLOOR_Z - C[2]) / dz, np.inf)
    with np.errstate(invalid='ignore'):
        xt = C[0] + t_table * D[..., 0]
        yt = C[1] + t_table * dy
    on_table = (np.isfinite(t_table) & (xt >= TABLE_X[0]) & (xt <= TABLE_X[1])
                & (yt >= TABLE_Y[0]) & (yt <= TABLE_Y[1]))
    t_bg = np.minimum(t_wall, t_floor)
    kind_bg = np.where(t_wall <= t_floor, _KIND_WALL, _KIND_FLOOR)
    t = np.where(on_table, t_table, t_bg)
    kind = np.where(on_table, _KIND_TABLE, kind_bg).astype(np.uint8)
    kind[~np.isfinite(t)] = _KIND_NONE
    t = np.where(np.isfinite(t), t, np.float32(50.0))
    P = C[None, None, :] + t[..., None] * D
    return t, kind, P


def _surface_albedo(layout: DeskLayout, kind: np.ndarray, P: np.ndarray) -> np.ndarray:
    H, W = kind.shape
    mapx = np.zeros((H, W), np.float32)
    mapy = np.zeros((H, W), np.float32)
    coords = {_KIND_TABLE: (P[..., 0], P[..., 1]), _KIND_WALL: (P[..., 0], P[..., 2]),
              _KIND_FLOOR: (P[..., 0], P[..., 1])}
    for k, (cu, cv) in coords.items():
        row0, th, tw, ou, ov = layout.atlas_rows[k]
        m = kind == k
        res = _TEX_RES[k]
        mapx[m] = np.clip((cu[m] - ou) / res, 0, tw - 1)
        mapy[m] = row0 + np.clip((cv[m] - ov) / res, 0, th - 1)
    return cv2.remap(layout.atlas, mapx, mapy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def _cast_shadows(layout_objects: list[DeskObject], P_full: np.ndarray,
                  receiver_full: np.ndarray, light_dir: np.ndarray, step: int = 2) -> np.ndarray:
    """Hard shadow mask of ``receiver`` points (table / floor) cast by the objects, traced on
    every ``step``-th pixel (shape ``ceil(H / step), ceil(W / step)``; blurred and upsampled by
    the caller)."""
    P = P_full[::step, ::step]
    receiver = receiver_full[::step, ::step]
    shadow = np.zeros(receiver.shape, bool)
    lx, ly, lz = light_dir
    for obj in layout_objects:
        c = obj.corners()
        # corners projected along the light onto the receiver height (table plane z = 0)
        proj = c[:, :2] - (c[:, 2:3] / max(lz, 1e-3)) * np.array([lx, ly])
        allxy = np.concatenate([c[:, :2], proj], axis=0)
        (x0, y0), (x1, y1) = allxy.min(axis=0) - 0.01, allxy.max(axis=0) + 0.01
        sel = (receiver & (P[..., 0] >= x0) & (P[..., 0] <= x1)
               & (P[..., 1] >= y0) & (P[..., 1] <= y1))
        if not sel.any():
            continue
        idx = np.nonzero(sel)
        orig = P[idx] + 1e-4 * np.array([0.0, 0.0, 1.0])
        Dl = np.broadcast_to(light_dir, orig.shape)
        shadow[idx] |= np.isfinite(obj.hit_t(orig, Dl))
    return shadow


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


def render_rgbd_desk(layout: DeskLayout, pose: CameraPose, illumination: str = 'bright',
                     seed: int | list[int] = 0, camera: SynthCamera = BUMBLEBEE_CAMERA,
                     extra_objects: list[DeskObject] | None = None,
                     config: DeskRenderConfig | None = None) -> DeskRender:
    """Ray-cast one stereo RGB-D frame of a desk layout.

    Parameters
    ----------
    layout : DeskLayout
        Scene from :func:`make_layout`.
    pose : CameraPose
        Left camera pose (:func:`camera_pose`).
    illumination : {'bright', 'dim'}
        Paper's illumination condition 2 (curtains open) or 1 (curtains closed).
    seed : int or list of int
        Seed of the sensor-noise / speckle draws of this frame.
    camera : SynthCamera
        Intrinsics and baseline ``T``; disparity ``d = fx * T / Z`` (pixels).
    extra_objects : list of DeskObject, optional
        Non-table objects (the occluder) rendered and masked like the others.
    config : DeskRenderConfig, optional
        Sensor model.

    Returns
    -------
    DeskRender
    """
    cfg = config or DeskRenderConfig()
    rng = np.random.default_rng(seed)
    W, H = camera.width, camera.height
    D = _rays(camera, pose, 0, W, 0, H, np.float32)
    depth, kind, P = _static_surfaces(pose, D)
    albedo = _surface_albedo(layout, kind, P)
    normal = np.zeros((H, W, 3), np.float32)
    normal[..., 2] = 1.0
    normal[kind == _KIND_WALL] = (0.0, -1.0, 0.0)
    spec = np.zeros((H, W), np.float32)
    inst = np.zeros((H, W), np.uint16)

    objects = list(layout.objects) + list(extra_objects or [])
    amodal: dict[int, tuple[float, tuple[int, int, int, int] | None]] = {}
    for obj in objects:
        rect = _object_rect(camera, pose, obj)
        if rect is None:
            amodal[obj.instance_id] = (0.0, None)
            continue
        u0, u1, v0, v1 = rect
        cu0, cu1, cv0, cv1 = max(u0, 0), min(u1, W), max(v0, 0), min(v1, H)
        bbox = None
        n_in = 0
        if cu1 > cu0 and cv1 > cv0:
            t, n, a, s = obj.intersect(pose.C, _rays(camera, pose, cu0, cu1, cv0, cv1))
            hit = np.isfinite(t)
            n_in = int(hit.sum())
            if n_in:
                rows = np.nonzero(hit.any(axis=1))[0]
                cols = np.nonzero(hit.any(axis=0))[0]
                bbox = (int(cols[0] + cu0), int(rows[0] + cv0),
                        int(cols[-1] - cols[0] + 1), int(rows[-1] - rows[0] + 1))
                img = (slice(cv0, cv1), slice(cu0, cu1))
                closer = t < depth[img]
                depth[img][closer] = t[closer]
                inst[img][closer] = obj.instance_id
                kind[img][closer] = _KIND_OBJECT
                normal[img][closer] = n[closer]
                albedo[img][closer] = a[closer]
                spec[img][closer] = s[closer]
        amodal[obj.instance_id] = (n_in + _outside_pixels(camera, pose, obj, rect), bbox)

    # ---- shading (linear RGB, float32) ---------------------------------------------------------
    ambient, lights = _lights(illumination)
    Pw = pose.C.astype(np.float32)[None, None, :] + depth[..., None] * D
    n32 = normal
    irr = np.empty((H, W, 3), np.float32)
    irr[:] = ambient.astype(np.float32)
    receiver = (kind == _KIND_TABLE) | (kind == _KIND_FLOOR)
    shiny = spec > 0
    sidx = np.nonzero(shiny)
    highlight = np.zeros((H, W), np.float32)
    if sidx[0].size:
        vsh = -D[sidx]
        vsh /= np.linalg.norm(vsh, axis=-1, keepdims=True)
        nsh = normal[sidx]
    for light in lights:
        ldir = np.asarray(light.direction, float)
        ldir = ldir / np.linalg.norm(ldir)
        lx, ly, lz = (np.float32(v) for v in ldir)
        ndl = np.maximum(n32[..., 0] * lx + n32[..., 1] * ly + n32[..., 2] * lz, np.float32(0))
        step = 2
        hard = _cast_shadows(objects, Pw, receiver & (ndl > 0), ldir, step=step)
        gain = ndl
        if hard.any():
            soft = cv2.GaussianBlur(hard.astype(np.float32), (0, 0), light.shadow_blur_px / step)
            soft = cv2.resize(soft, (W, H), interpolation=cv2.INTER_LINEAR)
            gain = gain * (np.float32(1.0) - np.float32(0.85) * soft * receiver)
        if light.falloff_x:
            fall = np.float32(1.0) - np.float32(light.falloff_x) * Pw[..., 0]
            gain = gain * np.minimum(np.maximum(fall, np.float32(0.4)), np.float32(1.6))
        irr += gain[..., None] * np.asarray(light.colour, np.float32)
        if sidx[0].size:
            half = vsh + ldir
            half /= np.linalg.norm(half, axis=-1, keepdims=True)
            ndh = np.maximum(np.sum(nsh * half, axis=-1), 0.0)
            highlight[sidx] += (spec[sidx] * ndh ** 40 * float(np.mean(light.colour))
                                * (nsh @ ldir > 0))
    lin = albedo * irr + highlight[..., None]
    np.minimum(lin, np.float32(1.0), out=lin)
    np.maximum(lin, np.float32(0.0), out=lin)
    srgb = cv2.pow(lin, 1.0 / 2.2) * np.float32(255.0)
    if cfg.colour_noise_sigma > 0:
        srgb += rng.normal(0.0, cfg.colour_noise_sigma, (H, W, 1)).astype(np.float32)
    np.rint(srgb, out=srgb)
    np.minimum(srgb, np.float32(255.0), out=srgb)
    np.maximum(srgb, np.float32(0.0), out=srgb)
    rgb = srgb.astype(np.uint8)
    color_bgr = np.ascontiguousarray(rgb[..., ::-1])

    # ---- stereo: disparity, holes, noise ------------------------------------------------------
    fT = camera.fx * camera.baseline_m
    d_true = (fT / depth.astype(np.float64)).astype(np.float32)
    holes = _stereo_holes(color_bgr, d_true, rng, cfg)
    noise = _correlated_noise(rng, (H, W), cfg.disparity_noise_scale_px)
    q = np.float32(cfg.disparity_quantum_px)
    disp = np.maximum(np.rint((d_true + noise * np.float32(cfg.disparity_noise_px)) / q) * q, q)
    invalid = np.zeros((H, W), bool)
    for m in holes.values():
        invalid |= m
    disp = np.where(invalid, np.float32(0.0), disp).astype(np.float32)
    with np.errstate(divide='ignore'):
        depth_m = np.where(invalid, np.nan, fT / disp.astype(np.float64)).astype(np.float32)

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
    return DeskRender(color_bgr=color_bgr, depth_true_m=depth.astype(np.float32),
                      disparity_px=disp, depth_m=depth_m, instance_mask=inst,
                      salient_mask=salient, objects=out_objects, holes=holes)


def _correlated_noise(rng: np.random.Generator, shape: tuple[int, int], scale: int) -> np.ndarray:
    """Zero-mean unit-std noise with correlation length ``scale`` pixels."""
    H, W = shape
    small = rng.standard_normal((H // scale + 2, W // scale + 2)).astype(np.float32)
    big = cv2.resize(small, ((W // scale + 2) * scale, (H // scale + 2) * scale),
                     interpolation=cv2.INTER_LINEAR)[:H, :W]
    # bilinear interpolation of unit-variance lattice noise has mean variance 4/9
    return big * np.float32(1.5)


def _stereo_holes(color_bgr: np.ndarray, d: np.ndarray, rng: np.random.Generator,
                  cfg: DeskRenderConfig) -> dict[str, np.ndarray]:
    """Where a correlation stereo matcher returns no disparity.

    * ``'occlusion'``: the left pixel's surface is hidden in the right view (the band left of
      every depth discontinuity, width ~ disparity jump) - found exactly by forward-splatting
      the disparities into the right image, keeping the largest per column.
    * ``'border'``: the pixel maps outside the right image (``u - d < 0``).
    * ``'textureless'``: mean |horizontal Sobel| of the grey image in a window below threshold.
    * ``'speckle'``: random blobs (the matcher's speckle / uniqueness filters).
    """
    H, W = d.shape
    u = np.arange(W, dtype=np.float32)[None, :]
    xr = u - d
    border = xr < 0
    xf = np.floor(xr).astype(np.int32)
    rows = np.arange(H, dtype=np.int32)[:, None] * np.int32(W)
    buf = np.zeros(H * W, np.float32)
    for off in (0, 1):
        xi = xf + off
        ok = (xi >= 0) & (xi < W)
        np.maximum.at(buf, (rows + xi)[ok], d[ok])
    xi = np.clip(np.rint(xr).astype(np.int32), 0, W - 1)
    occl = (buf[rows + xi] > d + np.float32(cfg.occlusion_tolerance_px)) & ~border

    grey = cv2.cvtColor(color_bgr, cv2.COLOR_BGR2GRAY)
    gx = np.abs(cv2.Sobel(grey, cv2.CV_32F, 1, 0, ksize=3))
    # window, threshold and blob sizes are defined at 1024 px width and scaled with the image
    # (a texture gives larger per-pixel gradients in a smaller image; ~1/sqrt(scale) empirically)
    scale = W / float(BUMBLEBEE_CAMERA.width)
    win = max(3, int(round(cfg.texture_window * scale)) | 1)
    energy = cv2.blur(gx, (win, win))
    weak = (energy < cfg.texture_threshold / math.sqrt(min(scale, 1.0))).astype(np.uint8)
    kk = max(3, int(round(5 * scale)) | 1)
    weak = cv2.morphologyEx(weak, cv2.MORPH_OPEN, np.ones((kk, kk), np.uint8)).astype(bool)

    cell = max(3, int(round(12 * scale)))
    small = rng.standard_normal((H // cell + 2, W // cell + 2)).astype(np.float32)
    blob = cv2.resize(small, ((W // cell + 2) * cell, (H // cell + 2) * cell),
                      interpolation=cv2.INTER_LINEAR)[:H, :W] * 1.5
    # P(N(0,1) > z) = speckle_fraction, z from the inverse normal CDF approximation
    z = _norm_ppf(1.0 - cfg.speckle_fraction) if cfg.speckle_fraction > 0 else np.inf
    speckle = blob > z
    speckle |= rng.random((H, W), dtype=np.float32) < 0.15 * cfg.speckle_fraction
    return {'occlusion': occl, 'border': border, 'textureless': weak, 'speckle': speckle}


def _norm_ppf(p: float) -> float:
    """Inverse standard normal CDF (Acklam's rational approximation, |err| < 1.2e-9)."""
    a = (-3.969683028665376e+01, 2.209460984245205e+02, -2.759285104469687e+02,
         1.383577518672690e+02, -3.066479806614716e+01, 2.506628277459239e+00)
    b = (-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02,
         6.680131188771972e+01, -1.328068155288572e+01)
    c = (-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
         -2.549732539343734e+00, 4.374664141464968e+00, 2.938163982698783e+00)
    dd = (7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00,
          3.754408661907416e+00)
    if p < 0.02425:
        q = math.sqrt(-2 * math.log(p))
        return (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) / \
            ((((dd[0] * q + dd[1]) * q + dd[2]) * q + dd[3]) * q + 1)
    if p > 1 - 0.02425:
        return -_norm_ppf(1 - p)
    q = p - 0.5
    r = q * q
    return (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q / \
        (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1)


# ----------------------------------------------------------------------------------------------
# sequences
# ----------------------------------------------------------------------------------------------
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
        Image size; intrinsics scale with it (same field of view as :data:`BUMBLEBEE_CAMERA`).
    start_ns : int
        Stamp of frame 0, nanoseconds.

    Returns
    -------
    camera : SynthCamera
    frames : iterator of SynthFrame
        Lazily rendered. ``disparity_px`` float32 px (0 = hole, 1/16 px steps), ``depth_m`` =
        ``fx * T / disparity`` (NaN at holes), ``instance_mask`` uint16 (0 = table / wall /
        floor), ``salient_mask`` = union of the table objects, ``objects[k].bbox_xywh`` = amodal
        box clipped to the image (see :func:`visible_bboxes` for visible boxes),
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


# ----------------------------------------------------------------------------------------------
# Middlebury 2014 Motorcycle (scikit-image copy)
# ----------------------------------------------------------------------------------------------
# Middlebury calib.txt of Motorcycle (full size 2964 x 2000): cam0 fx = 3979.911 px,
# cx0 = 1244.772, cy = 1019.507, cam1 cx1 = 1369.115, doffs = cx1 - cx0 = 124.343 px,
# baseline = 193.001 mm. skimage.data.stereo_motorcycle() returns 741 x 500 images, i.e. the
# full-size images down-sampled by exactly 4 (2964 / 4 = 741, 2000 / 4 = 500) with
# downscale_local_mean; its docstring already quotes the quarter-size values. Pixel quantities
# scale by 1/4, the baseline (metres) does not:
MOTORCYCLE_FX_PX = 3979.911 / 4.0          # = 994.978 px
MOTORCYCLE_CX_PX = 1244.772 / 4.0          # = 311.193 px
MOTORCYCLE_CY_PX = 1019.507 / 4.0          # = 254.877 px
MOTORCYCLE_DOFFS_PX = 124.343 / 4.0        # = 31.086 px (principal point offset cx1 - cx0)
MOTORCYCLE_BASELINE_M = 0.193001
# Middlebury depth: Z = f * T / (d_img + doffs) where d_img = x_left - x_right is the image
# offset the GT map (and SGBM) measure. The frames carry d = d_img + doffs so that the
# stereo_msgs / SynthCamera convention Z = fx * T / d holds.


@functools.lru_cache(maxsize=4)
def _motorcycle_arrays(num_disparities: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    from skimage import data

    left, right, gt = data.stereo_motorcycle()
    left_bgr = np.ascontiguousarray(left[..., ::-1])
    right_bgr = np.ascontiguousarray(right[..., ::-1])
    block = 5
    sgbm = cv2.StereoSGBM_create(  # type: ignore[attr-defined]
        minDisparity=0, numDisparities=num_disparities, blockSize=block,
        P1=8 * 3 * block * block, P2=32 * 3 * block * block, disp12MaxDiff=1,
        uniquenessRatio=10, speckleWindowSize=100, speckleRange=2, preFilterCap=63,
        mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY)
    raw = sgbm.compute(left_bgr, right_bgr)                 # int16, 1/16 px, invalid < 0
    d_img = raw.astype(np.float32) / 16.0
    valid = raw > 0
    disp = np.where(valid, d_img + np.float32(MOTORCYCLE_DOFFS_PX), 0.0).astype(np.float32)
    gt = np.asarray(gt, dtype=np.float32)
    gt = np.where(np.isfinite(gt), gt + np.float32(MOTORCYCLE_DOFFS_PX), np.nan)
    for a in (left_bgr, disp, gt):
        a.setflags(write=False)
    return left_bgr, disp, gt.astype(np.float32)


def motorcycle_camera() -> SynthCamera:
    """Left camera of the quarter-size Middlebury 2014 Motorcycle pair."""
    return SynthCamera(width=741, height=500, fx=MOTORCYCLE_FX_PX, fy=MOTORCYCLE_FX_PX,
                       cx=MOTORCYCLE_CX_PX, cy=MOTORCYCLE_CY_PX,
                       frame_id=BUMBLEBEE_CAMERA.frame_id, baseline_m=MOTORCYCLE_BASELINE_M)


def motorcycle_ground_truth_disparity() -> np.ndarray:
    """Middlebury GT disparity of the Motorcycle pair in the frames' convention.

    Returns
    -------
    ndarray, shape (500, 741), float32
        ``d_gt + doffs`` pixels (so ``Z = fx * T / d``), NaN where Middlebury has no GT.
    """
    return _motorcycle_arrays(64)[2].copy()


def motorcycle(n_frames: int = 3, fps: float = 10.0, start_ns: int = 1_700_000_000_000_000_000,
               num_disparities: int = 64) -> tuple[SynthCamera, Iterator[SynthFrame]]:
    """Real stereo: StereoSGBM on the Middlebury 2014 Motorcycle pair (static camera).

    Parameters
    ----------
    n_frames : int
        The same pair is repeated with stamps ``start_ns + i / fps``.
    fps : float
        Frame rate, Hz.
    start_ns : int
        Stamp of frame 0, nanoseconds.
    num_disparities : int
        SGBM search range (multiple of 16; GT image offsets span 7.2-59.9 px).

    Returns
    -------
    camera : SynthCamera
        741 x 500, fx = fy = 994.978 px, T = 0.193001 m.
    frames : iterator of SynthFrame
        ``color_bgr`` = left image; ``disparity_px`` = SGBM disparity + doffs (0 = SGBM
        failure); ``depth_m = fx * T / disparity`` (NaN at holes); ``instance_mask`` zeros,
        ``salient_mask`` None, ``objects`` empty, ``meta = {'sequence': 'motorcycle'}``.
    """
    if n_frames < 1:
        raise ValueError('n_frames must be >= 1')
    if not fps > 0:
        raise ValueError('fps must be > 0')
    if num_disparities < 16 or num_disparities % 16:
        raise ValueError('num_disparities must be a positive multiple of 16')
    cam = motorcycle_camera()
    left_bgr, disp, _gt = _motorcycle_arrays(int(num_disparities))
    fT = cam.fx * cam.baseline_m
    with np.errstate(divide='ignore'):
        depth = np.where(disp > 0, fT / disp.astype(np.float64), np.nan).astype(np.float32)

    def frames() -> Iterator[SynthFrame]:
        for i in range(n_frames):
            yield SynthFrame(
                stamp_ns=int(start_ns + round(i * 1e9 / fps)), color_bgr=left_bgr.copy(),
                depth_m=depth.copy(), disparity_px=disp.copy(),
                instance_mask=np.zeros(disp.shape, np.uint16), salient_mask=None, objects=[],
                meta={'sequence': 'motorcycle'})

    return cam, frames()
