"""Salient Depth Partitioning (SDP) core, Chan, Taylor & Riek, IROS 2017, Section III.

Pure module (numpy + OpenCV, no rclpy). Pipeline (paper Fig. 1 / Algorithm 1):

1. :func:`downscale_depth` - downscale the depth map I_d by the factor gamma (Sec. III-A).
2. :func:`prepare_depth` - give every invalid pixel a usable depth (not in the paper).
3. :func:`depth_edges` - 3x3 Sobel edge map of the downscaled map I'_d, binarised (Sec. III-A).
4. :func:`filter_patches` - Eq. 1: erase every ``patch x patch`` block holding <= rho edges.
5. :func:`bounding_roi` - Eq. 2: bounding rows/columns of the remaining edge pixels.
6. :func:`subpartition` - Algorithm 1: plane sweep splitting the ROI at runs of more than T
   empty columns (then rows), recursively (XY-cut), dropping parts smaller than the detector.
7. ``roi_mode='support'`` (default, not in the paper): each partition is extended down to where
   its object meets the support it stands on (:func:`support_bottom`).
8. Upscale by gamma, optional margin, clip to the image -> non-overlapping ``(x, y, w, h)``.

Main entry: :func:`salient_depth_partitioning`; :func:`sdp_debug` also returns the
intermediates (edge map, filtered map, ROI, partitions) for overlays and figures.

The paper's literal algorithm is :meth:`SdpConfig.paper` (``roi_mode='paper'``, literal Eq. 1
grid, no border-band handling, the original 5-px far-hole rule). The defaults depart from it
where real sensors need it; every departure is listed below with the measurement that chose it
(``docs/results/sdp.md`` has the commands and the full tables).

Why the defaults are not the paper's (measured with ``sdp-evaluate sdp``)
-------------------------------------------------------------------------
Chosen on ``mosd_clutter_dev`` (31 real Kinect frames, 140 objects) and the generated ZED /
Bumblebee bags, confirmed on ``mosd_dev`` (45 frames of other scenes, 112 objects): object
recall (object box fully inside one ROI) / share of pixels kept.

======================================  =================  =================  ==============
configuration                           mosd_clutter_dev   mosd_dev           bumblebee_desk
======================================  =================  =================  ==============
paper (:meth:`SdpConfig.paper`)         0.971 / 0.687      0.911 / 0.694      1.000 / 0.965
defaults (this module)                  1.000 / 0.647      1.000 / 0.624      1.000 / 0.505
======================================  =================  =================  ==============

* *Objects are cut at their base* (paper: most misses): an object standing on a table or floor
  meets it without a depth step, so the partition ends a few pixels above the object's bottom.
  ``roi_mode='support'`` extends each partition down to the support (:func:`support_bottom`);
  without it the defaults keep 0.886 of the clutter set's objects.
* *Straight edges on a patch border are erased* by the literal Eq. 1 grid;
  ``eq1_shifted_grid=True`` keeps them (the paper's algorithm: clutter recall 0.971 -> 1.000).
  With the support extension it changes no recall on the dev sets and costs 1-2 points of
  pixels; it stays on so that ROIs do not depend on where an object's sides fall on the patch
  grid.
* *Blind bands*: stereo and RealSense depth have an invalid band along the left (or right)
  image border whose width is ``f B / Z``, Kinect depth an invalid strip; treated as "far" the
  band becomes a tall spurious ROI. ``border_band_frac`` recognises it and lets it create no
  edge (:func:`prepare_depth`; without it the clutter set keeps 0.726 of the pixels).
* *Speckle*: holes in textured or textureless surfaces (stereo matching failures) are inpainted
  unless they are large enough to be a real far region (sky, beyond range, removed
  background): ``far_hole_size=32`` (paper preset: 5). On the Bumblebee desk bag this takes the
  ROIs from 0.70 of the image to 0.50 (0.97 with the paper's algorithm).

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
- The *border band* (``border_band_frac > 0``): per image side, the run of unknown pixels from
  the left (right) border in each row is the stereo blind band when, in at least 60 % of the
  rows with data, its width w (downscaled px) and the depth Z where it ends satisfy
  ``|w - F / Z| <= 1 + 0.1 w`` for one constant F (= f B / gamma, fitted as the median of
  ``w Z``): a band whose width follows the disparity of what is beside it. Leading columns
  that are unknown in >= 95 % of the rows are a band as well (a fixed blind strip). Runs wider
  than ``border_band_frac`` of the width are never a band. Band pixels take the depth of the
  first valid pixel of their row and create no edge (they are removed from the edge map).
- NaN, ``Z <= 0`` (unknown: occlusion shadow, no texture, speckle, and - for sensors such as
  the project's ZED-style generator that give NaN there - sky and beyond range). A depth map
  alone cannot tell "hole" from "far", so ``nan_policy`` decides:

  * ``'hybrid'`` (default): unknown regions big enough to contain a ``far_hole_size`` x
    ``far_hole_size`` square of downscaled pixels (morphological opening; 32 = 128 x 128
    full-resolution pixels at gamma = 4, 64 x 64 at VGA) are "far" (``max_depth_m``); the
    rest are inpainted. Sky, beyond-range space and removed backgrounds (hundreds of pixels
    across) stay far, so a person against them keeps a strong edge; speckle and textureless
    patches (up to ~30 downscaled px on the measured stereo and Kinect data) create none.
  * ``'inpaint'``: every unknown pixel is inpainted (never creates an edge, but a person seen
    against a NaN-reported far background loses its silhouette edges).
  * ``'far'``: every unknown pixel is far (every hole border becomes an edge).

  Inpainting is push-pull interpolation (normalised area averages on a half-resolution
  pyramid, blended back up): a hole inside a smooth surface takes that surface's values and
  its border creates no edge, while a hole between two surfaces at different depths keeps the
  real discontinuity. If no pixel is valid at all, SDP returns no ROI.

*Eq. 1 border patches.* When the downscaled size is not a multiple of the patch size, the
last row/column of patches is partial; a partial patch follows the same rule on its own
content (kept iff its edge count > rho), i.e. the map is implicitly zero-padded.
Edges are not thinned: a straight step gives a 2-px line, i.e. 10 edge pixels per 5x5 patch
(kept at rho = 5), except when the two pixels straddle a patch border (5 + 5: both erased by
the literal rule). ``eq1_shifted_grid=True`` (not in the paper, on by default) also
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

*Support extension* (``roi_mode='support'``). See :func:`support_bottom`. Upscaling also adds
``gamma - 1`` pixels above and left of each partition: downscaled pixel i samples full-resolution
row i * gamma only, so an object whose first sampled row is i may begin up to gamma - 1 rows
higher (the bottom and right bounds are exact: the block of the last sampled row is included).

*Speed.* ``sdp-benchmark`` prints the core's time and its ratio to one copy of a 720p depth
frame, measured in the same run (``docs/results/sdp.md``, "Speed"): 0.68-0.77 ms at 1280x720
on one core of the loaded project machine, 6.2-7.5 copies (main before the issue-15 speed
work: 0.86-0.93 ms, 7.7-8.5 copies, interleaved in the same sessions). The time hardly depends on
the image size: it is the Python overhead of ~90 numpy / OpenCV calls on a 320 x 180 map (the
border-band test and the push-pull inpainting are the largest parts), not the arithmetic.
Masked writes go through ``cv2.copyTo`` (several times faster than numpy's masked
assignment), Eq. 1 through one integral image, the far-hole erosion is skipped when an exact
test on the push-pull weight levels shows no square fits, and float buffers live in one
per-thread workspace per map shape (fresh 0.2 MB arrays would be page-faulted on every call).
``tools/sdp_equivalence.py`` checks that speed work leaves every result bit-identical.

*Non-overlap.* XY-cut parts are disjoint. Each part owns a cell whose borders lie in the
middle of the cut gaps; the support extension, the sampling pad and the optional ``margin_px``
grow a part only inside its cell, so the returned rectangles never overlap.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
import functools
import threading
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

Rect = tuple[int, int, int, int]  # (x, y, w, h) in full-resolution pixels
Bounds = tuple[int, int, int, int]  # (r0, r1, c0, c1) row/column bounds, end exclusive

_EDGE_MODES = ('inverse', 'log', 'metric')
_NAN_POLICIES = ('hybrid', 'inpaint', 'far')
_ROI_MODES = ('support', 'paper')
_SOBEL_GAIN = 8.0  # sum of |weights| on one side of the 3x3 Sobel kernel x 2 (derivative scale)
#: Rows above a partition's bottom whose nearest depth is the object's (support_bottom).
_SUPPORT_ROWS = 3
#: Border band: share of the rows with data that must fit ``w = F / Z`` (or be unknown, for
#: the fixed-strip rule), and the fit tolerance ``1 px + 10 %`` of the width.
_BAND_SHARE = 0.6
_STRIP_SHARE = 0.95

_WORKSPACE = threading.local()
_KERNEL_1X3 = np.ones((1, 3), np.uint8)


class _Workspace:
    """Per-thread reusable buffers for one downscaled map shape (never returned to callers).

    Fresh ~0.2 MB temporaries are served by ``mmap`` and page-faulted on every call, which
    costs as much as the arithmetic on a 320 x 180 map, and every lookup is Python overhead
    on a ~0.5 ms call: the buffers of all stages, and the push-pull pyramid's level sizes, are
    allocated once per shape and thread (multi-threaded executors are safe).
    """

    def __init__(self, shape: tuple[int, int]) -> None:
        h, w = shape
        self.shape = shape
        self.f = np.empty(shape, np.float32)  # 1 / Z (edges, support extension)
        self.gx = np.empty(shape, np.float32)  # Sobel x; before it the push-pull's last level
        self.gy = np.empty(shape, np.float32)  # Sobel y; before it the known weights
        sizes: list[tuple[int, int]] = []  # push-pull levels as cv2 (width, height)
        while True:
            w, h = max(1, (w + 1) // 2), max(1, (h + 1) // 2)
            sizes.append((w, h))
            if (w, h) == (1, 1):
                break
        self.sizes = sizes
        self.zw = [np.empty((sh, sw), np.float32) for sw, sh in sizes]
        self.w = [np.empty((sh, sw), np.float32) for sw, sh in sizes]
        self.val = [np.empty((sh, sw), np.float32) for sw, sh in sizes]
        self.up = [np.empty((sh, sw), np.float32) for sw, sh in sizes]
        self.consts: dict[float, np.ndarray] = {}
        self.band_ext: dict[int, np.ndarray] = {}

    def constant(self, value: float) -> np.ndarray:
        """A float32 map filled with ``value`` (read-only use)."""
        c = self.consts.get(value)
        if c is None:
            if len(self.consts) > 8:
                self.consts.clear()
            c = self.consts[value] = np.full(self.shape, value, dtype=np.float32)
        return c


def _workspace(shape: tuple[int, int]) -> _Workspace:
    """The calling thread's :class:`_Workspace` for ``shape``."""
    spaces = getattr(_WORKSPACE, 'spaces', None)
    if spaces is None:
        spaces = _WORKSPACE.spaces = {}
    ws = spaces.get(shape)
    if ws is None:
        if len(spaces) > 8:  # many different image sizes: start over
            spaces.clear()
        ws = spaces[shape] = _Workspace(shape)
    return ws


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
    """Parameters of Salient Depth Partitioning.

    Defaults are the paper's values where it has one (gamma, patch, rho, T) and otherwise what
    measured best on the real dev sets (module docstring); :meth:`paper` is the paper's
    literal algorithm.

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
        Sensor range; beyond ``max_depth_m`` is "far", below ``min_depth_m`` is "near". A
        range of interest shorter than the sensor's (e.g. 13 m for people, the paper's
        evaluation range) removes the edges of everything farther.
    nan_policy : str
        Unknown depth (NaN / <= 0): ``'hybrid'`` (large unknown regions far, the rest
        inpainted), ``'inpaint'`` (all inpainted) or ``'far'`` (all far); module docstring.
    far_hole_size : int
        ``'hybrid'``: side, in downscaled pixels, of the square an unknown region must contain
        to be treated as far (>= 1; paper preset 5, default 32).
    recursive_split : bool
        Alternate column/row sweeps until stable (True) or one column + one row sweep (False).
    eq1_shifted_grid : bool
        Not in the paper (default True): also run Eq. 1 on a half-patch-shifted grid so a
        straight 2-px edge straddling a patch border is not erased (:func:`filter_patches`).
    roi_mode : str
        ``'support'`` (default): Algorithm 1 partitions extended down to the support their
        objects stand on (:func:`support_bottom`) and padded by the sampling step;
        ``'paper'``: the partitions as Algorithm 1 gives them.
    border_band_frac : float
        Widest invalid band along the left/right image border that is recognised as the
        stereo / RGB-D blind band, as a share of the image width (0 = off; module docstring).
    support_search_px : int
        ``'support'``: how far below a partition (full-resolution pixels) the base of its
        object is searched for.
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
    far_hole_size: int = 32
    recursive_split: bool = True
    eq1_shifted_grid: bool = True
    roi_mode: str = 'support'
    border_band_frac: float = 0.2
    support_search_px: int = 64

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
        for name in ('margin_px', 'support_search_px'):
            v = getattr(self, name)
            if not _is_int(v) or v < 0:
                raise ValueError(f'{name} must be an int >= 0, got {v!r}')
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
        if self.roi_mode not in _ROI_MODES:
            raise ValueError(f'roi_mode must be one of {_ROI_MODES}, got {self.roi_mode!r}')
        f = self.border_band_frac
        if isinstance(f, bool) or not isinstance(f, (int, float)) or not 0.0 <= f <= 0.5:
            raise ValueError(f'border_band_frac must be in [0, 0.5], got {f!r}')
        for name in ('recursive_split', 'eq1_shifted_grid'):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f'{name} must be a bool, got {getattr(self, name)!r}')

    @classmethod
    def paper(cls, **overrides: Any) -> SdpConfig:
        """The paper's literal algorithm (Sec. III, Eq. 1-2, Algorithm 1).

        ``roi_mode='paper'``, the literal Eq. 1 grid, no border-band handling and the 5 x 5
        far-hole rule of the original invalid-depth handling (which the paper does not
        specify); ``overrides`` replace any field (e.g. ``rho``, ``margin_px``).
        """
        base = cls(roi_mode='paper', eq1_shifted_grid=False, border_band_frac=0.0,
                   far_hole_size=5)
        return replace(base, **overrides) if overrides else base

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
        Binarised Sobel edge map (Sec. III-A), without the border band.
    filtered : ndarray, bool
        Eq. 1 filtered edge map P_{I'_d}.
    roi : tuple or None
        Eq. 2 bounds ``(r0, r1, c0, c1)`` in downscaled pixels (end exclusive).
    band : ndarray, bool, or None
        Pixels recognised as the border blind band (None: no band).
    parts_small : list of tuple
        Partitions kept, downscaled bounds ``(r0, r1, c0, c1)``; with ``roi_mode='support'``
        ``r1`` includes the support extension.
    support_rows : list of int
        Rows added below each kept partition by the support extension (0 in 'paper' mode).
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
    band: np.ndarray | None = None
    parts_small: list[Bounds] = field(default_factory=list)
    support_rows: list[int] = field(default_factory=list)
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
    option (it reads only every gamma-th row; ``cv2.resize(INTER_NEAREST)`` gives the
    identical result).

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
    ``min_depth_m``; the border band (``border_band_frac``) -> the first valid depth of its row;
    NaN / ``<= 0`` -> according to ``nan_policy``: large regions ``max_depth_m`` and the rest
    push-pull inpainted (``'hybrid'``), all inpainted (``'inpaint'``) or all ``max_depth_m``
    (``'far'``).

    Returns
    -------
    ndarray (float32, all finite, in [min_depth_m, max_depth_m]) or None
        None when no pixel holds a usable value (nothing to partition).
    """
    z = np.array(depth_small, dtype=np.float32)
    return _prepare_inplace(z, cfg)[0]


