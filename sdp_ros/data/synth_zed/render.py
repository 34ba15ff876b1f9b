"""Z-buffered rendering of one ZED frame: textured quads, then the pedestrian billboards.

:class:`_Renderer` ray-casts the world's quads (one plane intersection per quad over its screen
box), shades them from the mip level that matches the texel footprint, and composites the
pedestrian sprites z-tested against the scene and each other.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

from sdp_ros.data.synth_common import SynthCamera
from sdp_ros.data.synth_zed.people import _draw_person, _Person, _person_lut
from sdp_ros.data.synth_zed.sensor import _NEAR_M
from sdp_ros.data.synth_zed.textures import _MIP_LEVELS
from sdp_ros.data.synth_zed.world import _Quad, _World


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
