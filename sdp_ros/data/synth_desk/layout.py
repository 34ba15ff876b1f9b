"""Seeded desk layouts: the table objects, the occluding hand and the texture atlas.

:func:`make_layout` places a notebook, two books, a cup, a carton and a bottle on the table
without overlap; :func:`make_occluder` builds the forearm and hand of the occlusion sequence.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math

import cv2
import numpy as np

from sdp_ros.data.synth_desk.patterns import (
    _book_pattern,
    _bottle_pattern,
    _box_pattern,
    _cup_pattern,
    _floor_texture,
    _jitter,
    _laptop_base_pattern,
    _laptop_screen_pattern,
    _lin,
    _solid,
    _wall_texture,
    _wood_texture,
)
from sdp_ros.data.synth_desk.primitives import Box, Cylinder, DeskObject, Primitive
from sdp_ros.data.synth_desk.scene import (
    _KIND_FLOOR,
    _KIND_TABLE,
    _KIND_WALL,
    FLOOR_Z,
    TABLE_X,
    TABLE_Y,
)


@dataclass
class DeskLayout:
    """A seeded desk: table objects (salient), textures of the static surfaces."""

    objects: list[DeskObject]
    atlas: np.ndarray                         # (Ha, Wa, 3) float32 linear albedo, all surfaces
    atlas_rows: dict[int, tuple[int, int, int, float, float]] = field(default_factory=dict)
    # kind -> (row0, height, width, origin_u_m, origin_v_m)


def _rot_z(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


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
