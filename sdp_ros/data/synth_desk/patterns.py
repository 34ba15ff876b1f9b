"""Colours, albedo patterns of the desk objects and textures of the static surfaces.

Colours are sRGB-ish in 0..1 on input and linear albedo on output (:func:`_lin`). The object
patterns map primitive-local coordinates and face ids to albedo (see
:data:`~sdp_ros.data.synth_desk.primitives.PatternFn`); the table, wall and floor textures are
seeded images that :mod:`~sdp_ros.data.synth_desk.layout` packs into the layout's atlas.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

from sdp_ros.data.synth_desk.primitives import PatternFn
from sdp_ros.data.synth_desk.scene import (
    _KIND_FLOOR,
    _KIND_TABLE,
    _KIND_WALL,
    _TEX_RES,
    FLOOR_Z,
    TABLE_X,
    TABLE_Y,
)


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


def _jitter(rng: np.random.Generator, rgb: tuple[float, float, float], amount: float = 0.03
            ) -> np.ndarray:
    return _lin(np.asarray(rgb) + rng.uniform(-amount, amount, 3))


# ----------------------------------------------------------------------------------------------
# static-surface textures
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
