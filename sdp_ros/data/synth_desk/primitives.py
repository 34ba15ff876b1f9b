"""Ray-castable primitives of the desk objects.

:class:`Box` and :class:`Cylinder` give the nearest hit of a bundle of rays and the normal and
linear albedo there (painted by a :data:`PatternFn`); a :class:`DeskObject` is one object
instance made of primitives.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import math

import numpy as np

_EPS = 1e-6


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
