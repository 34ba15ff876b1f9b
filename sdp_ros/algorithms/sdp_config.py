"""Parameters of Salient Depth Partitioning (Chan, Taylor & Riek, IROS 2017, Sec. III).

:class:`SdpConfig` is the one declaration of every SDP value: each field carries its meaning,
unit, paper section and range (:func:`~sdp_ros.algorithms.params.param`), from which
``sdp_node`` declares its ROS parameters and ``sdp_ros.tools.param_docs`` writes
``config/sdp.yaml`` and the node's parameter table; cross-field rules are checked when a config
is built. The defaults are the paper's values where it gives one (gamma, patch, rho, T) and
otherwise what measured best on real sensors (``docs/results/sdp.md``); :meth:`SdpConfig.paper`
is the paper's literal algorithm. Pure: no rclpy, no message types.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from sdp_ros.algorithms.params import param

__all__ = ['EDGE_MODES', 'NAN_POLICIES', 'ROI_MODES', 'SdpConfig', 'auto_gamma', 'is_int']

EDGE_MODES = ('inverse', 'log', 'metric')
NAN_POLICIES = ('hybrid', 'inpaint', 'far')
ROI_MODES = ('support', 'paper')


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

    Each field's meaning, unit, paper section and range is its :func:`param` description
    (also the ``sdp_node`` parameter table, ``docs/nodes/sdp_node.md``). ``gamma = None`` is
    :func:`auto_gamma` of the image width (the node's ``gamma: 0``). ``rho < patch_size ** 2``
    and ``min_depth_m < max_depth_m`` are checked here, as are the field ranges (which may be
    wider than the node's).
    """

    gamma: int | None = param(
        None, 'downscale factor gamma of the depth map (Sec. III-A); 0 = auto: '
        'round(width / 320), i.e. 4 at 1280x720 (the paper), 2 at 640x480',
        min=0, max=64, ros_default=0)
    edge_threshold_m: float = param(
        0.01, 'depth step per downscaled pixel that is an edge at 1 m range, metres (scaled '
        'with depth by edge_mode; Sec. III-A, not given in the paper), > 0',
        min=1e-6, max=100.0)
    edge_mode: str = param(
        'inverse', "edge measure (Sec. III-A): 'inverse' (Sobel on 1/Z, threshold grows ~Z^2 "
        "like stereo noise), 'log' (on ln Z, ~Z) or 'metric' (on Z, constant)",
        choices=EDGE_MODES)
    patch_size: int = param(
        5, 'side of the Eq. 1 patches, downscaled pixels (paper: 5)', min=1, max=64)
    rho: int = param(
        5, 'Eq. 1 edge sensitivity: patches with <= rho edge pixels are erased; must be < '
        'patch_size^2 (paper: 5, the setting without accuracy loss)', min=0, max=4095)
    min_height_px: int = param(
        128, "detector's minimum object height T, full-resolution pixels (paper: 128, HOG's "
        '64x128 window): Algorithm 1 row gap (T / gamma) and minimum ROI height',
        min=1, max=100000)
    min_width_px: int = param(
        64, "detector's minimum object width, full-resolution pixels (paper: 64): Algorithm 1 "
        'column gap and minimum ROI width', min=1, max=100000)
    margin_px: int = param(
        0, 'context added around each partition inside its cell, full-resolution pixels (ROIs '
        'still never overlap; the minimum-size test applies after it; paper: 0)',
        min=0, max=100000)
    max_depth_m: float = param(
        20.0, "far limit, metres: beyond it (and +inf) depth is 'far'; must be > min_depth_m "
        "(a range of interest shorter than the sensor's removes the edges of everything "
        'farther)', min=1e-3, max=1e6)
    min_depth_m: float = param(
        0.3, "near limit, metres: below it (and -inf) depth is 'near', > 0", min=1e-6, max=1e6)
    nan_policy: str = param(
        'hybrid', "unknown depth (NaN / <= 0; not in the paper): 'hybrid' (large holes far, "
        "small holes inpainted), 'inpaint' (all inpainted) or 'far' (all far)",
        choices=NAN_POLICIES)
    far_hole_size: int = param(
        32, "'hybrid': side (downscaled px) of the square an unknown region must contain to "
        'count as far (paper preset: 5)', min=1, max=1000)
    recursive_split: bool = param(
        True, 'Algorithm 1 as a recursive XY-cut: alternate column/row sweeps until stable '
        '(true) or one column + one row sweep, as in the paper (false)')
    eq1_shifted_grid: bool = param(
        True, 'not in the paper: also run Eq. 1 on a half-patch-shifted grid (keeps straight '
        'edges lying on a patch border)')
    roi_mode: str = param(
        'support', "'support' (not in the paper: partitions extended down to the support their "
        "objects stand on, padded by the sampling step) or 'paper' (Algorithm 1 partitions as "
        'printed)', choices=ROI_MODES)
    border_band_frac: float = param(
        0.2, 'widest invalid band along the left/right border recognised as the stereo / '
        'RGB-D blind band, share of the image width (0 = off; not in the paper)',
        min=0.0, max=0.5)
    margin_px_per_m: float = param(
        2.0, "'support': context growing with the partition's depth Z (the median of its "
        "edges' near side), added to margin_px: this x Z / 1 m x width / 320 full-resolution "
        'pixels (8 px at 1 m, 48 px at 6 m for 1280 wide; not in the paper): an outline too '
        'weak for the edge test hides in a stretch that widens with range', min=0.0,
        max=1000.0)
    side_search_px: int = param(
        32, "'support': how far beside a partition its object's outline is searched for with "
        'half the edge threshold (steps of at least edge_threshold_m), full-resolution pixels '
        '(0 = off; not in the paper)', min=0, max=100000)
    support_search_px: int = param(
        64, "'support': how far below a partition its object's base is searched for, "
        'full-resolution pixels', min=0, max=100000)

    def __post_init__(self) -> None:
        if self.gamma is not None and (not is_int(self.gamma) or self.gamma < 1):
            raise ValueError(f'gamma must be None or an int >= 1, got {self.gamma!r}')
        if not np.isfinite(self.edge_threshold_m) or self.edge_threshold_m <= 0:
            raise ValueError(f'edge_threshold_m must be > 0, got {self.edge_threshold_m!r}')
        if self.edge_mode not in EDGE_MODES:
            raise ValueError(f'edge_mode must be one of {EDGE_MODES}, got {self.edge_mode!r}')
        if not is_int(self.patch_size) or not 1 <= self.patch_size <= 1024:
            raise ValueError(f'patch_size must be an int in [1, 1024], got {self.patch_size!r}')
        if not is_int(self.rho) or not 0 <= self.rho < self.patch_size ** 2:
            raise ValueError(
                f'rho must be an int in [0, patch_size**2), got {self.rho!r}')
        for name in ('min_height_px', 'min_width_px'):
            v = getattr(self, name)
            if not is_int(v) or v < 1:
                raise ValueError(f'{name} must be an int >= 1, got {v!r}')
        for name in ('margin_px', 'support_search_px', 'side_search_px'):
            v = getattr(self, name)
            if not is_int(v) or v < 0:
                raise ValueError(f'{name} must be an int >= 0, got {v!r}')
        if not (np.isfinite(self.min_depth_m) and self.min_depth_m > 0):
            raise ValueError(f'min_depth_m must be > 0, got {self.min_depth_m!r}')
        if not (np.isfinite(self.max_depth_m) and self.max_depth_m > self.min_depth_m):
            raise ValueError(
                f'max_depth_m must be finite and > min_depth_m, got {self.max_depth_m!r}')
        if not is_int(self.far_hole_size) or not 1 <= self.far_hole_size <= 1024:
            raise ValueError(
                f'far_hole_size must be an int in [1, 1024], got {self.far_hole_size!r}')
        if self.nan_policy not in NAN_POLICIES:
            raise ValueError(
                f'nan_policy must be one of {NAN_POLICIES}, got {self.nan_policy!r}')
        if self.roi_mode not in ROI_MODES:
            raise ValueError(f'roi_mode must be one of {ROI_MODES}, got {self.roi_mode!r}')
        if not (np.isfinite(self.margin_px_per_m) and self.margin_px_per_m >= 0):
            raise ValueError(f'margin_px_per_m must be >= 0, got {self.margin_px_per_m!r}')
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
                   side_search_px=0, margin_px_per_m=0.0, far_hole_size=5)
        return replace(base, **overrides) if overrides else base

    def gamma_for(self, width: int) -> int:
        """The downscale factor used for an image ``width`` pixels wide."""
        return self.gamma if self.gamma is not None else auto_gamma(width)


def is_int(v: object) -> bool:
    """An int (numpy integers too), not a bool."""
    return isinstance(v, (int, np.integer)) and not isinstance(v, bool)
