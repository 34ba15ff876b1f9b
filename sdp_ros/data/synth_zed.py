"""Deterministic ZED-style RGB-D pedestrian sequences (synthetic).

Pure numpy / OpenCV module (no rclpy). :func:`generate` renders a simple 3D world (textured
planar quads and boxes) plus walking pedestrians (articulated 2.5D billboards: head, neck,
shoulders, torso, swinging arms, striding legs) with a pinhole camera that is pushed forward at
walking pace and pans slowly. Everything is z-buffered, so colour, depth and the instance mask
agree exactly.

The depth channel imitates a stereo (ZED) camera, following the stereo relation
``d = fx * T / Z`` that SDP uses for its disparity-domain edges:

* disparity noise of constant std ``sigma_d`` (spatially correlated, as block matching is), so
  the depth std grows as ``sigma_Z = Z**2 * sigma_d / (fx * T)``;
* disparity quantised to 1/16 px (sub-pixel interpolation steps) and depth to 1 mm;
* NaN beyond a per-frame maximum range drawn in [13, 20] m, in the sky, in occlusion shadows
  (pixels of the left image that the right camera cannot see: left of depth discontinuities, a
  band as wide as the disparity difference), on textureless areas and in small speckles.

Colour gets mild sensor noise and a small horizontal motion blur proportional to the image
motion caused by the pan and the forward push (colour only).

Same ``seed`` -> bit-identical arrays. Frames are produced one at a time.

Ground truth: people are listed (category ``'person'``) while at 2-20 m and visible, with the
full-extent (amodal) box of the silhouette clipped to the image; clutter items (bins, plants,
benches, cabinets, trolleys / trees, poles, parked cars, bins) as ``'clutter'`` with the box of
their visible pixels. ``visible_fraction`` is visible pixels over the full projected area
(including any part outside the image). OpenCV's default HOG people detector finds ~70 % of the
people at <= 13 m that are >= 60 % visible and >= 128 px tall (IoU >= 0.5 after
:func:`hog_window_to_person_box`).
"""
from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
import math

import cv2
import numpy as np
from scipy import ndimage  # type: ignore[import-untyped]

from sdp_ros.data.synth_common import SynthCamera, SynthFrame, SynthObject

__all__ = ['ZED_CAMERA', 'SCENES', 'camera_for_size', 'generate', 'hog_window_to_person_box']

#: ZED 2 left camera at HD720, rectified (fx ~ 700 px, 12 cm baseline).
ZED_CAMERA = SynthCamera(
    width=1280, height=720, fx=700.0, fy=700.0, cx=640.0, cy=360.0,
    frame_id='zed_left_camera_frame_optical', baseline_m=0.12,
)

SCENES = ('corridor', 'outdoor')

_NEAR_M = 0.3              # ZED minimum depth
_SIGMA_DISP_PX = 0.08      # disparity noise std (sub-pixel matching error)
_DISP_STEP_PX = 1.0 / 16.0  # sub-pixel disparity quantisation
_CAM_SPEED_MPS = 1.2
_MIP_LEVELS = 5
# share of colour samples with +-1 grey-level sensor noise (brighter outdoor scene: less)
_COLOR_NOISE = {'corridor': 0.02, 'outdoor': 0.01}


def camera_for_size(width: int = 1280, height: int = 720) -> SynthCamera:
    """ZED intrinsics scaled to another image size.

    The focal length scales with the width (horizontal field of view kept, square pixels), the
    principal point is the image centre.
    """
    if width < 32 or height < 32:
        raise ValueError(f'image size too small: {width}x{height}')
    f = ZED_CAMERA.fx * width / ZED_CAMERA.width
    return SynthCamera(width=int(width), height=int(height), fx=f, fy=f, cx=width / 2.0,
                       cy=height / 2.0, frame_id=ZED_CAMERA.frame_id,
                       baseline_m=ZED_CAMERA.baseline_m)


def hog_window_to_person_box(rect) -> tuple[float, float, float, float]:
    """Person box inside an OpenCV HOG people-detector window.

    ``cv2.HOGDescriptor`` returns its 64x128 detection *window*, in which the (INRIA-style)
    person is ~96 px tall with 16 px margins above and below and ~38 px wide. Ground-truth boxes
    here are tight labeller boxes, so compare detections after removing the margins:
    ``(x + 0.2 w, y + 0.125 h, 0.6 w, 0.75 h)`` (fitted medians on these renders: 0.21, 0.13,
    0.56, 0.75).

    Parameters
    ----------
    rect : sequence of 4 numbers
        ``(x, y, w, h)`` window from ``detectMultiScale``, pixels.

    Returns
    -------
    tuple of float
        ``(x, y, w, h)`` of the person inside the window, pixels.
    """
    x, y, w, h = (float(v) for v in rect)
    return (x + 0.2 * w, y + 0.125 * h, 0.6 * w, 0.75 * h)


# --------------------------------------------------------------------------------------------
# Textures (tileable, mip-mapped by pre-blurring)
# --------------------------------------------------------------------------------------------

def _fft_noise(rng: np.random.Generator, size: int, scale_px: float) -> np.ndarray:
    """Periodic (tileable) smooth noise, zero mean, unit std, shape (size, size)."""
    white = rng.standard_normal((size, size))
    f = np.fft.fftfreq(size)
    k2 = f[:, None] ** 2 + f[None, :] ** 2
    filt = np.exp(-k2 * (2.0 * math.pi * scale_px) ** 2 / 2.0)
    out = np.real(np.fft.ifft2(np.fft.fft2(white) * filt))
    out -= out.mean()
    return out / (out.std() + 1e-9)


class _Texture:
    """BGR texture with blurred copies used as mip levels (same size, so same coordinates)."""

    def __init__(self, img: np.ndarray, ppm: float, tiled: bool = True) -> None:
        img = np.clip(img, 0, 255).astype(np.float32)
        self.ppm = float(ppm)
        self.tiled = tiled
        self.h, self.w = img.shape[:2]
        self.levels = [img]
        for lev in range(1, _MIP_LEVELS):
            sig = 0.6 * (2.0 ** lev - 1.0)
            self.levels.append(_blur(img, sig, tiled))


def _blur(img: np.ndarray, sigma: float, tiled: bool = True) -> np.ndarray:
    """Gaussian blur; periodic boundary for tiled textures (GaussianBlur lacks BORDER_WRAP)."""
    if not tiled:
        return cv2.GaussianBlur(img, (0, 0), sigma, borderType=cv2.BORDER_REPLICATE)
    pad = min(int(3 * sigma) + 1, img.shape[0] - 1, img.shape[1] - 1)
    big = np.pad(img, ((pad, pad), (pad, pad), (0, 0)), mode='wrap')
    out = cv2.GaussianBlur(big, (0, 0), sigma, borderType=cv2.BORDER_REFLECT)
    return np.ascontiguousarray(out[pad:pad + img.shape[0], pad:pad + img.shape[1]])


def _bgr(img_gray: np.ndarray, color: tuple[float, float, float]) -> np.ndarray:
    """Tint a multiplicative grey map (around 1) with a BGR base colour."""
    return img_gray[..., None] * np.array(color, np.float32)[None, None, :]


