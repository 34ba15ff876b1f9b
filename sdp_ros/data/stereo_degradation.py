"""Make Kinect-style depth look like stereo depth, with a model fitted on a real stereo pair.

The real dev frames are almost all Kinect depth: dense, sharp at object edges, with fine
resolution. Depth from stereo (a Bumblebee, a ZED in its fast modes, the depth maps of RGB-D
salient-object sets computed from stereo) is coarse (a few dozen disparity levels), smoothed by
the matching window, fattened at foreground edges, and has holes clustered along depth edges,
in textureless areas and in the left band that the right camera does not see.
:func:`fit_stereo_degradation` measures these on a stereo pair with ground-truth disparity
(OpenCV's block matcher against the ground truth); :func:`degrade_depth` applies the measured
model to a depth map, and :func:`degrade_frames_folder` writes a degraded copy of a frames folder
(same format), so every evaluation command runs unchanged on "the same scenes seen by stereo".
Degraded sets test robustness; they are never used to choose defaults.

    python -m sdp_ros.data.stereo_degradation --fit ../shared/data/middlebury_aloe
    python -m sdp_ros.data.stereo_degradation --frames ../shared/data/mosd_dev \\
        --out out/degraded/mosd_dev_stereo
"""
from __future__ import annotations

import argparse
from dataclasses import asdict, dataclass
import hashlib
import json
from pathlib import Path
import shutil
import sys

import cv2
import numpy as np

__all__ = ['StereoDegradation', 'degrade_depth', 'degrade_frames_folder',
           'fit_stereo_degradation']


@dataclass(frozen=True)
class StereoDegradation:
    """Stereo depth model; lengths are shares of the image width so that it transfers across
    resolutions. Defaults: fitted on Middlebury 2006 "Aloe" (full size, OpenCV StereoBM, 224
    disparities, 15 px block), except ``levels`` (a property of baseline and range, see below).

    Attributes
    ----------
    levels : int
        Disparity levels between the frame's nearest and farthest depth (1st / 99th percentile):
        integer-pixel matching of a small-baseline camera at 640 px over a room-sized range
        gives a few dozen (32).
    smooth_frac : float
        Radius of the box filter that the matching window amounts to (block size / 2).
    fatten_frac : float
        Foreground fattening: background pixels this close to a depth edge take the foreground
        disparity (where the matcher's background pixels took the foreground value in more than
        half of the cases).
    edge_hole_p, far_hole_p : float
        Hole probability at a depth edge and far (> 40 px at full size) from one.
    edge_hole_decay_frac : float
        Decay length of the hole probability with the distance to the nearest depth edge.
    flat_hole_p : float
        Extra hole probability in textureless areas (grey-level std in the block -> 0).
    flat_texture : float
        Grey-level std (8-bit units) at which the textureless term has decayed to 1/e.
    band_frac : float
        Left band without matches (the right camera's field of view), share of the width.
    hole_blob_frac : float
        Size of the hole clusters (smoothing of the random field that places holes).
    edge_jump : float
        A disparity step larger than this share of the frame's disparity range is a depth edge.
    """

    levels: int = 32
    smooth_frac: float = 0.0055
    fatten_frac: float = 0.0016
    edge_hole_p: float = 0.65
    far_hole_p: float = 0.04
    edge_hole_decay_frac: float = 0.0187
    flat_hole_p: float = 0.24
    flat_texture: float = 4.0
    band_frac: float = 0.18
    hole_blob_frac: float = 0.004
    edge_jump: float = 0.02

    def __post_init__(self) -> None:
        if self.levels < 2:
            raise ValueError(f'levels must be >= 2, got {self.levels}')
        for name in ('edge_hole_p', 'far_hole_p', 'flat_hole_p'):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f'{name} must be in [0, 1]')
        for name in ('smooth_frac', 'fatten_frac', 'edge_hole_decay_frac', 'band_frac',
                     'hole_blob_frac', 'edge_jump'):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise ValueError(f'{name} must be in [0, 1)')
        if self.flat_texture <= 0:
            raise ValueError('flat_texture must be > 0')


