"""The pinhole camera model and stereo geometry that every layer shares.

:class:`Intrinsics` is the one camera model of the package (nodes, offline tools, generators and
algorithms), with one resize rule (:meth:`Intrinsics.scaled`); :func:`disparity_to_depth` is the
one conversion of stereo disparity to depth, used live (``stereo_msgs/DisparityImage`` in the
nodes) and offline (bags), with the rule of the message definition. :func:`nan_outside` is the
branch-free float32 range mask the depth conversions build on. Pure: numpy only.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

__all__ = ['FLOAT32_MAX_BITS', 'Intrinsics', 'disparity_to_depth', 'float32_bits',
           'nan_outside']

_FLOAT32_MAX = float(np.finfo(np.float32).max)
#: Bit pattern of the largest finite float32.
FLOAT32_MAX_BITS = int(np.float32(_FLOAT32_MAX).view(np.uint32))
_NAN_BITS = np.uint32(0x7FC00000)


def float32_bits(value: float) -> int:
    """IEEE-754 bit pattern of ``value`` as float32 (clamped to the largest finite float32)."""
    return int(np.float32(min(value, _FLOAT32_MAX)).view(np.uint32))


def nan_outside(values: np.ndarray, lo: int, hi: int,
                test: np.ndarray | None = None) -> np.ndarray:
    """Owned C-contiguous float32 copy of ``values``, NaN where ``test`` is not in ``[lo, hi]``.

    Parameters
    ----------
    values : (H, W) float32 ndarray
        The values to copy.
    lo, hi : int
        float32 bit patterns (:func:`float32_bits`) of positive numbers, ``lo >= 1``.
    test : (H, W) float32 ndarray, optional
        What is compared (default ``values``).

    Notes
    -----
    ``test`` is compared by its bit pattern: positive float32 values order like their bits,
    while -0.0, negative values and negative NaNs have the sign bit set (huge as unsigned) and
    +Inf and positive NaNs lie above every finite pattern, so with ``lo >= 1`` and
    ``hi <= FLOAT32_MAX_BITS`` everything that is not a positive finite number in range fails.
    OR-ing ``0x7FC00000`` into any pattern makes it a NaN. Four branch-free passes instead of a
    masked assignment, which costs about ten times more on a 720p map with scattered holes.
    """
    if hi < lo:
        return np.full(values.shape, np.nan, dtype=np.float32)
    out = np.subtract((values if test is None else test).view(np.uint32), np.uint32(lo))
    bad = np.greater(out, np.uint32(hi - lo))  # below lo wraps around to a huge value
    np.multiply(bad, _NAN_BITS, out=out)
    np.bitwise_or(values.view(np.uint32), out, out=out)
    return out.view(np.float32)


def disparity_to_depth(disparity_px: np.ndarray, f_px: float, baseline_m: float,
                       min_disparity: float = 0.0, *,
                       max_depth_m: float | None = None) -> np.ndarray:
    """Depth ``Z = f * |T| / d`` in metres of a disparity map, NaN where invalid.

    The rule of ``stereo_msgs/DisparityImage``: "any disparity less than min_disparity is
    invalid", so ``d < min_disparity`` is invalid and ``d == min_disparity`` is valid;
    non-finite and ``d <= 0`` are invalid too (no finite positive depth). Some drivers write
    the baseline with the right camera's negative sign, so its absolute value is used.

    Parameters
    ----------
    disparity_px : (H, W) array_like
        Disparity in pixels (converted to float32).
    f_px : float
        Focal length ``f``, pixels; finite and > 0.
    baseline_m : float
        Stereo baseline ``T``, metres; finite and non-zero (sign ignored).
    min_disparity : float
        Smallest valid disparity, pixels (values <= 0 leave only ``d > 0``).
    max_depth_m : float, optional
        Depth beyond this, metres, is NaN too.

    Returns
    -------
    (H, W) float32 ndarray
        Owned, C-contiguous depth in metres.

    Raises
    ------
    ValueError
        ``f_px`` not finite and > 0, ``baseline_m`` zero or not finite, or a bad
        ``max_depth_m``.
    """
    f, t = float(f_px), float(baseline_m)
    if not (math.isfinite(f) and f > 0):
        raise ValueError(f'disparity: focal length f must be > 0, got {f}')
    if not (math.isfinite(t) and t != 0):
        raise ValueError(f'disparity: baseline T must be non-zero, got {t}')
    if max_depth_m is not None and not (math.isfinite(max_depth_m) and max_depth_m > 0):
        raise ValueError(f'max_depth_m must be finite and > 0, got {max_depth_m}')
    d = np.ascontiguousarray(disparity_px, dtype=np.float32)
    min_d = float(min_disparity)
    lo = float32_bits(min_d) if math.isfinite(min_d) and min_d > 0 else 1
    with np.errstate(invalid='ignore', divide='ignore', over='ignore'):
        z = np.divide(np.float32(f * abs(t)), d, dtype=np.float32)
    depth = nan_outside(z, max(lo, 1), FLOAT32_MAX_BITS, test=d)  # d finite, > 0, >= min
    if max_depth_m is not None:
        depth = nan_outside(depth, 1, float32_bits(max_depth_m))
    return depth


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of a rectified image, pixels (``K`` of ``sensor_msgs/CameraInfo``).

    Attributes
    ----------
    fx, fy : float
        Focal lengths in pixels (finite, > 0).
    cx, cy : float
        Principal point in pixels (pixel centres at integer coordinates).
    width, height : int
        Image size the intrinsics refer to; ``0, 0`` means unknown.
    frame_id : str
        Optical frame id.
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int = 0
    height: int = 0
    frame_id: str = ''

    def __post_init__(self) -> None:
        for name in ('fx', 'fy'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f'intrinsics: {name} must be finite and > 0, got {v}')
        for name in ('cx', 'cy'):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f'intrinsics: {name} must be finite')
        if self.width < 0 or self.height < 0:
            raise ValueError(f'intrinsics: size must be >= 0, got {self.width}x{self.height}')

    def scaled(self, sx: float, sy: float) -> Intrinsics:
        """Intrinsics of the image resized by ``sx`` horizontally and ``sy`` vertically.

        Pixel centres map as ``cv2.resize`` maps them, ``u' = (u + 0.5) * s - 0.5``, so
        ``cx' = (cx + 0.5) * sx - 0.5`` (likewise ``cy``) and ``fx' = fx * sx``; the size is
        rounded to the nearest pixel. (image_proc's resize uses ``cx * sx``, which is off by
        ``(s - 1) / 2`` pixels.)
        """
        if not (math.isfinite(sx) and sx > 0 and math.isfinite(sy) and sy > 0):
            raise ValueError(f'intrinsics: scale must be > 0, got {sx}, {sy}')
        return Intrinsics(self.fx * sx, self.fy * sy, (self.cx + 0.5) * sx - 0.5,
                          (self.cy + 0.5) * sy - 0.5, int(round(self.width * sx)),
                          int(round(self.height * sy)), self.frame_id)

    @property
    def fxfycxcy(self) -> tuple[float, float, float, float]:
        """``(fx, fy, cx, cy)``."""
        return (self.fx, self.fy, self.cx, self.cy)

    def k_matrix(self) -> np.ndarray:
        """The 3x3 camera matrix ``K`` (float64)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])