def _tex_paint(rng: np.random.Generator, color, amp: float = 0.015, size: int = 256,
               ppm: float = 64.0) -> _Texture:
    n = 1.0 + amp * _fft_noise(rng, size, 12.0) + 0.3 * amp * _fft_noise(rng, size, 2.0)
    return _Texture(_bgr(n, color), ppm)


def _tex_tiles(rng: np.random.Generator, color, tile_m: float, ppm: float, grout: float = 0.8,
               mottle: float = 0.06, size: int = 256, jitter: float = 0.05) -> _Texture:
    n = 1.0 + mottle * _fft_noise(rng, size, 3.0) + 0.5 * mottle * _fft_noise(rng, size, 10.0)
    tile_px = tile_m * ppm
    ntile = max(1, round(size / tile_px))
    tile_px = size / ntile
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32)
    for i in range(ntile):
        for j in range(ntile):
            sl = ((yy >= i * tile_px) & (yy < (i + 1) * tile_px)
                  & (xx >= j * tile_px) & (xx < (j + 1) * tile_px))
            n[sl] *= 1.0 + jitter * rng.standard_normal()
    gx = np.abs(((xx + 0.5) % tile_px) - 0.5) < 1.0
    gy = np.abs(((yy + 0.5) % tile_px) - 0.5) < 1.0
    n[gx | gy] *= grout
    img = _blur(_bgr(n, color).astype(np.float32), 0.7)
    return _Texture(img, size / (ntile * tile_m) if ntile else ppm)


def _tex_grain(rng: np.random.Generator, color, ppm: float = 80.0, size: int = 128,
               amp: float = 0.08) -> _Texture:
    """Vertical wood grain / brushed metal."""
    line = _fft_noise(rng, size, 1.5)[0]
    n = 1.0 + amp * np.repeat(line[None, :], size, axis=0) + 0.3 * amp * _fft_noise(rng, size, 4)
    return _Texture(_bgr(n, color), ppm)


def _tex_leaves(rng: np.random.Generator, color, ppm: float = 60.0, size: int = 128) -> _Texture:
    n = 1.0 + 0.13 * _fft_noise(rng, size, 2.5) + 0.12 * _fft_noise(rng, size, 6.0)
    return _Texture(_bgr(np.clip(n, 0.4, 1.6), color), ppm)


def _tex_poster(rng: np.random.Generator, w_m: float, h_m: float, ppm: float = 80.0) -> _Texture:
    w, h = max(8, int(w_m * ppm)), max(8, int(h_m * ppm))
    base = rng.uniform(120, 245, 3)
    img = np.empty((h, w, 3), np.float32)
    img[:] = base
    for _ in range(int(rng.integers(2, 6))):
        c = rng.uniform(20, 240, 3)
        x0, y0 = int(rng.uniform(0, w * 0.7)), int(rng.uniform(0, h * 0.7))
        x1, y1 = int(x0 + rng.uniform(0.2, 0.6) * w), int(y0 + rng.uniform(0.1, 0.4) * h)
        cv2.rectangle(img, (x0, y0), (x1, y1), c.tolist(), -1)
    for k in range(int(rng.integers(3, 8))):  # text lines
        y = int(h * (0.55 + 0.06 * k))
        if y >= h - 2:
            break
        cv2.line(img, (int(0.1 * w), y), (int(rng.uniform(0.4, 0.9) * w), y), (40, 40, 40), 2)
    cv2.rectangle(img, (0, 0), (w - 1, h - 1), (235, 235, 235), max(1, int(0.02 * ppm)))
    return _Texture(img, ppm, tiled=False)