def _prepare_inplace(z: np.ndarray, cfg: SdpConfig
                     ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """:func:`prepare_depth` on a C-contiguous float32 array it may overwrite.

    Returns ``(z, band)``: the prepared map (None if nothing is valid) and the border-band
    mask (None without a band).
    """
    if z.size == 0:
        return None, None
    known = np.greater(z, 0.0)  # False for NaN and <= 0 (incl. -inf)
    n_unknown = z.size - np.count_nonzero(known)
    if n_unknown:
        neg = np.equal(z, -np.inf)  # ZED "too close" is a valid near value
        n_neg = np.count_nonzero(neg)
        if n_neg:
            np.logical_or(known, neg, out=known)
            n_unknown -= n_neg
    np.clip(z, cfg.min_depth_m, cfg.max_depth_m, out=z)  # +inf -> max, -inf -> min; NaN stays
    if n_unknown == 0:
        return z, None
    if n_unknown == z.size:
        return None, None
    unknown = np.logical_not(known, out=known)
    ws = _workspace(z.shape)
    band = None
    if cfg.border_band_frac > 0:
        band = _border_bands(z, unknown, cfg.border_band_frac, ws)
        if band is not None and not cv2.countNonZero(unknown.view(np.uint8)):
            return z, band
    if cfg.nan_policy == 'far':
        _fill_constant(z, unknown, cfg.max_depth_m, ws)
        return z, band
    weights = None
    w_levels: list[np.ndarray] = []
    if cfg.nan_policy == 'hybrid':
        weights = _known_weights(unknown, ws)
        if _hybrid_far(z, unknown, weights, cfg.far_hole_size, cfg.max_depth_m, w_levels, ws):
            if not cv2.countNonZero(unknown.view(np.uint8)):
                return z, band
            weights, w_levels = None, []  # the unknown mask changed
    return _push_pull_fill(z, unknown, ws, weights, w_levels), band


def _known_weights(unknown: np.ndarray, ws: _Workspace) -> np.ndarray:
    """``1 - unknown`` as float32 (0.0 / 1.0): push-pull's finest weights, in a workspace
    buffer shared with the edge detector (which runs after the push-pull)."""
    np.logical_not(unknown, out=ws.gy, casting='unsafe')
    return ws.gy


def _hybrid_far(z: np.ndarray, unknown: np.ndarray, weights: np.ndarray, k: int,
                far: float, w_levels: list[np.ndarray], ws: _Workspace) -> bool:
    """``'hybrid'``: make the unknown regions that contain a ``k x k`` square far.

    The regions are the opening of the unknown mask by a ``k x k`` square (erosion with
    OpenCV's anchor ``k // 2`` and replicated borders, then dilation by the reflected square,
    limited to the unknown mask: every pixel of a ``k x k`` all-unknown square); they
    are set to ``far`` in ``z`` and cleared from ``unknown``. Returns whether any was found.

    The erosion is skipped when it must be empty (most frames of indoor RGB-D cameras and
    of the ZED): see :func:`_no_square_fits`. ``w_levels`` receives the push-pull weight
    levels that test computed (valid while ``unknown`` is unchanged).
    """
    if _no_square_fits(weights, k, w_levels, ws):
        return False
    kernel = np.ones((k, k), np.uint8)
    u8 = unknown.view(np.uint8)
    big = cv2.erode(u8, kernel, borderType=cv2.BORDER_REPLICATE)
    if not cv2.countNonZero(big):
        return False
    # The opening's dilation uses the reflected square: OpenCV's default anchor k // 2 is the
    # centre only for odd k; for even k the erosion's window is [p - k//2, p + k - 1 - k//2],
    # so the dilation must take [p - (k - 1 - k//2), p + k//2] (anchor k - 1 - k//2), or the
    # opening is shifted by one pixel and a k x k hole keeps its first row and column.
    a = k - 1 - k // 2
    cv2.dilate(big, kernel, dst=big, anchor=(a, a), borderType=cv2.BORDER_REPLICATE)
    cv2.bitwise_and(big, u8, dst=big)  # the replicated border may overshoot
    _fill_constant(z, big.view(bool), far, ws)
    np.subtract(u8, big, out=u8)  # big is a subset of unknown
    return True


@functools.lru_cache(maxsize=256)
def _cell_radius(k: int, cell: int) -> int:
    """Radius ``r`` of the cell-grid erosion that :func:`_no_square_fits` may use (-1: none).

    With replicated borders the erosion at a pixel is the minimum over its ``k x k`` window
    clipped to the image (anchor ``a = k // 2``). Along one axis an unclipped window (k
    pixels, any offset) contains at least ``c_in`` whole cells of the grid of ``cell``-pixel
    cells starting at 0; a window clipped by the first (last) border starts (ends) on a cell
    boundary and contains at least ``c_border`` whole cells, the first (last) of the axis.
    Either way the whole cells in the window contain a ``(2 r + 1)``-cell window, clipped in
    the same way, of some cell, when ``2 r + 1 <= c_in`` and ``r + 1 <= c_border``.
    """
    a = k // 2
    c_in = min((y0 + k) // cell - -(-y0 // cell) for y0 in range(cell))
    c_border = min((k - a) // cell, (a + 1) // cell)
    return min(c_border - 1, (c_in - 1) // 2)


def _no_square_fits(weights: np.ndarray, k: int, w_levels: list[np.ndarray],
                    ws: _Workspace) -> bool:
    """True when no clipped ``k x k`` erosion window is entirely unknown (an exact test).

    Cells of ``2 x 2`` or ``4 x 4`` pixels are entirely unknown where the first or second
    push-pull level of ``weights`` is 0 (exact 2 x 2 area averages when the map's sides are
    multiples of 2 or 4; a cell with any known pixel averages > 0). An entirely unknown
    window holds a ``(2 r + 1)``-cell window of entirely unknown cells (:func:`_cell_radius`),
    so if the cell map eroded the same way is empty, so is the pixel erosion. False means
    "maybe" (the exact erosion decides). The levels computed are appended to ``w_levels``.
    """
    h, w = weights.shape
    if h < k or w < k:
        return False
    for n in (2, 1):
        r = _cell_radius(k, 1 << n)
        if r >= 0 and h % (1 << n) == 0 and w % (1 << n) == 0:
            break
    else:
        return False
    lvl = weights
    for i in range(n):  # the sides are even: ws.sizes[i] halves them exactly
        if len(w_levels) <= i:
            w_levels.append(cv2.resize(lvl, ws.sizes[i], dst=ws.w[i],
                                       interpolation=cv2.INTER_AREA))
        lvl = w_levels[i]
    if cv2.countNonZero(lvl) == lvl.size:
        return True
    if r == 0:
        return False
    empty = np.equal(lvl, 0).view(np.uint8)  # 1: an entirely unknown cell
    cv2.erode(empty, np.ones((2 * r + 1, 2 * r + 1), np.uint8), dst=empty,
              borderType=cv2.BORDER_REPLICATE)
    return not cv2.countNonZero(empty)


def _fill_constant(z: np.ndarray, mask: np.ndarray, value: float, ws: _Workspace) -> None:
    """``z[mask] = value`` in place (``cv2.copyTo``: several times faster than numpy's
    masked assignment on a 320 x 180 map)."""
    cv2.copyTo(ws.constant(value), mask.view(np.uint8), z)


def _border_bands(z: np.ndarray, unknown: np.ndarray, frac: float, ws: _Workspace
                  ) -> np.ndarray | None:
    """Find the blind band along the left/right border, fill it, clear it from ``unknown``.

    Band rules: module docstring ("Invalid depth"). ``z`` and ``unknown`` are modified in
    place; returns the band mask, or None if neither side has one. Only the two border slabs
    (``frac`` of the width each) are read and written.
    """
    h, w = z.shape
    m = min(int(frac * w), w - 1) + 1  # slab width: runs up to m - 1 px can be a band
    if m < 2:
        return None
    u8 = unknown.view(np.uint8)
    if not (np.count_nonzero(u8[:, 0]) or np.count_nonzero(u8[:, w - 1])):
        return None
    row_known = cv2.reduce(u8, 1, cv2.REDUCE_MIN)[:, 0] == 0
    n_rows = int(np.count_nonzero(row_known))
    if n_rows == 0:
        return None
    need = _BAND_SHARE * n_rows
    rows, prefix = _band_tables(h, m)
    # the slab copied next to a known (0) column: argmin = the leading unknown run, m when the
    # whole slab row is unknown
    ext = ws.band_ext.get(m)
    if ext is None:
        ext = ws.band_ext[m] = np.zeros((h, m + 1), np.uint8)  # column m stays 0
    out: np.ndarray | None = None
    for side in (0, 1):
        slab = u8[:, :m] if side == 0 else u8[:, w - m:]
        outer = slab[:, :1] if side == 0 else slab[:, m - 1:]
        if cv2.countNonZero(outer) < need:  # neither rule can hold
            continue
        np.copyto(ext[:, :m], slab if side == 0 else slab[:, ::-1])
        run = ext.view(bool).argmin(axis=1)  # leading unknown run (bool: a fast path)
        has = (run > 0) & (run < m)
        has &= row_known
        end = run if side == 0 else w - 1 - run
        if m >= w:  # (w <= 2) a run may fill the row
            end = np.minimum(end, w - 1)
        z_end = z[rows, end]  # depth where the run ends
        n_has = int(np.count_nonzero(has))
        stereo = False
        if n_has >= need:
            r_h, z_h = run[has], z_end[has]
            prod = r_h * z_h
            prod.partition(n_has // 2)
            f_b = float(prod[n_has // 2])  # the median of w Z: f * B / gamma
            n_fit = int(np.count_nonzero(np.abs(r_h - f_b / z_h) <= 1.0 + 0.1 * r_h))
            stereo = n_fit >= need
        if stereo:
            width = np.where(has, run, 0)
        else:  # a fixed strip of columns unknown in (nearly) every row with data
            n_unknown = cv2.reduce(slab, 0, cv2.REDUCE_SUM, dtype=cv2.CV_32S)[0]
            strip = n_unknown - (h - n_rows) >= _STRIP_SHARE * n_rows  # rows without data
            if side == 1:
                strip = strip[::-1]
            n_strip = int(strip.argmin()) if not strip.all() else m
            if n_strip == 0:
                continue
            width = np.where(has, np.minimum(run, n_strip), 0)
        if not width.any():
            continue
        band = prefix[width]  # (h, m): the first width[r] pixels of row r
        if side == 1:
            band = band[:, ::-1]
        z_slab = z[:, :m] if side == 0 else z[:, w - m:]
        np.copyto(z_slab, z_end[:, None], where=band)
        np.subtract(slab, band, out=slab)  # the band lies in the leading unknown run
        if out is None:
            out = np.zeros((h, w), dtype=bool)
        out_slab = out[:, :m] if side == 0 else out[:, w - m:]
        np.logical_or(out_slab, band, out=out_slab)
    return out


@functools.lru_cache(maxsize=16)
def _band_tables(h: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Row indices ``(h,)`` and the prefix masks ``(m + 1, m)`` (row k: the first k of m
    pixels), cached and read-only."""
    rows, prefix = np.arange(h), np.arange(m)[None, :] < np.arange(m + 1)[:, None]
    rows.flags.writeable = False
    prefix.flags.writeable = False
    return rows, prefix


def _push_pull_fill(z: np.ndarray, unknown: np.ndarray, ws: _Workspace,
                    weights: np.ndarray | None = None,
                    w_levels: list[np.ndarray] | None = None) -> np.ndarray:
    """Fill the ``unknown`` pixels of ``z`` from their neighbours by push-pull interpolation.

    Push: build a half-resolution pyramid of area averages of ``valid * z`` and ``valid``
    (``cv2.INTER_AREA``) until every coarse pixel sees some valid data. Pull: from coarse to
    fine, each level becomes ``zw + (1 - w) * upsampled(coarser)`` (normalised), which keeps
    valid pixels exactly and fills holes with a smooth blend of the surrounding depths (at the
    finest level, where w is 0 or 1, holes simply take the upsampled value).
    ``z`` is modified (its unknown pixels are overwritten) and returned; ``weights`` is
    ``1 - unknown`` as float32 and ``w_levels`` its first pyramid levels (``ws.w[i]``), if
    the caller has them. The pyramid lives in the workspace ``ws``.
    """
    u8 = unknown.view(np.uint8)
    w = weights if weights is not None else _known_weights(unknown, ws)
    n_given = len(w_levels) if w_levels is not None else 0
    _fill_constant(z, unknown, 0.0, ws)  # z * w: 0 in the holes whatever z held there
    zw = z
    sizes = ws.sizes
    i = 0
    while True:
        size = sizes[i]
        zw = cv2.resize(zw, size, dst=ws.zw[i], interpolation=cv2.INTER_AREA)
        w = ws.w[i] if i < n_given else cv2.resize(w, size, dst=ws.w[i],
                                                  interpolation=cv2.INTER_AREA)
        if cv2.countNonZero(w) == w.size or size == (1, 1):
            break
        i += 1
    # numpy's float32 arithmetic is IEEE single precision like OpenCV's (same results, less
    # call overhead on these small arrays)
    val = np.maximum(w, np.float32(1e-12), out=ws.val[i])
    np.divide(zw, val, out=val)
    for j in range(i - 1, -1, -1):
        # zw_j = w_j * (mean of the valid pixels under this cell): blend it with the coarse
        # estimate in proportion to the missing fraction.
        up = cv2.resize(val, sizes[j], dst=ws.up[j], interpolation=cv2.INTER_LINEAR)
        val = np.multiply(ws.w[j], up, out=ws.val[j])
        np.subtract(up, val, out=val)
        np.add(ws.zw[j], val, out=val)
    up = cv2.resize(val, (z.shape[1], z.shape[0]), dst=ws.gx,
                    interpolation=cv2.INTER_LINEAR)  # (the edge detector's buffer: free now)
    cv2.copyTo(up, u8, z)
    return z


def depth_edges(depth_small: np.ndarray, cfg: SdpConfig) -> np.ndarray:
    """Binarised 3x3 Sobel edge map of a downscaled depth map (Sec. III-A).

    Parameters
    ----------
    depth_small : ndarray, shape (h, w)
        Downscaled depth, metres; may contain invalid values (handled by
        :func:`prepare_depth`; border-band pixels are never edges).
    cfg : SdpConfig
        Uses ``edge_mode``, ``edge_threshold_m``, the depth range and the invalid-depth rules.

    Returns
    -------
    ndarray, shape (h, w), bool
        True where the gradient magnitude (Sobel / 8, per downscaled pixel, of 1/Z, ln Z or Z
        depending on ``edge_mode``) exceeds the threshold.
    """
    z, band = _prepare_inplace(np.array(depth_small, dtype=np.float32), cfg)
    if z is None:
        return np.zeros(np.shape(depth_small), dtype=bool)
    edges = _edges_prepared(z, cfg, _workspace(z.shape))
    if band is not None:
        edges &= ~band
    return edges


def _edges_prepared(z: np.ndarray, cfg: SdpConfig, ws: _Workspace) -> np.ndarray:
    if cfg.edge_mode == 'inverse':
        f = np.divide(np.float32(1.0), z, out=ws.f)
    elif cfg.edge_mode == 'log':
        f = np.log(z, out=ws.f)
    else:
        f = z
    gx = cv2.Sobel(f, cv2.CV_32F, 1, 0, dst=ws.gx, ksize=3, borderType=cv2.BORDER_REPLICATE)
    gy = cv2.Sobel(f, cv2.CV_32F, 0, 1, dst=ws.gy, ksize=3, borderType=cv2.BORDER_REPLICATE)
    cv2.multiply(gx, gx, dst=gx)
    cv2.multiply(gy, gy, dst=gy)
    cv2.add(gx, gy, dst=gx)
    thr = float((_SOBEL_GAIN * cfg.edge_threshold_m) ** 2)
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
    return _grid_sums(cv2.integral(e), patch, 0)


def _grid_sums(integral: np.ndarray, patch: int, off: int) -> np.ndarray:
    """Edge counts of the patches of the grid whose first patch starts at ``-off``.

    ``integral`` is ``cv2.integral`` of the (h, w) 0/1 map; patches are clipped to the map
    (partial border patches count their own content). Shape
    ``(ceil((h + off) / patch), ceil((w + off) / patch))``.
    """
    h, w = integral.shape[0] - 1, integral.shape[1] - 1
    if off == 0 and h % patch == 0 and w % patch == 0:
        j = integral[::patch, ::patch]  # a view: the boundaries are every patch-th line
    else:
        rb, cb = _grid_bounds(h, w, patch, off)
        j = integral[rb[:, None], cb]
    a = j[1:] - j[:-1]
    return a[:, 1:] - a[:, :-1]


@functools.lru_cache(maxsize=64)
def _grid_bounds(h: int, w: int, patch: int, off: int) -> tuple[np.ndarray, np.ndarray]:
    """Row and column patch boundaries of the grid starting at ``-off``, clipped to the map
    (cached: the same few image sizes come back every frame)."""
    nr, nc = -(-(h + off) // patch), -(-(w + off) // patch)
    rb = np.minimum(np.maximum(np.arange(nr + 1) * patch - off, 0), h)
    cb = np.minimum(np.maximum(np.arange(nc + 1) * patch - off, 0), w)
    rb.flags.writeable = False
    cb.flags.writeable = False
    return rb, cb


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
        Not in the paper (the function's default False = Eq. 1 literally). Also evaluate Eq. 1
        on a second grid offset by ``patch // 2`` in both axes and keep an edge pixel if its
        patch passes on either grid. Un-thinned 3x3 Sobel edges of a straight step are 2 px
        wide; when the two pixels straddle a patch border each patch holds exactly
        ``rho = 5`` of them and the literal rule erases a strong edge; on the offset grid the
        line lies inside one patch and survives.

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
    return _filter_patches(e, patch, rho, shifted_grid)


def _filter_patches(e: np.ndarray, patch: int, rho: int, shifted_grid: bool) -> np.ndarray:
    """:func:`filter_patches` of a non-empty C-contiguous bool map (a fresh array).

    The literal grid is applied to the whole map; the shifted grid only decides the (few)
    edge pixels the literal grid erased, from the same integral image.
    """
    e8 = e.view(np.uint8)
    integral = cv2.integral(e8)
    out = _keep_grid(e8, _grid_sums(integral, patch, 0) > rho, patch)
    off = patch // 2
    if shifted_grid and off > 0:
        erased = np.greater(e, out).ravel().nonzero()[0]
        if erased.size:
            h, w = e.shape
            keep = _grid_sums(integral, patch, off) > rho
            ri, ci = _grid_index(h, w, patch, off)
            r, c = np.divmod(erased, w)
            out.ravel()[erased[keep[ri[r], ci[c]]]] = True
    return out


@functools.lru_cache(maxsize=64)
def _grid_index(h: int, w: int, patch: int, off: int) -> tuple[np.ndarray, np.ndarray]:
    """Patch row of every pixel row and patch column of every pixel column, for the grid
    starting at ``-off`` (cached, read-only)."""
    ri, ci = (np.arange(h) + off) // patch, (np.arange(w) + off) // patch
    ri.flags.writeable = False
    ci.flags.writeable = False
    return ri, ci


def _keep_grid(e8: np.ndarray, keep: np.ndarray, patch: int) -> np.ndarray:
    """Edge pixels of ``e8`` whose patch of the literal grid is kept: a fresh C-contiguous
    bool (h, w) array."""
    h, w = e8.shape
    nr, nc = keep.shape
    hh, ww = nr * patch, nc * patch
    if (hh, ww) == (h, w):
        src = e8
    else:
        src = cv2.copyMakeBorder(e8, 0, hh - h, 0, ww - w, cv2.BORDER_CONSTANT, value=0)
    keep_cols = np.repeat(keep, patch, axis=1)  # (nr, ww): each patch row, pixel columns
    out = np.logical_and(src.view(bool).reshape(nr, patch, ww), keep_cols[:, None, :])
    out = out.reshape(hh, ww)
    return out if (hh, ww) == (h, w) else np.ascontiguousarray(out[:h, :w])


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
    if m.size == 0:
        return None
    return _bounds(_mask_u8(m))


def _mask_u8(m: np.ndarray) -> np.ndarray:
    """A 2-D mask as a uint8 array OpenCV can read (a view for bool / uint8 masks)."""
    if m.dtype == np.bool_ or m.dtype == np.uint8:
        if m.strides[1] != 1 or m.strides[0] < 1:
            m = np.ascontiguousarray(m)
        return m.view(np.uint8)
    return (m != 0).view(np.uint8)


def _bounds(m8: np.ndarray, r0: int = 0, c0: int = 0) -> Bounds | None:
    """Eq. 2 of a non-empty uint8 mask (``cv2.boundingRect``), offset by ``(r0, c0)``."""
    x, y, bw, bh = cv2.boundingRect(m8)
    if bw == 0:
        return None
    return r0 + y, r0 + y + bh, c0 + x, c0 + x + bw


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
    return _segments(np.flatnonzero(p), T)


def _segments(nz: np.ndarray, T: float) -> list[tuple[int, int]]:
    """:func:`subpartition` from the indices ``nz`` of the occupied entries (ascending)."""
    n = nz.size
    if n == 0:
        return []
    first, last = int(nz[0]), int(nz[-1])
    if last - first + 1 - n <= T:  # fewer empty entries than a cut needs: one part
        return [(first, last + 1)]
    cut = ((nz[1:] - nz[:-1]) > T + 1).nonzero()[0].tolist()  # gaps of > T empty entries
    if not cut:
        return [(first, last + 1)]
    idx = nz.tolist()
    starts = [first] + [idx[c + 1] for c in cut]
    ends = [idx[c] + 1 for c in cut] + [last + 1]
    return list(zip(starts, ends, strict=True))


def _mid_full(offset: int, end: int, next_start: int, gamma: int) -> int:
    """Full-resolution coordinate of the middle of the gap ``[end, next_start)``."""
    return int(round((offset + (end + next_start) / 2.0) * gamma))


def _xy_cut(mask: np.ndarray, roi: Bounds, t_rows: float, t_cols: float, gamma: int,
            full_shape: tuple[int, int], recursive: bool, min_hw: tuple[int, int] = (1, 1)
            ) -> list[tuple[Bounds, Bounds]]:
    """Recursive column/row sweeps (Algorithm 1) on ``mask[roi]``.

    Returns ``(part, cell)`` pairs: ``part`` = tight downscaled bounds of a final partition,
    ``cell`` = the full-resolution ``(y0, y1, x0, x1)`` region it may grow into (borders in
    the middle of the cut gaps). Order is deterministic (depth-first, top-left first). A part
    whose cell is smaller than ``min_hw`` (full-resolution height, width) cannot give a
    rectangle of the detector's size and is not split further (it is returned and dropped by
    the caller; splitting it would only give smaller cells).
    """
    H, W = full_shape
    min_h, min_w = min_hw
    out: list[tuple[Bounds, Bounds]] = []
    # stack items: (bounds, cell, axis (1 = columns, 0 = rows), sweeps left, unsplit streak)
    stack: list[tuple[Bounds, Bounds, int, int, int]] = [
        (roi, (0, H, 0, W), 1, 10 ** 9 if recursive else 2, 0)]
    while stack:
        (r0, r1, c0, c1), cell, axis, left, streak = stack.pop()
        if (left <= 0 or streak >= 2 or cell[1] - cell[0] < min_h
                or cell[3] - cell[2] < min_w):
            out.append(((r0, r1, c0, c1), cell))
            continue
        t = t_cols if axis == 1 else t_rows
        if (c1 - c0 if axis == 1 else r1 - r0) < int(t) + 3:  # too short for a gap > T
            stack.append(((r0, r1, c0, c1), cell, 1 - axis, left - 1, streak + 1))
            continue
        sub = mask[r0:r1, c0:c1]
        prof = cv2.reduce(sub, 1 - axis, cv2.REDUCE_MAX)  # occupancy of the columns / rows
        segs = _segments(prof.view(bool).ravel().nonzero()[0], t)  # 0/1 values
        if len(segs) <= 1:
            stack.append(((r0, r1, c0, c1), cell, 1 - axis, left - 1, streak + 1))
            continue
        offset = c0 if axis == 1 else r0
        lo_full, hi_full = (cell[2], cell[3]) if axis == 1 else (cell[0], cell[1])
        items = []
        for k, (s, e) in enumerate(segs):
            a0 = lo_full if k == 0 else _mid_full(offset, segs[k - 1][1], s, gamma)
            a1 = hi_full if k == len(segs) - 1 else _mid_full(offset, e, segs[k + 1][0], gamma)
            if axis == 1:
                _, y, _, bh = cv2.boundingRect(sub[:, s:e])
                bounds = (r0 + y, r0 + y + bh, offset + s, offset + e)
                new_cell = (cell[0], cell[1], a0, a1)
            else:
                x, _, bw, _ = cv2.boundingRect(sub[s:e, :])
                bounds = (offset + s, offset + e, c0 + x, c0 + x + bw)
                new_cell = (a0, a1, cell[2], cell[3])
            items.append((bounds, new_cell, 1 - axis, left - 1, 0))
        stack.extend(reversed(items))  # pop in increasing order
    return out


# --------------------------------------------------------------------------------------------
# Support extension (roi_mode='support', not in the paper)
# --------------------------------------------------------------------------------------------
def support_bottom(inv_depth: np.ndarray, filtered: np.ndarray, part: Bounds, tol: float,
                   max_rows: int) -> int:
    """Bottom row (exclusive) of a partition extended down to its object's support.

    An object standing on a floor or table meets it without a depth step, so the partition
    of its depth edges ends a few pixels above the object's base (its outline fades as the
    support behind it comes as near as the object). Below the partition the columns of the
    object's bottom edge show the rest of the object at the object's own depth, then the
    support *in front of* it. The base is the first row where the support is nearer than the
    object: for every column c in the span of the edge pixels in the partition's last
    ``_SUPPORT_ROWS`` rows, the object's inverse depth is ``q_ref(c)`` = the largest 1/Z in
    those rows within one column of c (the near side of the edge); walking down from the
    partition's bottom, the base is the first row with ``1/Z > q_ref(c) + tol``. The
    partition ends one row below the lowest base found within ``max_rows`` rows; columns that
    find none (nothing nearer below: the object is not standing on anything visible) do not
    extend it.

    Parameters
    ----------
    inv_depth : ndarray, shape (h, w), float32
        Downscaled inverse depth 1/Z (1/m) after the invalid-depth handling.
    filtered : ndarray, shape (h, w), bool
        Eq. 1 filtered edge map.
    part : (r0, r1, c0, c1)
        Partition bounds in downscaled pixels (end exclusive).
    tol : float
        How much nearer (1/m of inverse depth) the support must be than the object;
        ``edge_threshold_m`` (1 cm at 1 m, 4 cm at 2 m, 25 cm at 5 m).
    max_rows : int
        Rows searched below the partition.

    Returns
    -------
    int
        New end row ``>= r1`` (``<= h``).
    """
    r0, r1, c0, c1 = part
    h, w = inv_depth.shape
    if r1 >= h or max_rows <= 0:
        return r1
    return _support_bottom(inv_depth, _mask_u8(np.asarray(filtered)), part, tol, max_rows)


def _support_bottom(inv: np.ndarray, f8: np.ndarray, part: Bounds, tol: float,
                    max_rows: int) -> int:
    """:func:`support_bottom` with ``f8`` the filtered map as uint8, ``r1 < h``."""
    r0, r1, c0, c1 = part
    h, w = inv.shape
    lo = max(r1 - _SUPPORT_ROWS, r0)
    x, _, bw, _ = cv2.boundingRect(f8[lo:r1, c0:c1])
    if bw == 0:
        return r1
    a, b = c0 + x, c0 + x + bw
    a0, a1 = max(a - 1, 0), min(b + 1, w)
    nearest = cv2.reduce(inv[lo:r1, a0:a1], 0, cv2.REDUCE_MAX)  # (1, a1 - a0)
    nearest = cv2.dilate(nearest, _KERNEL_1X3, borderType=cv2.BORDER_REPLICATE)
    near = nearest[0, a - a0:b - a0] + np.float32(tol)
    below = inv[r1:min(r1 + max_rows, h), a:b]
    hit = below > near
    if not hit.any():
        return r1
    # the lowest first hit (columns without one give row 0, never more than a real hit)
    return min(h, r1 + int(hit.argmax(axis=0).max()) + 1)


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
    z, band = _prepare_inplace(small, cfg)  # small is a fresh copy
    if z is None:
        empty = np.zeros(small.shape, dtype=bool)
        filled = np.full(small.shape, np.float32(cfg.max_depth_m), dtype=np.float32)
        return SdpDebug(g, filled, empty, empty.copy(), None)
    ws = _workspace(z.shape)
    edges = _edges_prepared(z, cfg, ws)
    if band is not None:
        np.greater(edges, band, out=edges)  # no edge in the band
    filtered = _filter_patches(edges, cfg.patch_size, cfg.rho, cfg.eq1_shifted_grid)
    f8 = filtered.view(np.uint8)
    roi = _bounds(f8)
    dbg = SdpDebug(g, z, edges, filtered, roi, band)
    if roi is None:
        return dbg
    m = cfg.margin_px
    parts = _xy_cut(f8, roi, cfg.min_height_px / g, cfg.min_width_px / g, g, (H, W),
                    cfg.recursive_split, (cfg.min_height_px, cfg.min_width_px))
    support = cfg.roi_mode == 'support'
    if support:  # inverse depth: the 'inverse' edge map left it in the workspace
        inv = ws.f if cfg.edge_mode == 'inverse' else np.divide(np.float32(1.0), z)
        max_rows = int(round(cfg.support_search_px / g))
        h_small = z.shape[0]
    pad = g - 1 if support else 0  # the sampling step (module docstring)
    rois: list[Rect] = []
    extra: list[int] = []
    for (r0, r1, c0, c1), (cy0, cy1, cx0, cx1) in parts:
        r1s = r1
        if (support and r1 < h_small and max_rows > 0 and cy1 - cy0 >= cfg.min_height_px
                and cx1 - cx0 >= cfg.min_width_px):
            r1s = _support_bottom(inv, f8, (r0, r1, c0, c1), cfg.edge_threshold_m, max_rows)
        y0, y1 = max(r0 * g - m - pad, cy0, 0), min(r1s * g + m, cy1, H)
        x0, x1 = max(c0 * g - m - pad, cx0, 0), min(c1 * g + m, cx1, W)
        if y1 - y0 < cfg.min_height_px or x1 - x0 < cfg.min_width_px:
            dbg.dropped_small.append((r0, r1, c0, c1))
            continue
        dbg.parts_small.append((r0, r1s, c0, c1))
        extra.append(r1s - r1)
        rois.append((int(x0), int(y0), int(x1 - x0), int(y1 - y0)))
    order = sorted(range(len(rois)), key=lambda i: (rois[i][0], rois[i][1]))
    dbg.rois = [rois[i] for i in order]
    dbg.parts_small = [dbg.parts_small[i] for i in order]
    dbg.support_rows = [extra[i] for i in order]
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
        Parameters (default ``SdpConfig()``; :meth:`SdpConfig.paper` for the paper's literal
        algorithm).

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
