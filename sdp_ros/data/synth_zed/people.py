"""Pedestrians of the ZED scenes: appearance, spawning and the articulated 2.5D sprite.

A :class:`_Person` walks on the ground plane; :func:`_draw_person` rasterises its body-part
labels (head, neck, shoulders, torso, swinging arms, striding legs) for the current gait phase
and viewing direction, :func:`_person_lut` colours them.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import cv2
import numpy as np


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


def _new_person(rng: np.random.Generator, inst: int, x_limits: tuple[float, float],
                cam_z: float, dist: float, cam_x: float) -> _Person:
    """A new pedestrian ``dist`` metres ahead of the camera, walking inside ``x_limits``."""
    xl, xh = x_limits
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
