"""Tileable procedural textures of the ZED scenes, mip-mapped by pre-blurring.

Paint, floor / ceiling tiles, wood grain and brushed metal, foliage, posters and building
facades, each a :class:`_Texture` in BGR with its pixels-per-metre scale.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

_MIP_LEVELS = 5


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
