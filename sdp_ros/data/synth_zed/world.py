"""Scene layout of the ZED sequences: the corridor and the street as textured quads and boxes.

World frame: X right, Y up, Z forward (the direction the camera is pushed), metres, ground at
``Y = 0``. Clutter (bins, plants, benches, cabinets, trolleys / trees, poles, parked cars) gets
instance ids of its own.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sdp_ros.data.synth_zed.people import _SHIRTS, _pick
from sdp_ros.data.synth_zed.textures import (
    _tex_facade,
    _tex_grain,
    _tex_leaves,
    _tex_paint,
    _tex_poster,
    _tex_tiles,
    _Texture,
)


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
class _World:
    quads: list[_Quad]
    textures: list[_Texture]
    clutter_ids: list[int]
    cam_x: float
    cam_h: float
    sky: bool
    x_limits: tuple[float, float]   # where pedestrians may walk
    ambient_far: float               # depth fall-off of illumination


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
