"""Salient Depth Partitioning (SDP) core, Chan, Taylor & Riek, IROS 2017, Section III.

Pure module (numpy + OpenCV, no rclpy). Pipeline (paper Fig. 1 / Algorithm 1):

1. :func:`downscale_depth` - downscale the depth map I_d by the factor gamma (Sec. III-A).
2. :func:`depth_edges` - 3x3 Sobel edge map of the downscaled map I'_d, binarised (Sec. III-A).
3. :func:`filter_patches` - Eq. 1: erase every ``patch x patch`` block holding <= rho edges.
4. :func:`bounding_roi` - Eq. 2: bounding rows/columns of the remaining edge pixels.
5. :func:`subpartition` - Algorithm 1: plane sweep splitting the ROI at runs of more than T
   empty columns (then rows), recursively (XY-cut), dropping parts smaller than the detector.
6. Upscale by gamma, optional margin, clip to the image -> non-overlapping ``(x, y, w, h)``.

Main entry: :func:`salient_depth_partitioning`; :func:`sdp_debug` also returns the
intermediates (edge map, filtered map, ROI, partitions) for overlays and figures.

Design decisions the paper leaves open (all exposed in :class:`SdpConfig`)
---------------------------------------------------------------------------
*Edge threshold.* Stereo depth noise grows as sigma_Z ~ Z^2 (constant disparity noise), so a
fixed metric threshold on |grad Z| either floods far range with noise or misses near edges.
By default (``edge_mode='inverse'``) the Sobel operator runs on inverse depth 1/Z (disparity
up to the constant f*B) and a pixel is an edge when ``|grad(1/Z)| > edge_threshold_m / (1 m)^2``;
equivalently ``|grad Z| > edge_threshold_m * (Z / 1 m)^2``: ``edge_threshold_m`` is the depth
step per downscaled pixel that counts as an edge *at 1 m range*, and the threshold grows with
Z^2 exactly like stereo noise. The gradient is the Sobel response divided by 8 (the 3x3 Sobel
gain), i.e. a derivative per downscaled pixel (a step of height s gives s/2 on the two pixels
beside it); the magnitude is the L2 norm of (gx, gy). A flat floor seen from camera height h
has a constant inverse-depth gradient of about gamma / (f_y * h) per downscaled pixel
(~0.0063 / h 1/m for a 90 degree HFOV camera when gamma ~ width / 320), so the default 0.01
keeps floors and walls edge-free for h >~ 0.65 m while a person at 13 m against the 20 m
far limit still gives 0.013. ``edge_mode='log'`` thresholds |grad Z| / Z (scale-invariant,
``|grad Z| > edge_threshold_m * Z / 1 m``) and ``edge_mode='metric'`` thresholds |grad Z|
in metres per downscaled pixel directly (closest to a plain Sobel on I'_d).

*Invalid depth.* Before the Sobel operator every pixel gets a usable value:

- ``+inf`` or ``Z > max_depth_m`` (too far / beyond range) -> ``max_depth_m``: "far". A person
  in front of a beyond-range background (sky, open space) therefore still has a strong edge,
  and a floor running past the range limit is clamped continuously (no edge at the clamp).
- ``-inf`` (ZED: too close) or ``0 < Z < min_depth_m`` -> ``min_depth_m``: "near".
- NaN, ``Z <= 0`` (unknown: occlusion shadow, no texture, speckle, and - for sensors such as
  the project's ZED-style generator that give NaN there - sky and beyond range). A depth map
  alone cannot tell "hole" from "far", so ``nan_policy`` decides:

  * ``'hybrid'`` (default): unknown regions big enough to contain a ``far_hole_size`` x
    ``far_hole_size`` square of downscaled pixels (morphological opening; 5 = 20 x 20
    full-resolution pixels at gamma = 4) are "far" (``max_depth_m``); the remaining small
    holes (speckles, thin occlusion shadows, which are as wide as the disparity step) are
    inpainted. A person against NaN sky / beyond-range background thus keeps a strong edge,
    small holes create none; a large textureless NaN patch on a near surface does become
    salient (cost: larger ROIs, never a hidden person).
  * ``'inpaint'``: every unknown pixel is inpainted (never creates an edge, but a person seen
    against a NaN-reported far background loses its silhouette edges).
  * ``'far'``: every unknown pixel is far (every hole border becomes an edge).

  Inpainting: in ``'hybrid'`` every hole left after the opening has a known pixel in its
  ``far_hole_size`` window, so one normalised box filter (mean of the known neighbours)
  fills it; ``'inpaint'`` uses push-pull interpolation (normalised area averages on a
  half-resolution pyramid, blended back up) for holes of any size. Either way a hole inside a
  smooth surface takes that surface's values and its border creates no edge, while a hole
  between two surfaces at different depths keeps the real discontinuity. If no pixel is valid
  at all, SDP returns no ROI.

*Eq. 1 border patches.* When the downscaled size is not a multiple of the patch size, the
last row/column of patches is partial; a partial patch follows the same rule on its own
content (kept iff its edge count > rho), i.e. the map is implicitly zero-padded.
Edges are not thinned: a straight step gives a 2-px line, i.e. 10 edge pixels per 5x5 patch
(kept at rho = 5), except when the two pixels straddle a patch border (5 + 5: both erased by
the literal rule). ``eq1_shifted_grid=True`` (not in the paper, off by default) also
evaluates Eq. 1 on a half-patch-shifted grid to avoid that grid-alignment loss.

*Algorithm 1.* The pseudo-code is ambiguous/buggy as printed (``ROI[N, m]`` should be the
column ``ROI[:, m]``; ``flag_start_count`` starts false so the first gap's start is never
emitted; ``sweep_list`` is documented as holding non-zero columns but collects the zero ones).
Its intent, implemented by :func:`subpartition`, is: sweep the occupancy profile, and every
interior run of *more than T* consecutive empty columns (rows) cuts the ROI; runs of <= T
do not. T is the detector's minimum dimension in downscaled pixels: ``min_width_px / gamma``
for the column sweep and ``min_height_px / gamma`` for the row sweep. Each part is re-bounded
tightly (Eq. 2 on the part). The paper sweeps columns then rows; by default
(``recursive_split=True``) we alternate column/row sweeps on every part until no sweep splits
(a recursive XY-cut, which also separates e.g. two side-by-side people above a third one);
``recursive_split=False`` performs exactly one column sweep and one row sweep per part.
Parts whose final full-resolution rectangle (upscaled, grown by ``margin_px`` inside its cell,
clipped) is less than ``min_height_px`` high or ``min_width_px`` wide are removed. With the
paper's ``margin_px = 0`` this is the paper's rule on the partition itself; a margin is the
detector's context (e.g. 16 px for HOG, whose 64 x 128 INRIA window holds a ~96 px person), so
with it people down to ``min_height_px - 2 * margin_px`` high are kept.

*Speed.* At 1280x720 (gamma = 4) one call takes ~0.25-0.45 ms on clean synthetic maps and
~0.6-1.0 ms on ZED-like maps with holes (median of 200 calls, one core,
``cv2.setNumThreads(1)``), i.e. ~1000-4000 frames/s; the strided downscale (memory bound),
the invalid-depth handling and the Python XY-cut dominate. Float temporaries live in
per-thread scratch buffers (fresh 0.2 MB arrays would be page-faulted on every call).

*Non-overlap.* XY-cut parts are disjoint. Each part owns a cell whose borders lie in the
middle of the cut gaps; the optional ``margin_px`` grows a part only inside its cell, so the
returned rectangles never overlap whatever the margin.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import threading

import cv2
import numpy as np
import numpy.typing as npt

Rect = tuple[int, int, int, int]  # (x, y, w, h) in full-resolution pixels
Bounds = tuple[int, int, int, int]  # (r0, r1, c0, c1) row/column bounds, end exclusive

_EDGE_MODES = ('inverse', 'log', 'metric')
_NAN_POLICIES = ('hybrid', 'inpaint', 'far')
_SOBEL_GAIN = 8.0  # sum of |weights| on one side of the 3x3 Sobel kernel x 2 (derivative scale)


_WORKSPACE = threading.local()


def _scratch(name: str, shape: tuple[int, ...], dtype: type = np.float32) -> np.ndarray:
    """Per-thread reusable scratch array (never returned to callers).

    Fresh ~0.2 MB temporaries are served by ``mmap`` and page-faulted on every call, which
    costs as much as the arithmetic on a 320 x 180 map; reusing them roughly halves the
    run time. Thread-local, so concurrent callers (multi-threaded executors) are safe.
    """
    bufs = getattr(_WORKSPACE, 'bufs', None)
    if bufs is None:
        bufs = _WORKSPACE.bufs = {}
    key = (name, shape, dtype)
    b = bufs.get(key)
    if b is None:
        if len(bufs) > 64:  # many different image sizes: start over
            bufs.clear()
        b = bufs[key] = np.empty(shape, dtype=dtype)
    return b


def auto_gamma(width: int) -> int:
    """Downscale factor for an image ``width`` pixels wide.

    The paper uses gamma = 4 for 1280x720 (Sec. III-A). For other resolutions we keep the
    downscaled image comparable (~320 px wide): ``gamma = max(1, round_half_up(width / 320))``
    (640 -> 2, 1280 -> 4, 1920 -> 6, 2208 -> 7).
    """
    if width < 1:
        raise ValueError(f'width must be >= 1, got {width}')
    return max(1, int(width / 320.0 + 0.5))


@dataclass(frozen=True)
class SdpConfig:
    """Parameters of Salient Depth Partitioning (defaults: the paper's values where it has one).

    Attributes
    ----------
    gamma : int or None
        Downscale factor (Sec. III-A). None = :func:`auto_gamma` of the image width
        (4 at 1280x720, the paper's value).
    edge_threshold_m : float
        Edge threshold, metres of depth change per downscaled pixel at 1 m range; how it scales
        with depth depends on ``edge_mode`` (module docstring). Not given in the paper.
    edge_mode : str
        ``'inverse'`` (default; Sobel on 1/Z, threshold ~ Z^2 like stereo noise), ``'log'``
        (Sobel on ln Z, threshold ~ Z) or ``'metric'`` (Sobel on Z, constant threshold).
    patch_size : int
        Side of the square Eq. 1 patches in downscaled pixels (paper: 5).
    rho : int
        Eq. 1 edge-sensitivity threshold: patches with <= rho edge pixels are erased
        (paper: rho = 5 is the setting without accuracy degradation).
    min_height_px, min_width_px : int
        Detector's minimum object size T in full-resolution pixels (paper: 128 x 64, HOG's
        window). Used as the Algorithm 1 gap threshold (divided by gamma) and to drop parts.
    margin_px : int
        Extra context added around each partition (full-resolution pixels, >= 0), never
        crossing into another partition's cell; the minimum-size test applies after it.
    max_depth_m, min_depth_m : float
        Sensor range; beyond ``max_depth_m`` is "far", below ``min_depth_m`` is "near".
    nan_policy : str
        Unknown depth (NaN / <= 0): ``'hybrid'`` (large unknown regions far, small holes
        inpainted), ``'inpaint'`` (all inpainted) or ``'far'`` (all far); module docstring.
    far_hole_size : int
        ``'hybrid'``: side, in downscaled pixels, of the square an unknown region must contain
        to be treated as far (>= 1).
    recursive_split : bool
        Alternate column/row sweeps until stable (True) or one column + one row sweep (False).
    eq1_shifted_grid : bool
        Not in the paper (default False): also run Eq. 1 on a half-patch-shifted grid so a
        straight 2-px edge straddling a patch border is not erased (:func:`filter_patches`).
    """

    gamma: int | None = None
    edge_threshold_m: float = 0.01
    edge_mode: str = 'inverse'
    patch_size: int = 5
    rho: int = 5
    min_height_px: int = 128
    min_width_px: int = 64
    margin_px: int = 0
    max_depth_m: float = 20.0
    min_depth_m: float = 0.3
    nan_policy: str = 'hybrid'
    far_hole_size: int = 5
    recursive_split: bool = True
    eq1_shifted_grid: bool = False

    def __post_init__(self) -> None:
        if self.gamma is not None and (not _is_int(self.gamma) or self.gamma < 1):
            raise ValueError(f'gamma must be None or an int >= 1, got {self.gamma!r}')
        if not np.isfinite(self.edge_threshold_m) or self.edge_threshold_m <= 0:
            raise ValueError(f'edge_threshold_m must be > 0, got {self.edge_threshold_m!r}')
        if self.edge_mode not in _EDGE_MODES:
            raise ValueError(f'edge_mode must be one of {_EDGE_MODES}, got {self.edge_mode!r}')
        if not _is_int(self.patch_size) or not 1 <= self.patch_size <= 1024:
            raise ValueError(f'patch_size must be an int in [1, 1024], got {self.patch_size!r}')
        if not _is_int(self.rho) or not 0 <= self.rho < self.patch_size ** 2:
            raise ValueError(
                f'rho must be an int in [0, patch_size**2), got {self.rho!r}')
        for name in ('min_height_px', 'min_width_px'):
            v = getattr(self, name)
            if not _is_int(v) or v < 1:
                raise ValueError(f'{name} must be an int >= 1, got {v!r}')
        if not _is_int(self.margin_px) or self.margin_px < 0:
            raise ValueError(f'margin_px must be an int >= 0, got {self.margin_px!r}')
        if not (np.isfinite(self.min_depth_m) and self.min_depth_m > 0):
            raise ValueError(f'min_depth_m must be > 0, got {self.min_depth_m!r}')
        if not (np.isfinite(self.max_depth_m) and self.max_depth_m > self.min_depth_m):
            raise ValueError(
                f'max_depth_m must be finite and > min_depth_m, got {self.max_depth_m!r}')
        if not _is_int(self.far_hole_size) or not 1 <= self.far_hole_size <= 1024:
            raise ValueError(
                f'far_hole_size must be an int in [1, 1024], got {self.far_hole_size!r}')
        if self.nan_policy not in _NAN_POLICIES:
            raise ValueError(
                f'nan_policy must be one of {_NAN_POLICIES}, got {self.nan_policy!r}')
        for name in ('recursive_split', 'eq1_shifted_grid'):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f'{name} must be a bool, got {getattr(self, name)!r}')

    def gamma_for(self, width: int) -> int:
        """The downscale factor used for an image ``width`` pixels wide."""
        return self.gamma if self.gamma is not None else auto_gamma(width)


def _is_int(v: object) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, bool)


@dataclass
class SdpDebug:
    """Intermediates of one SDP run (all downscaled arrays have shape ``(h, w)``).

    Attributes
    ----------
    gamma : int
        Downscale factor used.
    depth_small : ndarray, float32
        Downscaled depth after the invalid-depth handling (metres, all finite).
    edges : ndarray, bool
        Binarised Sobel edge map (Sec. III-A).
    filtered : ndarray, bool
        Eq. 1 filtered edge map P_{I'_d}.
    roi : tuple or None
        Eq. 2 bounds ``(r0, r1, c0, c1)`` in downscaled pixels (end exclusive).
    parts_small : list of tuple
        Algorithm 1 partitions kept, downscaled bounds ``(r0, r1, c0, c1)``.
    dropped_small : list of tuple
        Partitions removed for being smaller than the detector's minimum size.
    rois : list of tuple
        Final ``(x, y, w, h)`` full-resolution rectangles (same as the main entry's output).
    """

    gamma: int
    depth_small: np.ndarray
    edges: np.ndarray
    filtered: np.ndarray
    roi: Bounds | None
    parts_small: list[Bounds] = field(default_factory=list)
    dropped_small: list[Bounds] = field(default_factory=list)
    rois: list[Rect] = field(default_factory=list)


# --------------------------------------------------------------------------------------------
# Sec. III-A: downscaling and edge detection
# --------------------------------------------------------------------------------------------
def downscale_depth(depth_m: np.ndarray, gamma: int) -> np.ndarray:
    """Downscale a depth map by ``gamma`` by nearest-neighbour sampling (Sec. III-A).

    Pixel ``(i, j)`` of the result is ``depth_m[i * gamma, j * gamma]`` (the top-left pixel of
    each gamma x gamma block), so downscaled pixel ``i`` covers full-resolution rows
    ``[i * gamma, (i + 1) * gamma)``. Sampling (rather than averaging) never mixes a
    foreground and a background depth into a fake intermediate surface and is the fastest
    option (strided slicing measured ~28 us vs ~31 us for ``cv2.resize(INTER_NEAREST)``, which
    gives the identical result, at 1280x720 -> 320x180).

    Parameters
    ----------
    depth_m : ndarray, shape (H, W)
        Depth in metres (any float dtype; NaN / inf allowed).
    gamma : int
        Downscale factor >= 1.

    Returns
    -------
    ndarray, shape (ceil(H / gamma), ceil(W / gamma)), float32
        A new contiguous array.
    """
    if not _is_int(gamma) or gamma < 1:
        raise ValueError(f'gamma must be an int >= 1, got {gamma!r}')
    d = np.asarray(depth_m)
    if d.ndim != 2:
        raise ValueError(f'depth must be 2-D (H, W), got shape {d.shape}')
    return np.array(d[::gamma, ::gamma], dtype=np.float32, order='C')


def prepare_depth(depth_small: np.ndarray, cfg: SdpConfig) -> np.ndarray | None:
    """Replace invalid depth with usable values (module docstring, "Invalid depth").

    ``+inf`` / beyond ``max_depth_m`` -> ``max_depth_m``; ``-inf`` / below ``min_depth_m`` ->
    ``min_depth_m``; NaN / ``<= 0`` -> according to ``nan_policy``: large regions
    ``max_depth_m`` and small holes push-pull inpainted (``'hybrid'``), all inpainted
    (``'inpaint'``) or all ``max_depth_m`` (``'far'``).

    Returns
    -------
    ndarray (float32, all finite, in [min_depth_m, max_depth_m]) or None
        None when no pixel holds a usable value (nothing to partition).
    """
    z = np.array(depth_small, dtype=np.float32)
    return _prepare_inplace(z, cfg)


def _prepare_inplace(z: np.ndarray, cfg: SdpConfig) -> np.ndarray | None:
    """:func:`prepare_depth` on a C-contiguous float32 array it may overwrite."""
    if z.size == 0:
        return None
    unknown = ~(z > 0)  # NaN and <= 0 (incl. -inf)
    if unknown.any():
        neg = np.isneginf(z)  # -inf (ZED "too close") is a valid near value
        if neg.any():
            unknown &= ~neg
    np.clip(z, cfg.min_depth_m, cfg.max_depth_m, out=z)  # +inf -> max, -inf -> min; NaN stays
    if not unknown.any():
        return z
    if cfg.nan_policy == 'far':
        np.copyto(z, np.float32(cfg.max_depth_m), where=unknown)
        return z
    if unknown.all():
        return None
    if cfg.nan_policy == 'hybrid':
        k = cfg.far_hole_size
        big = cv2.morphologyEx(unknown.view(np.uint8), cv2.MORPH_OPEN,
                               np.ones((k, k), np.uint8),
                               borderType=cv2.BORDER_REPLICATE).view(bool)
        np.copyto(z, np.float32(cfg.max_depth_m), where=big)
        np.copyto(unknown, False, where=big)
        idx = np.flatnonzero(unknown)
        if idx.size == 0:
            return z
        # Every pixel left has a known one in its k x k window (else it would be in the
        # opening), so one normalised box filter fills them all.
        return _box_fill(z, unknown, idx, k, cfg.max_depth_m)
    return _push_pull_fill(z, ~unknown)


def _box_fill(z: np.ndarray, unknown: np.ndarray, idx: np.ndarray, k: int,
              far: float) -> np.ndarray:
    """Fill the ``unknown`` pixels (flat indices ``idx``) of ``z`` in place with the mean
    known depth in their k x k window; ``far`` where the window has no known pixel (not
    expected after the opening)."""
    flat = z.ravel()
    flat[idx] = 0.0  # unknown -> 0 (also removes NaN), known pixels unchanged
    known8 = np.logical_not(unknown).view(np.uint8)
    num = cv2.boxFilter(z, -1, (k, k), dst=_scratch('fill_num', z.shape), normalize=False,
                        borderType=cv2.BORDER_REPLICATE)
    den = cv2.boxFilter(known8, cv2.CV_16U, (k, k), normalize=False,
                        borderType=cv2.BORDER_REPLICATE)
    n = num.ravel()[idx]
    d = den.ravel()[idx].astype(np.float32)
    flat[idx] = np.where(d > 0, n / np.maximum(d, np.float32(1.0)), np.float32(far))
    return z


def _push_pull_fill(z: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Fill ``~valid`` pixels of ``z`` from their neighbours by push-pull interpolation.

    Push: build a half-resolution pyramid of area averages of ``valid * z`` and ``valid``
    (``cv2.INTER_AREA``) until every coarse pixel sees some valid data. Pull: from coarse to
    fine, each level becomes ``zw + (1 - w) * upsampled(coarser)`` (normalised), which keeps
    valid pixels exactly and fills holes with a smooth blend of the surrounding depths.
    ``z`` may be modified (its NaNs are zeroed).
    """
    w: np.ndarray = valid.astype(np.float32)
    cv2.patchNaNs(z, 0.0)
    zw: np.ndarray = cv2.multiply(z, w)
    levels: list[tuple[np.ndarray, np.ndarray]] = []
    while True:
        levels.append((zw, w))
        h, wd = w.shape
        if (w > 0).all() or (h == 1 and wd == 1):
            break
        size = (max(1, (wd + 1) // 2), max(1, (h + 1) // 2))
        zw = cv2.resize(zw, size, interpolation=cv2.INTER_AREA)
        w = cv2.resize(w, size, interpolation=cv2.INTER_AREA)
    zw_c, w_c = levels[-1]
    val: np.ndarray = zw_c / np.maximum(w_c, np.float32(1e-12))
    for zw_l, w_l in reversed(levels[1:-1]):
        up = cv2.resize(val, (w_l.shape[1], w_l.shape[0]), interpolation=cv2.INTER_LINEAR)
        # zw_l = w_l * (mean of the valid pixels under this cell): blend it with the coarse
        # estimate in proportion to the missing fraction.
        val = zw_l + (np.float32(1.0) - w_l) * up
    if len(levels) == 1:  # unreachable (some pixel is invalid), kept for safety
        return z
    # Finest level: w is 0 or 1, valid pixels keep their value exactly.
    out = cv2.resize(val, (z.shape[1], z.shape[0]), interpolation=cv2.INTER_LINEAR)
    np.copyto(out, z, where=valid)
    return out


def depth_edges(depth_small: np.ndarray, cfg: SdpConfig) -> np.ndarray:
    """Binarised 3x3 Sobel edge map of a downscaled depth map (Sec. III-A).

    Parameters
    ----------
    depth_small : ndarray, shape (h, w)
        Downscaled depth, metres; may contain invalid values (handled by
        :func:`prepare_depth`).
    cfg : SdpConfig
        Uses ``edge_mode``, ``edge_threshold_m`` and the depth range.

    Returns
    -------
    ndarray, shape (h, w), bool
        True where the gradient magnitude (Sobel / 8, per downscaled pixel, of 1/Z, ln Z or Z
        depending on ``edge_mode``) exceeds the threshold.
    """
    z = prepare_depth(depth_small, cfg)
    if z is None:
        return np.zeros(np.shape(depth_small), dtype=bool)
    return _edges_prepared(z, cfg)


def _edges_prepared(z: np.ndarray, cfg: SdpConfig) -> np.ndarray:
    shape = z.shape
    if cfg.edge_mode == 'inverse':
        f = np.divide(np.float32(1.0), z, out=_scratch('edge_f', shape))
    elif cfg.edge_mode == 'log':
        f = np.log(z, out=_scratch('edge_f', shape))
    else:
        f = z
    gx = cv2.Sobel(f, cv2.CV_32F, 1, 0, dst=_scratch('edge_gx', shape), ksize=3,
                   borderType=cv2.BORDER_REPLICATE)
    gy = cv2.Sobel(f, cv2.CV_32F, 0, 1, dst=_scratch('edge_gy', shape), ksize=3,
                   borderType=cv2.BORDER_REPLICATE)
    np.multiply(gx, gx, out=gx)
    np.multiply(gy, gy, out=gy)
    np.add(gx, gy, out=gx)
    thr = np.float32((_SOBEL_GAIN * cfg.edge_threshold_m) ** 2)
    return np.greater(gx, thr)


# --------------------------------------------------------------------------------------------
# Sec. III-B: Eq. 1 patch filtering
# --------------------------------------------------------------------------------------------
def patch_counts(edges: np.ndarray, patch: int) -> np.ndarray:
    """Number of edge pixels in each ``patch x patch`` block (Eq. 1's sum of I'_d[alpha, beta]).

    Returns an int array of shape ``(ceil(h / patch), ceil(w / patch))``; border patches are
    partial (counted on their own content).
    """
    e = np.ascontiguousarray(edges, dtype=bool).view(np.uint8)
    if e.size == 0:
        return np.zeros((0, 0), dtype=np.int32)
    sums = cv2.boxFilter(e, cv2.CV_16U, (patch, patch), anchor=(0, 0), normalize=False,
                         borderType=cv2.BORDER_CONSTANT)
    return sums[::patch, ::patch].astype(np.int32)


def filter_patches(edges: np.ndarray, patch: int = 5, rho: int = 5,
                   shifted_grid: bool = False) -> np.ndarray:
    """Eq. 1: keep a patch's edges iff the patch holds more than ``rho`` edge pixels.

    ``P(n, m) = I'_d[alpha, beta]`` if ``sum(I'_d[alpha, beta]) > rho`` else empty, for the
    non-overlapping ``patch x patch`` blocks starting at the top-left corner. A patch with
    exactly ``rho`` edge pixels is erased. Partial border patches (size not a multiple of
    ``patch``) follow the same rule on their own content.

    Parameters
    ----------
    edges : ndarray, shape (h, w), bool
        Binary edge map I'_d.
    patch : int
        Patch side (paper: 5).
    rho : int
        Edge sensitivity threshold (paper: 5).
    shifted_grid : bool
        Not in the paper (default False = Eq. 1 literally). Also evaluate Eq. 1 on a second
        grid offset by ``patch // 2`` in both axes and keep an edge pixel if its patch passes
        on either grid. Un-thinned 3x3 Sobel edges of a straight step are 2 px wide; when
        the two pixels straddle a patch border each patch holds exactly ``rho = 5`` of them
        and the literal rule erases a strong edge; on the offset grid the line lies inside
        one patch and survives.

    Returns
    -------
    ndarray, shape (h, w), bool
        Filtered edge map P_{I'_d}.
    """
    if not _is_int(patch) or patch < 1:
        raise ValueError(f'patch must be an int >= 1, got {patch!r}')
    e = np.ascontiguousarray(edges, dtype=bool)
    if e.ndim != 2:
        raise ValueError(f'edges must be 2-D, got shape {e.shape}')
    if e.size == 0:
        return e.copy()
    h, w = e.shape
    big = _patch_keep(e, patch, rho)
    off = patch // 2
    if shifted_grid and off > 0:
        shifted = np.zeros((h + off, w + off), dtype=bool)
        shifted[off:, off:] = e
        big |= _patch_keep(shifted, patch, rho)[off:, off:]
    return e & big


def _patch_keep(e: np.ndarray, patch: int, rho: int) -> np.ndarray:
    """Per-pixel bool: does the pixel's grid patch hold more than ``rho`` edges (Eq. 1)."""
    keep = patch_counts(e, patch) > rho
    h, w = e.shape
    # Index the patch grid directly: O(H * W), however large the patch (a patch wider than
    # the image must not allocate (ceil(W / patch) * patch)^2 pixels).
    return np.ascontiguousarray(keep[(np.arange(h) // patch)[:, None],
                                     (np.arange(w) // patch)[None, :]])


# --------------------------------------------------------------------------------------------
# Sec. III-C: Eq. 2 ROI and Algorithm 1 subpartitioning
# --------------------------------------------------------------------------------------------
def bounding_roi(mask: np.ndarray) -> Bounds | None:
    """Eq. 2: bounds ``(r0, r1, c0, c1)`` of the non-zero elements of ``mask``.

    ``r0``/``c0`` are the minimum non-zero row/column, ``r1``/``c1`` one past the maximum
    (end exclusive, so ``mask[r0:r1, c0:c1]`` is the ROI). None if ``mask`` is all zero.
    """
    m = np.asarray(mask)
    if m.ndim != 2:
        raise ValueError(f'mask must be 2-D, got shape {m.shape}')
    rows = np.flatnonzero(m.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(m[rows[0]:rows[-1] + 1].any(axis=0))
    return int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1


def subpartition(profile_nonzero: npt.ArrayLike, T: float) -> list[tuple[int, int]]:
    """Algorithm 1 plane sweep over one axis of a partition.

    Sweeps the occupancy profile (``True`` = the column/row holds at least one edge pixel) and
    cuts wherever *more than* ``T`` consecutive entries are empty; gaps of ``<= T`` empty
    entries do not cut. Leading/trailing empty entries are trimmed (Eq. 2 on each part).

    Parameters
    ----------
    profile_nonzero : ndarray, shape (n,), bool
        Occupancy of each column (or row) of the partition.
    T : float
        Detector's minimum dimension in the same (downscaled) pixel units.

    Returns
    -------
    list of (start, end)
        Index ranges ``[start, end)`` of the parts, in increasing order; empty if the profile
        is all empty.
    """
    p = np.asarray(profile_nonzero, dtype=bool)
    if p.ndim != 1:
        raise ValueError(f'profile must be 1-D, got shape {p.shape}')
    if T < 0:
        raise ValueError(f'T must be >= 0, got {T!r}')
    nz = np.flatnonzero(p)
    if nz.size == 0:
        return []
    gaps = nz[1:] - nz[:-1] - 1  # empty entries between consecutive occupied ones
    cut = np.flatnonzero(gaps > T)
    if cut.size == 0:
        return [(int(nz[0]), int(nz[-1]) + 1)]
    starts = np.concatenate(([nz[0]], nz[cut + 1]))
    ends = np.concatenate((nz[cut] + 1, [nz[-1] + 1]))
    return [(int(s), int(e)) for s, e in zip(starts, ends, strict=True)]


def _mid_full(offset: int, end: int, next_start: int, gamma: int) -> int:
    """Full-resolution coordinate of the middle of the gap ``[end, next_start)``."""
    return int(round((offset + (end + next_start) / 2.0) * gamma))


def _xy_cut(mask: np.ndarray, roi: Bounds, t_rows: float, t_cols: float, gamma: int,
            full_shape: tuple[int, int], recursive: bool
            ) -> list[tuple[Bounds, Bounds]]:
    """Recursive column/row sweeps (Algorithm 1) on ``mask[roi]``.

    Returns ``(part, cell)`` pairs: ``part`` = tight downscaled bounds of a final partition,
    ``cell`` = the full-resolution ``(y0, y1, x0, x1)`` region it may grow into (borders in
    the middle of the cut gaps). Order is deterministic (depth-first, top-left first).
    """
    H, W = full_shape
    out: list[tuple[Bounds, Bounds]] = []
    # stack items: (bounds, cell, axis (1 = columns, 0 = rows), sweeps left, unsplit streak)
    stack: list[tuple[Bounds, Bounds, int, int, int]] = [
        (roi, (0, H, 0, W), 1, 10 ** 9 if recursive else 2, 0)]
    while stack:
        (r0, r1, c0, c1), cell, axis, left, streak = stack.pop()
        if left <= 0 or streak >= 2:
            out.append(((r0, r1, c0, c1), cell))
            continue
        sub = mask[r0:r1, c0:c1]
        if axis == 1:
            segs = subpartition(sub.any(axis=0), t_cols)
            offset = c0
        else:
            segs = subpartition(sub.any(axis=1), t_rows)
            offset = r0
        if len(segs) <= 1:
            stack.append(((r0, r1, c0, c1), cell, 1 - axis, left - 1, streak + 1))
            continue
        lo_full, hi_full = (cell[2], cell[3]) if axis == 1 else (cell[0], cell[1])
        items = []
        for k, (s, e) in enumerate(segs):
            a0 = lo_full if k == 0 else _mid_full(offset, segs[k - 1][1], s, gamma)
            a1 = hi_full if k == len(segs) - 1 else _mid_full(offset, e, segs[k + 1][0], gamma)
            if axis == 1:
                part_mask = sub[:, s:e]
                b = bounding_roi(part_mask)
                assert b is not None
                bounds = (r0 + b[0], r0 + b[1], offset + s, offset + e)
                new_cell = (cell[0], cell[1], a0, a1)
            else:
                part_mask = sub[s:e, :]
                b = bounding_roi(part_mask)
                assert b is not None
                bounds = (offset + s, offset + e, c0 + b[2], c0 + b[3])
                new_cell = (a0, a1, cell[2], cell[3])
            items.append((bounds, new_cell, 1 - axis, left - 1, 0))
        stack.extend(reversed(items))  # pop in increasing order
    return out


# --------------------------------------------------------------------------------------------
# Main entry
# --------------------------------------------------------------------------------------------
def sdp_debug(depth_m: np.ndarray, cfg: SdpConfig | None = None) -> SdpDebug:
    """Run SDP and return all intermediates (see :class:`SdpDebug`).

    Parameters
    ----------
    depth_m : ndarray, shape (H, W)
        Depth in metres, NaN / <= 0 unknown, +inf too far, -inf too close.
    cfg : SdpConfig, optional
        Parameters (default ``SdpConfig()``).
    """
    cfg = cfg if cfg is not None else SdpConfig()
    d = np.asarray(depth_m)
    if d.ndim != 2:
        raise ValueError(f'depth must be 2-D (H, W), got shape {d.shape}')
    H, W = d.shape
    if H == 0 or W == 0:
        raise ValueError(f'depth must be non-empty, got shape {d.shape}')
    g = cfg.gamma_for(W)
    small = downscale_depth(d, g)
    z = _prepare_inplace(small, cfg)  # small is a fresh copy
    if z is None:
        empty = np.zeros(small.shape, dtype=bool)
        filled = np.full(small.shape, np.float32(cfg.max_depth_m), dtype=np.float32)
        return SdpDebug(g, filled, empty, empty.copy(), None)
    edges = _edges_prepared(z, cfg)
    filtered = filter_patches(edges, cfg.patch_size, cfg.rho, cfg.eq1_shifted_grid)
    roi = bounding_roi(filtered)
    dbg = SdpDebug(g, z, edges, filtered, roi)
    if roi is None:
        return dbg
    parts = _xy_cut(filtered, roi, cfg.min_height_px / g, cfg.min_width_px / g, g, (H, W),
                    cfg.recursive_split)
    rois: list[Rect] = []
    m = cfg.margin_px
    for (r0, r1, c0, c1), (cy0, cy1, cx0, cx1) in parts:
        y0, y1 = max(r0 * g - m, cy0, 0), min(r1 * g + m, cy1, H)
        x0, x1 = max(c0 * g - m, cx0, 0), min(c1 * g + m, cx1, W)
        if y1 - y0 < cfg.min_height_px or x1 - x0 < cfg.min_width_px:
            dbg.dropped_small.append((r0, r1, c0, c1))
            continue
        dbg.parts_small.append((r0, r1, c0, c1))
        rois.append((int(x0), int(y0), int(x1 - x0), int(y1 - y0)))
    order = sorted(range(len(rois)), key=lambda i: (rois[i][0], rois[i][1]))
    dbg.rois = [rois[i] for i in order]
    dbg.parts_small = [dbg.parts_small[i] for i in order]
    return dbg


def salient_depth_partitioning(depth_m: np.ndarray, cfg: SdpConfig | None = None
                               ) -> list[Rect]:
    """Salient Depth Partitioning (Sec. III, Algorithm 1) of one depth map.

    Parameters
    ----------
    depth_m : ndarray, shape (H, W)
        Depth in metres registered to the colour image; NaN / <= 0 unknown, +inf too far,
        -inf too close.
    cfg : SdpConfig, optional
        Parameters (default ``SdpConfig()``, the paper's settings).

    Returns
    -------
    list of (x, y, w, h)
        Non-overlapping regions of interest in full-resolution pixels, sorted by (x, y), each
        at least ``min_width_px`` wide and ``min_height_px`` high. Empty when the depth map
        has no salient edges (or only ones too small for the detector).
    """
    return sdp_debug(depth_m, cfg).rois


def rois_to_mask(rois: list[Rect] | np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """Rasterise ``(x, y, w, h)`` rectangles into a ``uint8`` mask (255 inside, 0 outside).

    ``shape`` is ``(H, W)`` or ``(H, W, C)`` (only the first two are used); rectangles are
    clipped to the image.
    """
    H, W = int(shape[0]), int(shape[1])
    mask = np.zeros((H, W), dtype=np.uint8)
    for r in rois:
        x, y, w, h = (int(v) for v in r)
        x0, y0 = max(x, 0), max(y, 0)
        x1, y1 = min(x + w, W), min(y + h, H)
        if x1 > x0 and y1 > y0:
            mask[y0:y1, x0:x1] = 255
    return mask