def _tex_facade(rng: np.random.Generator, ppm: float = 24.0) -> _Texture:
    """Building facade: one 3 m x 3 m window bay, tiled."""
    size = int(3.0 * ppm)
    wall = rng.uniform(110, 200, 3)
    n = 1.0 + 0.03 * _fft_noise(rng, size, 3.0)
    img = _bgr(n, tuple(wall.tolist()))
    glass = rng.uniform(50, 110, 3) * np.array([1.15, 1.0, 0.85])
    x0, x1 = int(0.7 * ppm), int(2.3 * ppm)
    y0, y1 = int(0.6 * ppm), int(2.2 * ppm)
    img[y0:y1, x0:x1] = glass * (1.0 + 0.08 * _fft_noise(rng, size, 6.0)[y0:y1, x0:x1, None])
    fr = max(1, int(0.06 * ppm))
    cv2.rectangle(img, (x0, y0), (x1, y1), (235, 235, 235), fr)
    cv2.line(img, ((x0 + x1) // 2, y0), ((x0 + x1) // 2, y1), (235, 235, 235), fr)
    img[int(2.3 * ppm):int(2.4 * ppm), :] *= 0.8  # ledge shadow
    return _Texture(img, ppm)


# --------------------------------------------------------------------------------------------
# World geometry
# --------------------------------------------------------------------------------------------

@dataclass
class _Quad:
    origin: np.ndarray   # (3,) world corner
    a: np.ndarray        # (3,) unit axis (texture x)
    b: np.ndarray        # (3,) unit axis (texture y)
    la: float
    lb: float
    tex: int
    shade: float = 1.0
    inst: int = 0        # instance id (0 = background)
    one_sided: bool = False
    normal: np.ndarray | None = None   # outward normal for back-face culling

    def corners(self) -> np.ndarray:
        o, a, b = self.origin, self.a * self.la, self.b * self.lb
        return np.stack([o, o + a, o + a + b, o + b])


def _quad(origin, a_vec, b_vec, tex: int, shade: float = 1.0, inst: int = 0,
          normal=None) -> _Quad:
    a_vec = np.asarray(a_vec, np.float64)
    b_vec = np.asarray(b_vec, np.float64)
    la, lb = float(np.linalg.norm(a_vec)), float(np.linalg.norm(b_vec))
    return _Quad(np.asarray(origin, np.float64), a_vec / la, b_vec / lb, la, lb, tex, shade,
                 inst, normal is not None,
                 None if normal is None else np.asarray(normal, np.float64))


def _box(x0, x1, y0, y1, z0, z1, tex: int, inst: int, top_tex: int | None = None,
         shade: float = 1.0) -> list[_Quad]:
    """Axis-aligned box (world X right, Y up, Z forward) as five outward faces (no bottom)."""
    tt = tex if top_tex is None else top_tex
    return [
        _quad((x0, y1, z0), (x1 - x0, 0, 0), (0, y0 - y1, 0), tex, 0.92 * shade, inst,
              (0, 0, -1)),                                                     # front (-Z)
        _quad((x1, y1, z1), (x0 - x1, 0, 0), (0, y0 - y1, 0), tex, 0.8 * shade, inst,
              (0, 0, 1)),                                                      # back (+Z)
        _quad((x0, y1, z1), (0, 0, z0 - z1), (0, y0 - y1, 0), tex, 0.75 * shade, inst,
              (-1, 0, 0)),                                                     # left (-X)
        _quad((x1, y1, z0), (0, 0, z1 - z0), (0, y0 - y1, 0), tex, 0.85 * shade, inst,
              (1, 0, 0)),                                                      # right (+X)
        _quad((x0, y1, z0), (x1 - x0, 0, 0), (0, 0, z1 - z0), tt, 1.08 * shade, inst,
              (0, 1, 0)),                                                      # top (+Y)
    ]


@dataclass
class _Person:
    inst: int
    x: float
    z: float
    heading: float      # radians, 0 = +Z (away from the camera), pi/2 = +X
    speed: float
    height: float
    phase: float
    shirt: tuple[float, float, float]
    trousers: tuple[float, float, float]
    skin: tuple[float, float, float]
    hair: tuple[float, float, float]
    shoes: tuple[float, float, float]
    bulk: float          # width multiplier


@dataclass
class _World:
    quads: list[_Quad]
    textures: list[_Texture]
    clutter_ids: list[int]
    cam_x: float
    cam_h: float
    sky: bool
    x_limits: tuple[float, float]   # where pedestrians may walk
    ambient_far: float               # depth fall-off of illumination


_SHIRTS = [(40, 40, 160), (150, 60, 30), (40, 120, 40), (30, 30, 30), (200, 200, 200),
           (60, 60, 60), (20, 90, 180), (120, 40, 110), (90, 130, 160), (30, 50, 90),
           (160, 140, 60), (50, 50, 200), (100, 100, 100), (180, 110, 70)]
_TROUSERS = [(110, 70, 40), (30, 30, 30), (80, 60, 50), (50, 50, 50), (90, 130, 150),
             (120, 80, 50), (40, 40, 70), (70, 70, 70)]
_SKINS = [(150, 180, 225), (120, 150, 200), (90, 120, 170), (60, 85, 130), (45, 60, 95)]
_HAIRS = [(20, 20, 25), (30, 45, 70), (40, 60, 100), (120, 150, 180), (90, 90, 90)]


def _pick(rng: np.random.Generator, palette):
    c = np.array(palette[int(rng.integers(len(palette)))], np.float64)
    c = np.clip(c * rng.uniform(0.85, 1.15) + rng.normal(0, 6, 3), 5, 250)
    return tuple(float(v) for v in c)


def _build_corridor(rng: np.random.Generator, first_inst: int) -> _World:
    tex: list[_Texture] = []

    def add(t: _Texture) -> int:
        tex.append(t)
        return len(tex) - 1

    half_w = float(rng.uniform(1.8, 2.3))
    ceil_h = float(rng.uniform(2.6, 3.0))
    z_end = 70.0
    wall_col = tuple(rng.uniform(175, 215, 3).tolist())
    t_wall = add(_tex_paint(rng, wall_col, amp=0.012))
    t_floor = add(_tex_tiles(rng, tuple(rng.uniform(90, 150, 3).tolist()), 0.5, 100.0,
                             grout=0.75, mottle=0.07))
    t_ceil = add(_tex_tiles(rng, (225, 228, 228), 0.6, 60.0, grout=0.85, mottle=0.02,
                            jitter=0.01))
    t_skirt = add(_tex_paint(rng, (60, 60, 65), amp=0.03))
    t_light = add(_tex_paint(rng, (250, 252, 252), amp=0.002))
    t_door = add(_tex_grain(rng, tuple(rng.uniform(50, 130, 3).tolist())))
    t_frame = add(_tex_paint(rng, (90, 90, 95), amp=0.03))
    t_end = add(_tex_paint(rng, tuple((np.array(wall_col) * 0.8).tolist()), amp=0.01))
    t_bin = add(_tex_grain(rng, (70, 110, 60), amp=0.04))
    t_bin2 = add(_tex_grain(rng, (150, 150, 150), amp=0.05))
    t_pot = add(_tex_grain(rng, (50, 80, 150), amp=0.05))
    t_leaf = add(_tex_leaves(rng, (40, 120, 50)))
    t_wood = add(_tex_grain(rng, (60, 100, 150), amp=0.1))
    t_metal = add(_tex_grain(rng, (120, 115, 110), amp=0.05))
    t_cab = add(_tex_paint(rng, tuple(rng.uniform(80, 200, 3).tolist()), amp=0.03))

    zs = -5.0
    L = z_end - zs
    q: list[_Quad] = [
        _quad((-half_w, 0, zs), (2 * half_w, 0, 0), (0, 0, L), t_floor, 0.95),
        _quad((-half_w, ceil_h, zs), (2 * half_w, 0, 0), (0, 0, L), t_ceil, 1.0),
        _quad((-half_w, ceil_h, zs), (0, 0, L), (0, -ceil_h, 0), t_wall, 0.9),
        _quad((half_w, ceil_h, zs), (0, 0, L), (0, -ceil_h, 0), t_wall, 1.0),
        _quad((-half_w, ceil_h, z_end), (2 * half_w, 0, 0), (0, -ceil_h, 0), t_end, 1.0),
        _quad((-half_w + 0.01, 0.12, zs), (0, 0, L), (0, -0.12, 0), t_skirt, 1.0),
        _quad((half_w - 0.01, 0.12, zs), (0, 0, L), (0, -0.12, 0), t_skirt, 1.0),
    ]
    # ceiling lights
    z = zs + 1.0
    while z < z_end:
        q.append(_quad((-0.3, ceil_h - 0.01, z), (0.6, 0, 0), (0, 0, 1.2), t_light, 1.1))
        z += float(rng.uniform(3.5, 5.0))
    # doors with frames, posters
    for side in (-1.0, 1.0):
        xw = side * half_w
        xi = xw - side * 0.03
        z = zs + float(rng.uniform(1.0, 5.0))
        while z < z_end - 3:
            if rng.random() < 0.5:
                w = 1.0
                q.append(_quad((xi, 2.1, z), (0, 0, w), (0, -2.1, 0), t_door, 0.95))
                q.append(_quad((xi - side * 0.01, 2.2, z - 0.08), (0, 0, 0.08), (0, -2.2, 0),
                               t_frame, 0.9))
                q.append(_quad((xi - side * 0.01, 2.2, z + w), (0, 0, 0.08), (0, -2.2, 0),
                               t_frame, 0.9))
                q.append(_quad((xi - side * 0.01, 2.2, z), (0, 0, w), (0, -0.1, 0), t_frame,
                               0.9))
                z += w + float(rng.uniform(2.0, 6.0))
            else:
                w, h = float(rng.uniform(0.5, 1.0)), float(rng.uniform(0.6, 1.0))
                y0 = float(rng.uniform(1.3, 1.7)) + h / 2
                t_p = add(_tex_poster(rng, w, h))
                q.append(_quad((xi, y0, z), (0, 0, w), (0, -h, 0), t_p, 1.0))
                z += w + float(rng.uniform(1.5, 5.0))
    # clutter along the walls, a few towards the middle (they occlude pedestrians)
    inst = first_inst
    clutter: list[int] = []
    z = float(rng.uniform(2.0, 4.0))
    while z < 45.0:
        side = -1.0 if rng.random() < 0.5 else 1.0
        kind = int(rng.integers(5))
        near_wall = side * (half_w - 0.05)
        if kind == 0:    # bin
            w, d, h = 0.45, 0.45, float(rng.uniform(0.6, 0.95))
            tx, top = (t_bin if rng.random() < 0.5 else t_bin2), None
        elif kind == 1:  # plant: pot + foliage
            w, d, h = 0.5, 0.5, 0.5
            tx, top = t_pot, None
        elif kind == 2:  # bench
            w, d, h = 0.45, 1.6, 0.45
            tx, top = t_wood, t_wood
        elif kind == 3:  # cabinet / vending machine
            w, d, h = 0.7, 0.9, float(rng.uniform(1.2, 1.9))
            tx, top = t_cab, None
        else:            # trolley / boxes pile
            w, d, h = 0.6, 0.8, float(rng.uniform(0.8, 1.2))
            tx, top = t_metal, None
        off = float(rng.uniform(0.0, 0.6)) if rng.random() < 0.3 else 0.0
        x_in = near_wall - side * off
        xa, xb = sorted((x_in, x_in - side * w))
        q += _box(xa, xb, 0.0, h, z, z + d, tx, inst, top)
        if kind == 1:
            fh = float(rng.uniform(0.6, 1.1))
            q += _box(xa - 0.1, xb + 0.1, h, h + fh, z - 0.1, z + d + 0.1, t_leaf, inst)
        clutter.append(inst)
        inst += 1
        z += d + float(rng.uniform(1.5, 5.0))
    return _World(q, tex, clutter, cam_x=float(rng.uniform(-0.3, 0.3)),
                  cam_h=float(rng.uniform(1.3, 1.5)), sky=False,
                  x_limits=(-half_w + 0.4, half_w - 0.4), ambient_far=35.0)


def _build_outdoor(rng: np.random.Generator, first_inst: int) -> _World:
    tex: list[_Texture] = []

    def add(t: _Texture) -> int:
        tex.append(t)
        return len(tex) - 1

    t_asph = add(_tex_paint(rng, (85, 88, 92), amp=0.05, size=256, ppm=40.0))
    t_walk = add(_tex_tiles(rng, tuple(rng.uniform(130, 175, 3).tolist()), 0.6, 60.0,
                            grout=0.75, mottle=0.03))
    t_curb = add(_tex_paint(rng, (150, 150, 150), amp=0.04))
    facades = [add(_tex_facade(rng)) for _ in range(4)]
    t_bark = add(_tex_grain(rng, (40, 60, 85), amp=0.15))
    t_leaf = add(_tex_leaves(rng, (40, 110, 60)))
    t_pole = add(_tex_grain(rng, (70, 70, 75), amp=0.05))
    car_tex = [add(_tex_paint(rng, _pick(rng, _SHIRTS), amp=0.03)) for _ in range(3)]
    t_glass = add(_tex_paint(rng, (60, 50, 40), amp=0.05))

    zs, ze = -5.0, 120.0
    walk_w = float(rng.uniform(4.0, 6.0))     # sidewalk from x=-walk_w/2..walk_w/2
    hx = walk_w / 2
    q: list[_Quad] = [
        _quad((-hx - 4.0, 0, zs), (walk_w + 4.0, 0, 0), (0, 0, ze - zs), t_walk, 1.0),
        _quad((hx, 0, zs), (9.0, 0, 0), (0, 0, ze - zs), t_asph, 1.0),
        _quad((hx, 0.12, zs), (0, 0, ze - zs), (0, -0.12, 0), t_curb, 0.85),
        _quad((hx - 0.2, 0.12, zs), (0.2, 0, 0), (0, 0, ze - zs), t_curb, 1.05),
    ]
    # facades on the left (continuous with gaps) and far across the road on the right
    for x_f, facing in ((-hx - 0.3, 1.0), (hx + 9.0 + 1.5, -1.0)):
        z = zs
        while z < ze:
            w = float(rng.uniform(8.0, 20.0))
            h = float(rng.uniform(8.0, 20.0))
            setback = float(rng.uniform(0.0, 1.5)) * -facing
            t = facades[int(rng.integers(len(facades)))]
            q.append(_quad((x_f + setback, h, z), (0, 0, w), (0, -h, 0), t,
                           0.95 if facing > 0 else 0.8))
            z += w + (float(rng.uniform(3.0, 8.0)) if rng.random() < 0.3 else 0.0)
    q.append(_quad((-40, 0.0, ze), (80, 0, 0), (0, 0, 0.01), t_asph, 1.0))
    inst = first_inst
    clutter: list[int] = []
    # trees & poles along the curb, parked cars on the road edge
    z = float(rng.uniform(3.0, 6.0))
    while z < 70.0:
        x = hx - 0.5
        if rng.random() < 0.5:
            q += _box(x - 0.15, x + 0.15, 0.0, 2.4, z - 0.15, z + 0.15, t_bark, inst)
            cw = float(rng.uniform(1.0, 1.6))
            q += _box(x - cw, x + cw, 2.3, 2.3 + float(rng.uniform(2.0, 3.5)), z - cw, z + cw,
                      t_leaf, inst)
        else:
            q += _box(x - 0.06, x + 0.06, 0.0, float(rng.uniform(3.0, 5.0)), z - 0.06,
                      z + 0.06, t_pole, inst)
        clutter.append(inst)
        inst += 1
        z += float(rng.uniform(6.0, 12.0))
    z = float(rng.uniform(0.0, 8.0))
    while z < 80.0:
        x0 = hx + 0.3
        ln = float(rng.uniform(3.8, 4.6))
        t = car_tex[int(rng.integers(len(car_tex)))]
        q += _box(x0, x0 + 1.8, 0.2, 0.95, z, z + ln, t, inst)
        q += _box(x0 + 0.15, x0 + 1.65, 0.95, 1.45, z + 0.9, z + ln - 1.0, t_glass, inst)
        clutter.append(inst)
        inst += 1
        z += ln + float(rng.uniform(1.0, 8.0))
    # benches / bins on the sidewalk near the facade
    z = float(rng.uniform(4.0, 10.0))
    while z < 60.0:
        x0 = -hx + 0.2
        if rng.random() < 0.5:
            q += _box(x0, x0 + 0.5, 0.0, 0.45, z, z + 1.6, car_tex[0], inst)
        else:
            q += _box(x0, x0 + 0.5, 0.0, 0.9, z, z + 0.5, t_pole, inst)
        clutter.append(inst)
        inst += 1
        z += float(rng.uniform(6.0, 15.0))
    return _World(q, tex, clutter, cam_x=float(rng.uniform(-0.6, 0.6)),
                  cam_h=float(rng.uniform(1.3, 1.55)), sky=True,
                  x_limits=(-hx + 0.9, hx - 0.4), ambient_far=200.0)


# --------------------------------------------------------------------------------------------
# Pedestrians
# --------------------------------------------------------------------------------------------

def _new_person(rng: np.random.Generator, inst: int, world: _World, cam_z: float,
                dist: float, cam_x: float) -> _Person:
    xl, xh = world.x_limits
    r = rng.random()
    if r < 0.45:
        heading = 0.0          # away from the camera (same direction as the push)
    elif r < 0.85:
        heading = math.pi      # towards the camera
    else:
        heading = math.pi / 2 if rng.random() < 0.5 else -math.pi / 2  # crossing
    heading += float(rng.normal(0.0, 0.12))
    # lateral position: spread, but inside the field of view at that distance
    half_fov = 0.8 * dist * 640.0 / 700.0
    x = float(np.clip(cam_x + rng.uniform(-half_fov, half_fov), xl, xh))
    if abs(math.sin(heading)) > 0.7:   # crossers start near a side
        x = xl if math.sin(heading) > 0 else xh
    return _Person(
        inst=inst, x=x, z=cam_z + dist, heading=heading, speed=float(rng.uniform(0.9, 1.5)),
        height=float(rng.uniform(1.6, 1.9)), phase=float(rng.uniform(0, 2 * math.pi)),
        shirt=_pick(rng, _SHIRTS), trousers=_pick(rng, _TROUSERS), skin=_pick(rng, _SKINS),
        hair=_pick(rng, _HAIRS), shoes=_pick(rng, [(25, 25, 25), (60, 60, 70), (200, 200, 205)]),
        bulk=float(rng.uniform(0.9, 1.15)),
    )


# Body-part labels of the sprite (index into the per-person colour LUT).
_P_SKIN, _P_HAIR, _P_SHIRT, _P_SLEEVE_B, _P_TROUS, _P_TROUS_B, _P_SHOE = 1, 2, 3, 4, 5, 6, 7


def _capsule(img: np.ndarray, p0, p1, r0: float, r1: float, val: int) -> None:
    """Filled tapered capsule between pixel points p0 and p1 (radii r0, r1), subpixel."""
    sh = 4
    k = float(1 << sh)
    p0 = np.asarray(p0, np.float64)
    p1 = np.asarray(p1, np.float64)
    d = p1 - p0
    n = np.linalg.norm(d)
    if n > 1e-6:
        nrm = np.array([-d[1], d[0]]) / n
        poly = np.array([p0 + nrm * r0, p1 + nrm * r1, p1 - nrm * r1, p0 - nrm * r0])
        cv2.fillConvexPoly(img, np.round(poly * k).astype(np.int32), val, cv2.LINE_8, sh)
    for p, r in ((p0, r0), (p1, r1)):
        cv2.circle(img, (round(p[0] * k), round(p[1] * k)), max(1, round(r * k)), val, -1,
                   cv2.LINE_8, sh)


def _draw_person(p: _Person, s: float, view_dir: float) -> tuple[np.ndarray, int, int]:
    """Rasterise a pedestrian's part-label sprite.

    Parameters
    ----------
    p : _Person
    s : float
        Pixels per metre at the person's depth (``fx / Z``).
    view_dir : float
        Heading of the camera->person ray (radians, same convention as ``p.heading``).

    Returns
    -------
    labels : ndarray (h, w) uint8
        Part labels (0 = empty).
    ox, oy : int
        Pixel of the feet centre inside the sprite.
    """
    H = p.height
    rel = p.heading - view_dir
    front = abs(math.cos(rel))          # 1 = seen from the front / back
    side = math.sqrt(max(0.0, 1.0 - front * front))
    facing_right = math.sin(rel) > 0
    w_px = int(math.ceil(1.3 * s)) + 4
    h_px = int(math.ceil((H + 0.12) * s)) + 4
    ox, oy = w_px // 2, h_px - 2 - int(0.03 * s)
    lab = np.zeros((h_px, w_px), np.uint8)
    sgn = 1.0 if facing_right else -1.0

    def px(x: float, y: float) -> tuple[float, float]:
        return (ox + x * s, oy - y * s)

    bk = p.bulk
    ph = p.phase
    sw = math.sin(ph)
    # legs --------------------------------------------------------------------------------
    hip_y = 0.52 * H
    thigh = 0.245 * H
    shin = 0.245 * H
    hip_dx = (0.085 * front + 0.03) * bk
    stride = math.radians(22.0) * side + math.radians(6.0) * front
    legs = []
    for k, sgn_leg in enumerate((1.0, -1.0)):
        a_thigh = sgn_leg * stride * sw                       # forward swing > 0
        knee_bend = math.radians(6.0) + math.radians(28.0) * max(0.0, -sgn_leg * math.cos(ph))
        a_shin = a_thigh - knee_bend * side - 0.4 * knee_bend * front * 0.0
        hx = (hip_dx if k == 0 else -hip_dx)
        if side > 0.5:
            hx *= front + 0.2
        # in image space a forward swing moves the foot towards the walking direction
        kx = hx + sgn * thigh * math.sin(a_thigh) * side + 0.01 * np.sign(hx) * front
        ky = hip_y - thigh * math.cos(a_thigh)
        lift = 0.05 * H * max(0.0, -sgn_leg * math.cos(ph)) * front   # front view: lifted leg
        fx_ = kx + sgn * shin * math.sin(a_shin) * side + 0.02 * np.sign(hx) * front
        fy_ = max(0.0, ky - shin * math.cos(a_shin) + lift)
        ky += lift
        legs.append((a_thigh, hx, kx, ky, fx_, fy_))
    # draw the back leg first (smaller forward swing in side view)
    order = sorted(range(2), key=lambda i: legs[i][0] * (1 if side > 0.5 else 0))
    for rank, i in enumerate(order):
        _, hx, kx, ky, fx_, fy_ = legs[i]
        val = _P_TROUS_B if (rank == 0 and side > 0.5) else _P_TROUS
        _capsule(lab, px(hx, hip_y), px(kx, ky), 0.075 * bk * s, 0.06 * bk * s, val)
        _capsule(lab, px(kx, ky), px(fx_, fy_ + 0.05), 0.058 * bk * s, 0.045 * bk * s, val)
        toe = sgn * 0.13 * side
        _capsule(lab, px(fx_ - toe * 0.2, fy_ + 0.035), px(fx_ + toe, fy_ + 0.03),
                 0.04 * s, 0.035 * s, _P_SHOE)
    # pelvis
    pw = (0.17 * front + 0.12 * side) * bk
    pelvis = np.array([px(-pw, hip_y + 0.08), px(pw, hip_y + 0.08), px(pw * 0.9, hip_y - 0.06),
                       px(-pw * 0.9, hip_y - 0.06)])
    cv2.fillConvexPoly(lab, np.round(pelvis * 16).astype(np.int32), _P_TROUS, cv2.LINE_8, 4)
    # arms (back arm before the torso) ----------------------------------------------------
    sh_y = H - 0.25 * (H / 1.75)
    sh_half = (0.2 * front + 0.11 * side) * bk
    upper, fore = 0.19 * H, 0.16 * H
    arm_amp = math.radians(22.0) * side + math.radians(7.0) * front
    arms = []
    for k, sgn_arm in enumerate((1.0, -1.0)):
        a_up = -sgn_arm * arm_amp * sw      # opposite to the leg on the same side
        sx_ = (sh_half - 0.02) * (1 if k == 0 else -1)
        if side > 0.5:
            sx_ *= front + 0.25
        out = math.radians(5.0) * front * (1 if k == 0 else -1)
        ex = sx_ + sgn * upper * math.sin(a_up) * side + upper * math.sin(out)
        ey = sh_y - upper * math.cos(a_up)
        a_fore = a_up + math.radians(15.0 + 15.0 * max(0.0, math.sin(a_up)))
        hx_ = ex + sgn * fore * math.sin(a_fore) * side + fore * math.sin(out) * 1.2
        hy_ = ey - fore * math.cos(a_fore)
        arms.append((a_up, sx_, ex, ey, hx_, hy_))
    order = sorted(range(2), key=lambda i: arms[i][0] * (1 if side > 0.5 else 0))
    back_arm = order[0] if side > 0.5 else None

    def draw_arm(i: int, val: int) -> None:
        _, sx_, ex, ey, hx_, hy_ = arms[i]
        _capsule(lab, px(sx_, sh_y - 0.02), px(ex, ey), 0.05 * bk * s, 0.045 * bk * s, val)
        _capsule(lab, px(ex, ey), px(hx_, hy_), 0.043 * bk * s, 0.036 * bk * s, val)
        _capsule(lab, px(hx_, hy_), px(hx_, hy_ - 0.06), 0.04 * s, 0.035 * s, _P_SKIN)

    if back_arm is not None:
        draw_arm(back_arm, _P_SLEEVE_B)
    # torso --------------------------------------------------------------------------------
    wa = (0.155 * front + 0.11 * side) * bk
    chest = (0.19 * front + 0.12 * side) * bk
    torso = np.array([
        px(-sh_half + 0.02, sh_y + 0.035), px(-sh_half * 0.55, sh_y + 0.07),
        px(sh_half * 0.55, sh_y + 0.07), px(sh_half - 0.02, sh_y + 0.035),
        px(sh_half, sh_y - 0.04), px(chest, sh_y - 0.2), px(wa, hip_y + 0.2),
        px(pw * 1.02, hip_y + 0.06), px(-pw * 1.02, hip_y + 0.06), px(-wa, hip_y + 0.2),
        px(-chest, sh_y - 0.2), px(-sh_half, sh_y - 0.04),
    ])
    hull = cv2.convexHull(np.round(torso * 16).astype(np.int32))
    cv2.fillConvexPoly(lab, hull, _P_SHIRT, cv2.LINE_8, 4)
    for i in range(2):
        if i != back_arm:
            draw_arm(i, _P_SHIRT)
    # neck and head ------------------------------------------------------------------------
    head_r_y = 0.115 * (H / 1.75)
    head_r_x = 0.078 * (H / 1.75) * (1.0 + 0.08 * side)
    head_cy = H - head_r_y
    _capsule(lab, px(0, sh_y + 0.02), px(0.01 * sgn * side, head_cy - 0.06), 0.045 * s,
             0.045 * s, _P_SKIN)
    hc = px(0.015 * sgn * side, head_cy)
    cv2.ellipse(lab, (round(hc[0] * 16), round(hc[1] * 16)),
                (max(1, round(head_r_x * s * 16)), max(1, round(head_r_y * s * 16))), 0, 0,
                360, _P_SKIN, -1, cv2.LINE_8, 4)
    # hair: top of the head (and the whole back of the head when walking away)
    away = math.cos(rel) > 0.5
    hair_c = px(0.015 * sgn * side - 0.02 * sgn * side, head_cy + 0.02)
    ang0 = 180 if not away else 0
    cv2.ellipse(lab, (round(hair_c[0] * 16), round(hair_c[1] * 16)),
                (max(1, round(head_r_x * 1.06 * s * 16)), max(1, round(head_r_y * 1.0 * s * 16))),
                0, ang0, 360, _P_HAIR, -1, cv2.LINE_8, 4)
    return lab, ox, oy


def _person_lut(p: _Person) -> np.ndarray:
    lut = np.zeros((8, 3), np.float32)
    lut[_P_SKIN] = p.skin
    lut[_P_HAIR] = p.hair
    lut[_P_SHIRT] = p.shirt
    lut[_P_SLEEVE_B] = np.array(p.shirt) * 0.75
    lut[_P_TROUS] = p.trousers
    lut[_P_TROUS_B] = np.array(p.trousers) * 0.75
    lut[_P_SHOE] = p.shoes
    return lut


# --------------------------------------------------------------------------------------------
# Renderer
# --------------------------------------------------------------------------------------------

class _Renderer:
    def __init__(self, cam: SynthCamera) -> None:
        self.cam = cam
        H, W = cam.height, cam.width
        u = (np.arange(W, dtype=np.float32) - np.float32(cam.cx) + 0.5) / np.float32(cam.fx)
        v = (np.arange(H, dtype=np.float32) - np.float32(cam.cy) + 0.5) / np.float32(cam.fy)
        self.rcx = np.broadcast_to(u[None, :], (H, W))
        self.rcy = np.broadcast_to(v[:, None], (H, W))
        self.rnorm = np.sqrt(1.0 + self.rcx ** 2 + self.rcy ** 2).astype(np.float32)

    def render(self, world: _World, people: list[_Person], cam_pos: np.ndarray, yaw: float,
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[int, int],
                          dict[int, tuple[int, int, int, int]], dict[int, float]]:
        cam = self.cam
        H, W = cam.height, cam.width
        cy_, sy_ = math.cos(yaw), math.sin(yaw)
        # world ray directions for the camera-frame rays (x_c, y_c, 1)
        rwx = (cy_ * self.rcx + sy_).astype(np.float32)
        rwy = -self.rcy
        rwz = (-sy_ * self.rcx + cy_).astype(np.float32)
        zbuf = np.full((H, W), np.inf, np.float32)
        qidx = np.full((H, W), -1, np.int16)
        tu = np.zeros((H, W), np.float32)
        tv = np.zeros((H, W), np.float32)
        cosang = np.ones((H, W), np.float32)
        inst = np.zeros((H, W), np.uint16)
        R = np.array([[cy_, 0.0, -sy_], [0.0, -1.0, 0.0], [sy_, 0.0, cy_]])  # world->cam
        amodal: dict[int, float] = {}   # projected (unclipped) area per clutter instance, px

        for qi, qd in enumerate(world.quads):
            if qd.normal is not None and float(np.dot(qd.normal, cam_pos - qd.origin)) <= 0.0:
                continue
            box = self._screen_box(qd, cam_pos, R)
            if box is None:
                continue
            x0, x1, y0, y1, area = box
            if qd.inst and qd.one_sided:   # front faces of a convex box tile its silhouette
                amodal[qd.inst] = amodal.get(qd.inst, 0.0) + area
            n = np.cross(qd.a, qd.b)
            rx, ry, rz = rwx[y0:y1, x0:x1], rwy[y0:y1, x0:x1], rwz[y0:y1, x0:x1]
            den = np.float32(n[0]) * rx
            if n[1] != 0.0:
                den += np.float32(n[1]) * ry
            if n[2] != 0.0:
                den += np.float32(n[2]) * rz
            num = float(np.dot(n, qd.origin - cam_pos))
            with np.errstate(divide='ignore', invalid='ignore'):
                t = np.float32(num) / den
            zb = zbuf[y0:y1, x0:x1]
            ok = (t > _NEAR_M) & (t < zb)
            if not ok.any():
                continue
            co = (cam_pos - qd.origin).astype(np.float32)
            uu = self._dot_axis(qd.a, co, t, rx, ry, rz)
            ok &= (uu >= 0) & (uu <= qd.la)
            vv = self._dot_axis(qd.b, co, t, rx, ry, rz)
            ok &= (vv >= 0) & (vv <= qd.lb)
            np.copyto(zb, t, where=ok)
            np.copyto(qidx[y0:y1, x0:x1], np.int16(qi), where=ok)
            np.copyto(tu[y0:y1, x0:x1], uu, where=ok)
            np.copyto(tv[y0:y1, x0:x1], vv, where=ok)
            np.copyto(cosang[y0:y1, x0:x1], np.abs(den), where=ok)
            if qd.inst:
                np.copyto(inst[y0:y1, x0:x1], np.uint16(qd.inst), where=ok)

        color = self._shade(world, qidx, tu, tv, zbuf, cosang)
        # pedestrians (billboards facing the camera, z-tested against the scene and each other)
        total: dict[int, int] = {}
        bboxes: dict[int, tuple[int, int, int, int]] = {}
        dists: dict[int, float] = {}
        order = []
        for p in people:
            d = np.array([p.x, 0.0, p.z]) - cam_pos
            pc = R @ d
            order.append((pc[2], p, pc))
        order.sort(key=lambda e: -e[0])
        for zc, p, pc in order:
            if not 2.0 <= zc <= 20.0:   # pedestrians exist only at 2-20 m (GT contract)
                continue
            s = cam.fx / zc
            view_dir = math.atan2(p.x - cam_pos[0], p.z - cam_pos[2])
            lab, ox, oy = _draw_person(p, s, view_dir)
            u_f = cam.cx + cam.fx * pc[0] / zc
            v_f = cam.cy + cam.fy * pc[1] / zc
            X0 = int(round(u_f)) - ox
            Y0 = int(round(v_f)) - oy
            hh, ww = lab.shape
            xa, xb = max(0, X0), min(W, X0 + ww)
            ya, yb = max(0, Y0), min(H, Y0 + hh)
            if xa >= xb or ya >= yb:
                continue
            m_full = lab > 0
            cnt = int(m_full.sum())
            rows = np.flatnonzero(m_full.any(axis=1))
            colsnz = np.flatnonzero(m_full.any(axis=0))
            bx0, bx1 = X0 + colsnz[0], X0 + colsnz[-1] + 1
            by0, by1 = Y0 + rows[0], Y0 + rows[-1] + 1
            bx0, by0 = max(0, bx0), max(0, by0)
            bx1, by1 = min(W, bx1), min(H, by1)
            if bx1 <= bx0 or by1 <= by0:
                continue
            sub = lab[ya - Y0:yb - Y0, xa - X0:xb - X0]
            m = sub > 0
            # rounded body: nearer in the middle of the silhouette
            xs = (np.arange(xa, xb, dtype=np.float32) - np.float32(u_f)) / np.float32(s)
            bulge = np.float32(0.12) * np.sqrt(np.clip(1.0 - (xs / 0.3) ** 2, 0.0, 1.0))
            dep = np.broadcast_to(np.float32(zc) - bulge[None, :], m.shape)
            zb = zbuf[ya:yb, xa:xb]
            vis = m & (dep < zb)
            lut = _person_lut(p)
            col = lut[sub]
            # cylindrical shading across the body + light from above
            shade_x = 0.72 + 0.34 * np.cos(np.clip(xs / 0.32, -1.0, 1.0) * (math.pi / 2))
            yy = (np.arange(ya, yb, dtype=np.float32) - np.float32(v_f)) / np.float32(-s)
            shade_y = 0.88 + 0.14 * np.clip(yy / p.height, 0.0, 1.0)
            col *= (shade_x[None, :] * shade_y[:, None])[..., None]
            cblk = color[ya:yb, xa:xb]
            cblk[vis] = col[vis]
            zb[vis] = dep[vis]
            inst[ya:yb, xa:xb][vis] = p.inst
            total[p.inst] = cnt
            bboxes[p.inst] = (int(bx0), int(by0), int(bx1 - bx0), int(by1 - by0))
            dists[p.inst] = float(zc)
        total.update({k: max(1, round(v)) for k, v in amodal.items()})
        return color, zbuf, inst, total, bboxes, dists

    def _screen_box(self, qd: _Quad, cam_pos: np.ndarray, R: np.ndarray):
        cam = self.cam
        pc = (R @ (qd.corners() - cam_pos).T).T   # (4, 3)
        # clip the polygon against the near plane (Sutherland-Hodgman, one plane)
        zn = _NEAR_M
        pts = []
        for i in range(4):
            a, b = pc[i], pc[(i + 1) % 4]
            ina, inb = a[2] >= zn, b[2] >= zn
            if ina:
                pts.append(a)
            if ina != inb:
                t = (zn - a[2]) / (b[2] - a[2])
                pts.append(a + t * (b - a))
        if not pts:
            return None
        p = np.array(pts)
        u = cam.cx + cam.fx * p[:, 0] / p[:, 2]
        v = cam.cy + cam.fy * p[:, 1] / p[:, 2]
        x0 = max(0, int(math.floor(u.min())) - 1)
        x1 = min(cam.width, int(math.ceil(u.max())) + 2)
        y0 = max(0, int(math.floor(v.min())) - 1)
        y1 = min(cam.height, int(math.ceil(v.max())) + 2)
        if x0 >= x1 or y0 >= y1:
            return None
        area = 0.5 * abs(float(np.dot(u, np.roll(v, -1)) - np.dot(v, np.roll(u, -1))))
        return x0, x1, y0, y1, area

    @staticmethod
    def _dot_axis(ax: np.ndarray, co: np.ndarray, t: np.ndarray, rx, ry, rz) -> np.ndarray:
        """``(C - O + t r) . ax`` for a unit axis ``ax`` (skipping zero components)."""
        out = np.full(t.shape, np.float32(float(np.dot(co, ax))), np.float32)
        for c, r in ((ax[0], rx), (ax[1], ry), (ax[2], rz)):
            if c != 0.0:
                out += np.float32(c) * t * r
        return out

    def _shade(self, world: _World, qidx, tu, tv, zbuf, cosang) -> np.ndarray:
        cam = self.cam
        H, W = cam.height, cam.width
        color = np.empty((H, W, 3), np.float32)
        if world.sky:
            v = np.linspace(0.0, 1.0, H, dtype=np.float32)[:, None]
            sky = (np.array([235, 200, 170], np.float32) * (1 - v)
                   + np.array([250, 235, 220], np.float32) * v)
            color[:] = sky[:, None, :]
        else:
            color[:] = 20.0
        nq = len(world.quads)
        ppm_q = np.array([world.textures[q.tex].ppm for q in world.quads] + [1.0], np.float32)
        tex_q = np.array([q.tex for q in world.quads] + [-1], np.int16)
        shade_q = np.array([q.shade for q in world.quads] + [0.0], np.float32)
        qi = np.where(qidx >= 0, qidx, np.int16(nq))
        # texel footprint -> mip level (|r| / |n.r| for grazing angles, r has z_c = 1)
        zf = np.where(np.isfinite(zbuf), zbuf, np.float32(1.0))
        foot = ppm_q[qi] * zf * (self.rnorm ** 2) / (np.float32(cam.fx) *
                                                     np.maximum(cosang, np.float32(0.05)))
        lev = np.clip(np.floor(np.log2(np.maximum(foot, 1.0)) + 0.8), 0, _MIP_LEVELS - 1)
        key = (tex_q[qi] * np.int16(_MIP_LEVELS) + lev.astype(np.int16)).ravel()
        key[qi.ravel() == nq] = -1
        order = np.argsort(key, kind='stable')
        ks = key[order]
        first = int(np.searchsorted(ks, 0))
        order, ks = order[first:], ks[first:]
        if len(ks) == 0:
            return color
        bounds = np.flatnonzero(np.diff(ks)) + 1
        starts = np.concatenate([[0], bounds])
        ends = np.concatenate([bounds, [len(ks)]])
        tuf, tvf = tu.ravel(), tv.ravel()
        cflat = color.reshape(-1, 3)
        light = (shade_q[qi] * (np.float32(0.6) + np.float32(0.4) * np.exp(
            -zf / np.float32(world.ambient_far)))).ravel()
        for s0, s1 in zip(starts.tolist(), ends.tolist(), strict=True):
            idx = order[s0:s1]
            k = int(ks[s0])
            tx = world.textures[k // _MIP_LEVELS]
            img = tx.levels[k % _MIP_LEVELS]
            mx = tuf[idx] * np.float32(tx.ppm)
            my = tvf[idx] * np.float32(tx.ppm)
            if tx.tiled:
                mx = np.mod(mx, np.float32(tx.w))
                my = np.mod(my, np.float32(tx.h))
                border = cv2.BORDER_WRAP
            else:
                border = cv2.BORDER_REPLICATE
            cflat[idx] = _remap_list(img, mx, my, border) * light[idx, None]
        return color


def _remap_list(img: np.ndarray, mx: np.ndarray, my: np.ndarray, border: int) -> np.ndarray:
    """Bilinear samples of ``img`` at the point list (mx, my) -> (N, 3) float32."""
    n = mx.size
    cols = 2048
    rows = -(-n // cols)
    pad = rows * cols - n
    mxx = np.concatenate([mx, np.zeros(pad, np.float32)]).reshape(rows, cols)
    myy = np.concatenate([my, np.zeros(pad, np.float32)]).reshape(rows, cols)
    smp = cv2.remap(img, mxx, myy, cv2.INTER_LINEAR, borderMode=border)
    return smp.reshape(-1, 3)[:n]


# --------------------------------------------------------------------------------------------
# Sensor models
# --------------------------------------------------------------------------------------------

def _stereo_depth(rng: np.random.Generator, cam: SynthCamera, z_true: np.ndarray,
                  gray: np.ndarray, max_range: float) -> np.ndarray:
    """ZED-like depth from the ideal z-buffer: disparity noise/quantisation and holes."""
    H, W = z_true.shape
    fb = np.float32(cam.fx * cam.baseline_m)
    finite = np.isfinite(z_true)
    with np.errstate(divide='ignore'):
        disp = np.where(finite, fb / z_true, np.float32(0.0)).astype(np.float32)
    # occlusion shadows: left-image pixels whose right-image position falls at/after that of a
    # nearer pixel to their right (ordering violated -> not visible in the right camera)
    xr = np.arange(W, dtype=np.float32)[None, :] - disp
    xr[~finite] = np.float32(np.inf)
    suf = np.minimum.accumulate(xr[:, ::-1], axis=1)[:, ::-1]
    suf_excl = np.empty_like(suf)
    suf_excl[:, :-1] = suf[:, 1:]
    suf_excl[:, -1] = np.inf
    occl = (xr > suf_excl + np.float32(0.25)) | (xr < 0)
    # spatially correlated disparity noise (block matching), std constant in disparity
    sh, sw = max(2, H // 4), max(2, W // 4)
    nlow = rng.standard_normal((sh, sw), dtype=np.float32)
    noise = cv2.resize(nlow, (W, H), interpolation=cv2.INTER_LINEAR) * np.float32(
        _SIGMA_DISP_PX * 1.6)
    dn = disp + noise
    dn = np.round(dn / np.float32(_DISP_STEP_PX)) * np.float32(_DISP_STEP_PX)
    with np.errstate(divide='ignore', invalid='ignore'):
        z = fb / dn
    bad = ~finite | occl | (dn <= 0) | ~(z > _NEAR_M) | (z > max_range)
    # textureless areas: low local gradient energy (computed at quarter resolution)
    small = cv2.resize(gray, (sw, sh), interpolation=cv2.INTER_AREA)
    gx = cv2.Sobel(small, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(small, cv2.CV_32F, 0, 1, ksize=3)
    energy = cv2.boxFilter(np.abs(gx) + np.abs(gy), -1, (5, 5))
    low = (energy < 2.0).astype(np.uint8)
    low = cv2.resize(low, (W, H), interpolation=cv2.INTER_NEAREST).astype(bool)
    bad |= low
    # speckle: small holes
    n_sp = int(rng.integers(H * W // 8000, H * W // 3000 + 2))
    ys = rng.integers(0, H, n_sp)
    xs = rng.integers(0, W, n_sp)
    r = max(1, W // 640)
    for y, x in zip(ys.tolist(), xs.tolist(), strict=True):
        bad[max(0, y - r):y + r, max(0, x - r):x + r] = True
    z = np.round(z * np.float32(1000.0)) / np.float32(1000.0)
    z = z.astype(np.float32)
    z[bad] = np.nan
    z[~(z > 0)] = np.nan
    return z


def _sensor_noise(rng: np.random.Generator, img: np.ndarray, share: float) -> np.ndarray:
    """Mild sparse +-1 grey-level sensor noise on a ``share`` of the samples.

    Dense Gaussian noise would triple the compressed size of the bags; this keeps the image
    from being unnaturally clean at a fraction of the cost.
    """
    k = int(round(share * 128))
    if k <= 0:
        return img
    r = rng.integers(0, 256, img.shape, dtype=np.uint8)
    out = img.astype(np.int16)
    out += (r < k).astype(np.int16)
    out -= (r >= 256 - k).astype(np.int16)
    return np.clip(out, 0, 255).astype(np.uint8)


def _motion_blur(img: np.ndarray, length_px: float) -> np.ndarray:
    if length_px < 0.3:
        return img
    n = int(math.ceil(length_px)) | 1
    k = np.ones(n, np.float32)
    excess = (n - length_px) / 2.0
    k[0] -= excess
    k[-1] -= excess
    k = np.clip(k, 0.0, 1.0)
    k /= k.sum()
    return cv2.filter2D(img, -1, k[None, :], borderType=cv2.BORDER_REFLECT)


# --------------------------------------------------------------------------------------------
# Public API
# --------------------------------------------------------------------------------------------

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
    people = [_new_person(rng, i + 1, world, cam_z0, float(d), world.cam_x)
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
        # --- ground truth ---
        counts = np.bincount(inst.ravel(), minlength=first_clutter + len(world.clutter_ids) + 1)
        objects: list[SynthObject] = []
        for p in people:
            if p.inst not in bboxes:
                continue
            dz = pdist[p.inst]
            vis = int(counts[p.inst])
            if vis == 0 or not 2.0 <= dz <= 20.0:
                continue
            objects.append(SynthObject(p.inst, 'person', bboxes[p.inst], dz,
                                       min(1.0, vis / max(1, total[p.inst]))))
        if any(counts[first_clutter:] > 0):
            objects += _clutter_objects(inst, counts, world, zbuf, total)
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
                people[k] = _new_person(rng, p.inst, world, cam_z, float(rng.uniform(9.0, 16.0)),
                                        world.cam_x)


def _clutter_objects(inst: np.ndarray, counts: np.ndarray, world: _World, zbuf: np.ndarray,
                     total: dict[int, int]) -> list[SynthObject]:
    out: list[SynthObject] = []
    slices = ndimage.find_objects(inst)
    for c in world.clutter_ids:
        if c > len(slices) or counts[c] == 0 or slices[c - 1] is None:
            continue
        sy, sx = slices[c - 1]
        m = inst[sy, sx] == c
        zmed = float(np.median(zbuf[sy, sx][m]))
        out.append(SynthObject(c, 'clutter', (int(sx.start), int(sy.start),
                                              int(sx.stop - sx.start), int(sy.stop - sy.start)),
                               zmed, min(1.0, float(counts[c]) / total.get(c, 1))))
    return out
