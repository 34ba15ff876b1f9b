"""Parameters of the background-distribution saliency model (:class:`BdConfig`).

One frozen dataclass holds every value the model reads, each field declared with
:func:`~sdp_ros.algorithms.params.param` (meaning, unit, paper equation, range), so that the
config, ``saliency_node``'s ROS parameters and their documentation come from one declaration;
:meth:`BdConfig.variant` and :meth:`BdConfig.paper` build the ablations and the paper's literal
model. Pure: no rclpy, no message types.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

from sdp_ros.algorithms.params import param

__all__ = ['BdConfig', 'MODELS', 'PRE_TUNING_SEGMENTATION', 'VARIANTS']

#: Ablations of the combination (:meth:`BdConfig.variant`).
VARIANTS = ('full', 'rs_only', 'bd_only')
#: Values of :attr:`BdConfig.model`.
MODELS = ('rgbd', 'paper')

#: Segmentation and working-resolution values this package ran the paper model with before
#: they were chosen on real data (the paper gives none); :meth:`BdConfig.paper` uses them.
PRE_TUNING_SEGMENTATION: dict[str, float | int] = {
    'seg_k': 150.0, 'seg_min_size': 20, 'depth_weight': 1.0, 'depth_sigma': 0.0,
    'work_width': 160,
}


@dataclass(frozen=True)
class BdConfig:
    """Parameters of the background-distribution saliency model.

    Defaults: the paper's values for N, phi, alpha, beta, gamma; the others were chosen on the
    real dev sets (``docs/results/saliency.md`` names the measurement of each). Every field but
    the ablation switches is a ROS parameter of ``saliency_node``; its description (the
    ``param`` declaration below) is its documentation.

    Attributes
    ----------
    use_rs, use_bd : bool
        Ablation switches: ``rs_only`` (use_bd=False), ``bd_only`` (use_rs=False), ``full``
        (:meth:`variant`).
    """

    model: str = param(
        'rgbd', "'rgbd': the paper's model with the measured departures (depth foreground DF, "
        "refinement; docs/results/saliency.md); 'paper': Eqs. 1-8 only (the fg_* and refine_* "
        'parameters are then ignored)', choices=MODELS)
    n_bins: int = param(
        8, 'N, quantisation levels per RGB channel of the colour delegation histogram (N^3 '
        'bins); paper: 8', min=2, max=64)
    phi: float = param(
        0.75, 'area fraction of a region covered by its delegated (most frequent) colours, '
        '(0, 1]; paper: 0.75', min=0.0, max=1.0)
    alpha: float = param(
        3.0, 'strength of the spatial distance D_s in the primary saliency (Eq. 3), 1 / '
        'normalised image units; paper: 3.0', min=0.0, max=100.0)
    beta: float = param(
        1.5, 'strength of the region roundness in the background distribution (Eq. 4); '
        'paper: 1.5', min=0.0, max=100.0)
    gamma: float = param(
        2.5, 'range of the background distribution in the combination (Eq. 8); paper: 2.5',
        min=0.0, max=100.0)
    seg_k: float = param(
        100.0, 'Felzenszwalb threshold k of the segmentation at the working resolution, 8-bit '
        'colour units, > 0', min=0.0, max=100000.0)
    seg_sigma: float = param(
        0.5, 'Gaussian pre-smoothing of the segmentation, working-resolution pixels',
        min=0.0, max=20.0)
    seg_min_size: int = param(
        40, 'minimum segment size, working-resolution pixels', min=1, max=1000000)
    depth_weight: float = param(
        0.0, 'w_d, weight of the normalised depth relative to colour in the segmentation edge '
        'weight (a full-range depth step equals w_d times the distance black to one-channel '
        'white; 0 = colour only; paper model: 1.0)', min=0.0, max=100.0)
    depth_sigma: float = param(
        0.0, "extra Gaussian smoothing of the segmentation's (hole-filled, normalised) depth "
        'channel before seg_sigma, working-resolution pixels (0 = off)', min=0.0, max=50.0)
    work_width: int = param(
        160, 'width of the working resolution, pixels (height follows the aspect ratio; '
        'narrower images run at full resolution)', min=16, max=8192)
    fg_weight: float = param(
        0.9, 'weight w of the depth foreground in the primary term P = (1 - w c) RS + w c DF '
        '(c: share of valid depth of the region; 0 = off), [0, 1]', min=0.0, max=1.0)
    fg_radius_frac: float = param(
        0.2, "radius of the depth foreground's opening, fraction of the working height (about "
        'the half-size of the largest object that still protrudes), > 0', min=0.0, max=1.0)
    fg_tau: float = param(
        0.015, 'relative nearness to the surface behind at which DF saturates (0.015: nearer '
        'by 1.5 % of the distance), > 0', min=0.0, max=1.0)
    fg_sigma: float = param(
        1.0, 'Gaussian smoothing of the inverse depth before the opening (removes the steps '
        'of quantised depth), working-resolution pixels (0 = off)', min=0.0, max=20.0)
    fg_min_valid: float = param(
        0.25, 'share of valid full-resolution depth a working pixel needs to count (else a '
        'hole: filled, confidence 0), [0, 1]', min=0.0, max=1.0)
    fg_line_factor: float = param(
        2.0, 'half-length, in opening radii, of a horizontal segment whose opening also bounds '
        'the background: along a table edge that drops to the floor the segment stays on the '
        "table, so the table's near part does not protrude (0 = disc only)", min=0.0, max=20.0)
    fg_bd_gate: float = param(
        0.5, 'g: BD of a region becomes BD (1 - g c DF), so that an object cut by the image '
        'border is not suppressed as background when depth says it protrudes, [0, 1]',
        min=0.0, max=1.0)
    fg_trust: bool = param(
        True, 'self-assessed depth trust (bd_depth.depth_trust): in a frame without invalid '
        'pixels a farthest value that is also the most frequent one is a hole fill (invalid), '
        'and a frame whose depth foreground covers more than half of the image has untrusted '
        'depth (DF and the BD gate off: the colour-only map); False: depth always trusted')
    refine_radius_frac: float = param(
        0.0, 'guided-filter (He et al. 2010) refinement radius, fraction of the image height '
        '(0 = off: the map is constant per region, as in the paper)', min=0.0, max=0.5)
    refine_eps: float = param(
        0.001, 'guided-filter regularisation, squared grey levels in [0, 1] (larger is '
        'smoother), > 0', min=0.0, max=1.0)
    min_region_area_frac: float = param(
        0.003, 'minimum region area to enter the attention order, fraction of the image, '
        '[0, 1)', min=0.0, max=1.0)
    min_saliency: float = param(
        0.3, 'minimum normalised region saliency to enter the attention order, [0, 1]',
        min=0.0, max=1.0)
    max_foci: int = param(10, 'maximum number of foci in the attention order', min=0,
                          max=1000)
    use_rs: bool = True
    use_bd: bool = True

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ValueError(f'model must be one of {MODELS}, got {self.model!r}')
        for name in ('phi', 'alpha', 'beta', 'gamma', 'seg_k', 'seg_sigma', 'depth_weight',
                     'depth_sigma', 'fg_weight', 'fg_radius_frac', 'fg_tau', 'fg_sigma',
                     'fg_min_valid', 'fg_line_factor', 'fg_bd_gate', 'refine_radius_frac',
                     'refine_eps',
                     'min_region_area_frac', 'min_saliency'):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f'{name} must be finite, got {getattr(self, name)}')
        if not 2 <= self.n_bins <= 64:
            raise ValueError(f'n_bins must be in [2, 64], got {self.n_bins}')
        if not 0.0 < self.phi <= 1.0:
            raise ValueError(f'phi must be in (0, 1], got {self.phi}')
        for name in ('alpha', 'beta', 'gamma', 'seg_sigma', 'depth_weight', 'depth_sigma',
                     'fg_sigma', 'fg_line_factor', 'refine_radius_frac'):
            if getattr(self, name) < 0.0:
                raise ValueError(f'{name} must be >= 0, got {getattr(self, name)}')
        for name in ('fg_weight', 'fg_bd_gate', 'fg_min_valid'):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f'{name} must be in [0, 1], got {getattr(self, name)}')
        for name in ('fg_radius_frac', 'fg_tau', 'refine_eps'):
            if getattr(self, name) <= 0.0:
                raise ValueError(f'{name} must be > 0, got {getattr(self, name)}')
        if self.seg_k <= 0.0:
            raise ValueError(f'seg_k must be > 0, got {self.seg_k}')
        if self.seg_min_size < 1:
            raise ValueError(f'seg_min_size must be >= 1, got {self.seg_min_size}')
        if self.work_width < 16:
            raise ValueError(f'work_width must be >= 16, got {self.work_width}')
        if not 0.0 <= self.min_region_area_frac < 1.0:
            raise ValueError(
                f'min_region_area_frac must be in [0, 1), got {self.min_region_area_frac}'
            )
        if not 0.0 <= self.min_saliency <= 1.0:
            raise ValueError(f'min_saliency must be in [0, 1], got {self.min_saliency}')
        if self.max_foci < 0:
            raise ValueError(f'max_foci must be >= 0, got {self.max_foci}')
        if not (self.use_rs or self.use_bd):
            raise ValueError('at least one of use_rs, use_bd must be True')

    @property
    def uses_depth_foreground(self) -> bool:
        """Whether the depth foreground enters the model (``'rgbd'`` with a non-zero weight)."""
        return self.model == 'rgbd' and (self.fg_weight > 0.0 or self.fg_bd_gate > 0.0)

    @property
    def refines(self) -> bool:
        """Whether the map is refined by the guided filter."""
        return self.model == 'rgbd' and self.refine_radius_frac > 0.0

    @classmethod
    def variant(cls, name: str, **kwargs: object) -> BdConfig:
        """Config of an ablation: ``'full'``, ``'rs_only'`` or ``'bd_only'``."""
        if name not in VARIANTS:
            raise ValueError(f'unknown variant {name!r}, expected one of {VARIANTS}')
        return cls(use_rs=name != 'bd_only', use_bd=name != 'rs_only', **kwargs)  # type: ignore[arg-type]

    @classmethod
    def paper(cls, variant: str = 'full', **kwargs: object) -> BdConfig:
        """The paper's model (Eqs. 1-8) with the parameters of :data:`PRE_TUNING_SEGMENTATION`."""
        return cls.variant(variant, **{'model': 'paper', **PRE_TUNING_SEGMENTATION, **kwargs})
