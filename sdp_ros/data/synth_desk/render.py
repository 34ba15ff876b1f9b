"""Ray casting, shading and colour of one desk frame (:func:`render_rgbd_desk`).

A z-buffer over the static surfaces (table, wall, floor) and the objects gives exact instance
masks and metric depth; Lambertian lights with soft cast shadows and Blinn highlights give the
colour image; :mod:`~sdp_ros.data.synth_desk.stereo` turns the depth into the stereo disparity
and :mod:`~sdp_ros.data.synth_desk.ground_truth` lists the objects.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import cv2
import numpy as np

from sdp_ros.data.synth_common import SynthCamera, SynthObject
from sdp_ros.data.synth_desk.ground_truth import _frame_objects, _outside_pixels
from sdp_ros.data.synth_desk.layout import DeskLayout
from sdp_ros.data.synth_desk.primitives import DeskObject
from sdp_ros.data.synth_desk.scene import (
    _KIND_FLOOR,
    _KIND_NONE,
    _KIND_OBJECT,
    _KIND_TABLE,
    _KIND_WALL,
    _TEX_RES,
    BUMBLEBEE_CAMERA,
    FLOOR_Z,
    TABLE_X,
    TABLE_Y,
    WALL_Y,
    CameraPose,
)
from sdp_ros.data.synth_desk.stereo import DeskRenderConfig, _stereo_disparity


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


def _shade(objects: list[DeskObject], illumination: str, kind: np.ndarray, depth: np.ndarray,
           normal: np.ndarray, albedo: np.ndarray, spec: np.ndarray, D: np.ndarray,
           pose: CameraPose) -> np.ndarray:
    """Linear RGB (float32, clipped to [0, 1]) of the z-buffered frame: ambient + lights with
    soft cast shadows on the table and floor, a window fall-off and Blinn highlights."""
    H, W = kind.shape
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
    return lin


def render_rgbd_desk(layout: DeskLayout, pose: CameraPose, illumination: str = 'bright',
                     seed: int | list[int] = 0, camera: SynthCamera = BUMBLEBEE_CAMERA,
                     extra_objects: list[DeskObject] | None = None,
                     config: DeskRenderConfig | None = None) -> DeskRender:
    """Ray-cast one stereo RGB-D frame of a desk layout.

    Parameters
    ----------
    layout : DeskLayout
        Scene from :func:`~sdp_ros.data.synth_desk.layout.make_layout`.
    pose : CameraPose
        Left camera pose (:func:`~sdp_ros.data.synth_desk.scene.camera_pose`).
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

    lin = _shade(objects, illumination, kind, depth, normal, albedo, spec, D, pose)
    # ---- colour: sRGB, optional sensor noise, 8 bit BGR --------------------------------------
    srgb = cv2.pow(lin, 1.0 / 2.2) * np.float32(255.0)
    if cfg.colour_noise_sigma > 0:
        srgb += rng.normal(0.0, cfg.colour_noise_sigma, (H, W, 1)).astype(np.float32)
    np.rint(srgb, out=srgb)
    np.minimum(srgb, np.float32(255.0), out=srgb)
    np.maximum(srgb, np.float32(0.0), out=srgb)
    rgb = srgb.astype(np.uint8)
    color_bgr = np.ascontiguousarray(rgb[..., ::-1])
    disp, depth_m, holes = _stereo_disparity(color_bgr, depth, camera, rng, cfg)
    salient, out_objects = _frame_objects(objects, amodal, inst, pose)
    return DeskRender(color_bgr=color_bgr, depth_true_m=depth.astype(np.float32),
                      disparity_px=disp, depth_m=depth_m, instance_mask=inst,
                      salient_mask=salient, objects=out_objects, holes=holes)