def _local_std(gray: np.ndarray, k: int) -> np.ndarray:
    g = gray.astype(np.float32)
    return np.sqrt(np.maximum(cv2.blur(g * g, (k, k)) - cv2.blur(g, (k, k)) ** 2, 0.0))


def _edge_distance(disp: np.ndarray, jump: float) -> np.ndarray:
    """Distance (px) of every pixel to the nearest disparity step larger than ``jump``."""
    gx = np.abs(np.diff(disp, axis=1, prepend=disp[:, :1]))
    gy = np.abs(np.diff(disp, axis=0, prepend=disp[:1]))
    edge = (gx > jump) | (gy > jump)
    if not edge.any():
        return np.full(disp.shape, np.inf, np.float32)
    return cv2.distanceTransform((~edge).astype(np.uint8), cv2.DIST_L2, 5)


def hole_probability(dist_px: np.ndarray, texture: np.ndarray, width: int,
                     model: StereoDegradation) -> np.ndarray:
    """Per-pixel hole probability from the distance to a depth edge and the texture."""
    decay = max(model.edge_hole_decay_frac * width, 1e-6)
    p_edge = model.far_hole_p + (model.edge_hole_p - model.far_hole_p) * np.exp(-dist_px / decay)
    p_flat = model.flat_hole_p * np.exp(-texture / model.flat_texture)
    return (1.0 - (1.0 - p_edge) * (1.0 - p_flat)).astype(np.float32)


def degrade_depth(depth: np.ndarray, gray: np.ndarray, model: StereoDegradation | None = None,
                  seed: int = 0) -> np.ndarray:
    """The depth map as a stereo camera with ``model`` would measure it.

    Parameters
    ----------
    depth : (H, W) float32
        Depth (metres, or any positive quantity monotone in distance), NaN / <= 0 invalid.
    gray : (H, W) uint8
        The frame's grey image (texture decides the textureless holes).
    model : StereoDegradation, optional
        Default: the fitted model.
    seed : int
        Seed of the hole field (the output is a function of the inputs and the seed).

    Returns
    -------
    (H, W) float32
        Degraded depth in the input's unit, NaN invalid; pixels invalid in the input stay
        invalid.
    """
    model = model or StereoDegradation()
    z = np.asarray(depth, np.float32)
    h, w = z.shape
    valid = np.isfinite(z) & (z > 0)
    out = np.full((h, w), np.nan, np.float32)
    if valid.sum() < 16:
        return out
    inv: np.ndarray = np.zeros((h, w), np.float32)
    inv[valid] = 1.0 / z[valid]
    lo, hi = np.percentile(inv[valid], [1.0, 99.0])
    if not hi > lo:
        hi = lo * 1.01 + 1e-9
    levels = model.levels - 1
    d: np.ndarray = np.clip((inv - lo) / (hi - lo), 0.0, 1.0) * levels  # in levels
    # fill input holes with the nearest valid disparity so the filters do not smear zeros
    if not valid.all():
        _, idx = cv2.distanceTransformWithLabels((~valid).astype(np.uint8), cv2.DIST_L2, 5,
                                                 labelType=cv2.DIST_LABEL_PIXEL)
        ys, xs = np.nonzero(valid)
        lut = np.zeros(int(idx.max()) + 1, np.float32)
        lut[idx[valid]] = d[ys, xs]
        d = lut[idx]
    r_f = int(round(model.fatten_frac * w))
    if r_f > 0:
        d = cv2.dilate(d, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r_f + 1,) * 2))
    dist = _edge_distance(d, model.edge_jump * levels)  # the steps before the window blurs them
    r_s = int(round(model.smooth_frac * w))
    if r_s > 0:
        d = cv2.blur(d, (2 * r_s + 1, 2 * r_s + 1))
    dq = np.round(d)
    p = hole_probability(dist, _local_std(gray, max(3, 2 * r_s + 1)), w, model)
    rng = np.random.default_rng(seed)
    field: np.ndarray = rng.random((h, w)).astype(np.float32)
    blob = model.hole_blob_frac * w
    if blob > 0:  # clustered holes: smooth the field, then make it uniform again by rank
        field = cv2.GaussianBlur(field, (0, 0), blob)
        order = np.argsort(field, axis=None, kind='stable')
        ranks = np.empty(field.size, np.float32)
        ranks[order] = (np.arange(field.size, dtype=np.float32) + 0.5) / field.size
        field = ranks.reshape(h, w)
    keep = valid & (field >= p)
    keep[:, :int(round(model.band_frac * w))] = False
    inv_q = lo + dq / levels * (hi - lo)
    good = keep & (inv_q > 0)
    out[good] = 1.0 / inv_q[good]
    return out


def fit_stereo_degradation(left: np.ndarray, right: np.ndarray, gt_disparity: np.ndarray,
                           num_disparities: int = 224, block_size: int = 15
                           ) -> tuple[StereoDegradation, dict[str, float]]:
    """Measure the model on a rectified grey stereo pair with ground-truth disparity (0 =
    unknown) with OpenCV's block matcher; returns the model (``levels`` kept at its default)
    and the measurements it came from."""
    h, w = gt_disparity.shape
    bm = cv2.StereoBM_create(  # type: ignore[attr-defined]
        numDisparities=num_disparities, blockSize=block_size)
    disp = bm.compute(left, right).astype(np.float32) / 16.0
    gt = gt_disparity.astype(np.float32)
    matched = disp > 0
    col_valid = matched.mean(axis=0)
    band = int(np.argmax(col_valid > 0.5)) if (col_valid > 0.5).any() else 0
    known = gt > 0
    known[:, :band] = False
    rng_d = float(np.percentile(gt[gt > 0], 99) - np.percentile(gt[gt > 0], 1))
    jump = max(3.0, 0.02 * rng_d)
    dist = _edge_distance(gt, jump)
    tex = _local_std(left, block_size)
    hole = ~matched
    near = known & (dist < 2)
    far = known & (dist > 40)
    edge_p = float(hole[near].mean()) if near.any() else 0.0
    far_p = float(hole[far & (tex >= 16)].mean()) if (far & (tex >= 16)).any() else 0.0
    # decay: distance at which the excess hole rate over far_p falls to 1/e of edge_p - far_p
    decay_px = 1.0
    for r in range(1, 80):
        ring = known & (dist >= r - 0.5) & (dist < r + 0.5)
        if ring.sum() > 100 and hole[ring].mean() - far_p < (edge_p - far_p) / np.e:
            decay_px = float(r)
            break
    flat = far & (tex < 2)
    flat_p = float(max(hole[flat].mean() - far_p, 0.0) / max(1 - far_p, 1e-6)) \
        if flat.any() else 0.0
    # fattening: background pixels beside a step that take the foreground value
    mx = cv2.dilate(gt, np.ones((1, 31), np.uint8))
    mn = cv2.erode(gt, np.ones((1, 31), np.uint8))
    step = (mx - mn) > 2 * jump
    takes_fg = np.abs(disp - mx) < np.abs(disp - mn)
    fatten_px = 0.0
    for r in range(0, 30, 2):
        sel = known & matched & step & (dist >= r) & (dist < r + 2) & (np.abs(gt - mn) < 2)
        if sel.sum() > 100 and takes_fg[sel].mean() < 0.5:
            fatten_px = float(r)
            break
    model = StereoDegradation(
        smooth_frac=round((block_size // 2) / w, 4), fatten_frac=round(max(fatten_px, 1) / w, 4),
        edge_hole_p=round(edge_p, 2), far_hole_p=round(far_p, 2),
        edge_hole_decay_frac=round(decay_px / w, 4), flat_hole_p=round(flat_p, 2),
        band_frac=round(band / w, 2))
    report = {'width': float(w), 'matched_share': float(matched[gt > 0].mean()),
              'band_px': float(band), 'edge_hole_p': edge_p, 'far_hole_p': far_p,
              'decay_px': decay_px, 'flat_hole_p': flat_p, 'fatten_px': fatten_px,
              'median_abs_error_px': float(np.median(np.abs(disp - gt)[known & matched]))}
    return model, report


def frame_seed(name: str) -> int:
    """A seed that depends only on the frame's name."""
    return int.from_bytes(hashlib.sha256(name.encode()).digest()[:4], 'little')


def degrade_frames_folder(src: str | Path, dst: str | Path,
                          model: StereoDegradation | None = None) -> int:
    """Copy a frames folder (``sdp_ros.data.frames`` formats) with its depth degraded.

    ``<name>_depth_mm.png`` (uint16 mm, 0 = invalid) stays in mm; ``<name>_depth.png`` (8-bit
    relative depth, smaller = nearer) stays 8-bit, with holes written as 255 (farthest): the
    salient-object format has no invalid value. Every other file is copied. Returns the number
    of frames degraded; writes ``degradation.json`` with the model.
    """
    src, dst = Path(src), Path(dst)
    model = model or StereoDegradation()
    dst.mkdir(parents=True, exist_ok=True)
    n = 0
    for path in sorted(src.iterdir()):
        if not path.is_file():
            continue
        name = path.name
        if name.endswith('_depth_mm.png') or (name.endswith('_depth.png')):
            stem = name.rsplit('_depth', 1)[0]
            gray = cv2.imread(str(src / f'{stem}_rgb.png'), cv2.IMREAD_GRAYSCALE)
            raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
            if gray is None or raw is None:
                raise ValueError(f'cannot read {path} or its _rgb.png')
            depth = raw.astype(np.float32)
            if name.endswith('_depth.png'):
                depth = depth + 1.0  # 8-bit relative depth: 0 is a valid (nearest) value
            else:
                depth[raw == 0] = np.nan
            out = degrade_depth(depth, gray, model, frame_seed(stem))
            if name.endswith('_depth_mm.png'):
                img = np.where(np.isfinite(out), np.round(out), 0).astype(np.uint16)
            else:
                img = np.where(np.isfinite(out), np.clip(np.round(out) - 1, 0, 255),
                               255).astype(np.uint8)
            cv2.imwrite(str(dst / name), img)
            n += 1
        else:
            shutil.copy(path, dst / name)
    (dst / 'degradation.json').write_text(json.dumps(asdict(model), indent=2, sort_keys=True))
    return n


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m sdp_ros.data.stereo_degradation',
                                     description=__doc__.split('\n')[0])
    parser.add_argument('--fit', type=Path, metavar='DIR',
                        help='a Middlebury-style folder: *L.* / *R.* images and *GT.png')
    parser.add_argument('--frames', type=Path, help='frames folder to degrade')
    parser.add_argument('--out', type=Path, help='output frames folder')
    args = parser.parse_args(argv)
    if args.fit:
        imgs = [cv2.imread(str(next(args.fit.glob(pattern))), flag) for pattern, flag in (
            ('*L.*', cv2.IMREAD_GRAYSCALE), ('*R.*', cv2.IMREAD_GRAYSCALE),
            ('*GT.png', cv2.IMREAD_UNCHANGED))]
        left, right, gt = (np.asarray(i) for i in imgs)
        model, report = fit_stereo_degradation(left, right, gt)
        print(json.dumps({'model': asdict(model), 'measured': report}, indent=2))
    if args.frames:
        if not args.out:
            parser.error('--frames needs --out')
        n = degrade_frames_folder(args.frames, args.out)
        print(f'{n} frames degraded -> {args.out}')
    if not (args.fit or args.frames):
        parser.error('give --fit and/or --frames')
    return 0


if __name__ == '__main__':
    sys.exit(main())
