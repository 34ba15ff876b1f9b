"""VOCUS2 bottom-up saliency (Frintrop, Werner, Martin Garcia, CVPR 2015), as used in Sec. III-A
of "Saliency-based Object Discovery on RGB-D Data with a Late-Fusion Approach" (ICRA 2015).

Pure module (no rclpy). Own re-implementation; parameter names and defaults follow the public
C++ code (``VOCUS2_Cfg``):

* colour space ``OPPONENT_CODI``: intensity ``I = (B + G + R) / (3 * 255)``, red-green
  ``RG = (R - G) / 255``, blue-yellow ``BY = (B - (R + G) / 2) / 255``;
* twin pyramids in the ``NEW`` structure (the library default): a centre Gaussian scale space
  built like Lowe's (octaves of ``n_scales`` scales, base smoothing ``center_sigma``) and, for
  every centre layer, a surround layer obtained by additionally smoothing it with
  ``sqrt(surround_sigma**2 - center_sigma**2) * 2**(s / n_scales)``;
* octaves ``start_layer = 0`` .. ``stop_layer = 4`` (5 octaves) x ``n_scales = 2`` scales;
* centre-surround contrast (Difference of Gaussians) on-off ``max(c - s, 0)`` and off-on
  ``max(s - c, 0)`` per channel and layer;
* fusion by arithmetic mean at every level: layers -> 6 feature maps, on/off pairs -> 3
  conspicuity maps (I, RG, BY), conspicuity maps -> saliency; min-max normalised to [0, 1];
* no orientation channel (the paper: orientation highlights object boundaries).

Presets: the library default is ``center_sigma = 3``, ``surround_sigma = 13`` (``msra_cfg.xml``,
salient-object benchmarks). For cluttered indoor scenes the VOCUS2 distribution ships
``coffee_cfg.xml`` (the Coffee Machine sequence of the ICRA paper): ``center_sigma = 2``,
``surround_sigma = 6`` -- available as :meth:`Vocus2Config.cluttered_indoor`.

Implementation notes (speed; all documented deviations are numerically small):

* Because every fusion is an arithmetic mean and the up-sampling is linear,
  ``mean(on_off) + mean(off_on) = mean(|c - s|)``; the saliency map is therefore computed as
  ``sal = mean_layers(upsample(sum_channels |c - s|)) / 6`` (exactly the VOCUS2 fusion
  tree, see :func:`vocus2_saliency_reference` for the literal per-feature-map version).
* With ``fast=True`` (default) Gaussian blurs with a large sigma are done on a 2x/4x
  decimated copy of the (already smooth) layer and resized back (bilinear). This is the
  only approximation; the tests bound its difference to the exact computation.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import cv2
import numpy as np

from sdp_ros.algorithms.params import param

__all__ = [
    'Vocus2Config',
    'opponent_planes',
    'vocus2_saliency',
    'vocus2_saliency_reference',
]


@dataclass(frozen=True)
class Vocus2Config:
    """VOCUS2 parameters (defaults = ``VOCUS2_Cfg()`` of the public C++ code).

    Attributes
    ----------
    center_sigma : float
        Base smoothing of the centre pyramid, pixels of the respective octave (default 3).
    surround_sigma : float
        Total smoothing of the surround pyramid, pixels (default 13). Must exceed
        ``center_sigma``.
    n_scales : int
        Scales per octave (default 2).
    start_layer, stop_layer : int
        First and last octave used (defaults 0 and 4, i.e. 5 octaves). Octaves are limited to
        ``floor(log2(min(H, W)))`` as in the library.
    fast : bool
        Compute large-sigma blurs on decimated images (see module notes). Default True.
    """

    center_sigma: float = param(3.0, 'VOCUS2 centre smoothing: base sigma of the centre '
                                'pyramid, pixels of each octave (Frintrop et al. CVPR 2015; '
                                'cluttered-indoor preset: 2)', min=0.0, max=100.0)
    surround_sigma: float = param(13.0, 'VOCUS2 surround smoothing: total sigma of the '
                                  'surround pyramid, pixels, > the centre sigma (cluttered-'
                                  'indoor preset: 6)', min=0.0, max=1000.0)
    n_scales: int = 2
    start_layer: int = 0
    stop_layer: int = 4
    fast: bool = True

    def __post_init__(self) -> None:
        if not self.center_sigma > 0:
            raise ValueError(f'center_sigma must be > 0, got {self.center_sigma}')
        if not self.surround_sigma > self.center_sigma:
            raise ValueError(
                f'surround_sigma ({self.surround_sigma}) must be > center_sigma '
                f'({self.center_sigma})')
        if self.n_scales < 1:
            raise ValueError(f'n_scales must be >= 1, got {self.n_scales}')
        if self.start_layer < 0:
            raise ValueError(f'start_layer must be >= 0, got {self.start_layer}')
        if self.stop_layer < self.start_layer:
            raise ValueError(
                f'stop_layer ({self.stop_layer}) must be >= start_layer ({self.start_layer})')

    @classmethod
    def cluttered_indoor(cls, **kw: object) -> Vocus2Config:
        """Preset of VOCUS2's ``coffee_cfg.xml`` (cluttered indoor scenes): sigmas 2 / 6."""
        args: dict[str, object] = {'center_sigma': 2.0, 'surround_sigma': 6.0}
        args.update(kw)
        return cls(**args)  # type: ignore[arg-type]


# rows: I, RG, BY; columns: B, G, R
_OPP = np.array([[1.0 / 765, 1.0 / 765, 1.0 / 765],
                 [0.0, -1.0 / 255, 1.0 / 255],
                 [1.0 / 255, -0.5 / 255, -0.5 / 255]], np.float32)


def opponent_planes(bgr: np.ndarray) -> np.ndarray:
    """Opponent colour space of VOCUS2 (``OPPONENT_CODI``).

    Parameters
    ----------
    bgr : (H, W, 3) uint8
        Colour image, BGR.

    Returns
    -------
    (H, W, 3) float32
        Channels ``I = (B+G+R)/765`` in [0, 1], ``RG = (R-G)/255`` and
        ``BY = (B - (R+G)/2)/255`` in [-1, 1].
    """
    if bgr.ndim != 3 or bgr.shape[2] != 3:
        raise ValueError(f'expected (H, W, 3) BGR image, got shape {bgr.shape}')
    out = cv2.transform(bgr.astype(np.float32), _OPP)
    return out


def _blur(img: np.ndarray, sigma: float, fast: bool) -> np.ndarray:
    """Gaussian blur (BORDER_REPLICATE); large sigmas on a decimated copy when ``fast``."""
    if sigma <= 0:
        return img
    h, w = img.shape[:2]
    f = 1
    if fast:
        # decimate while the residual sigma stays >= 3 px and the image stays >= 8 px
        while sigma / (2 * f) >= 3.0 and min(h, w) // (2 * f) >= 8:
            f *= 2
    if f == 1:
        return cv2.GaussianBlur(img, (0, 0), sigmaX=sigma, sigmaY=sigma,
                                borderType=cv2.BORDER_REPLICATE)
    small = cv2.resize(img, (max(1, w // f), max(1, h // f)), interpolation=cv2.INTER_AREA)
    # INTER_AREA is a box pre-filter of width f: variance (f^2 - 1) / 12 per axis
    s_eff = math.sqrt(max(sigma * sigma - (f * f - 1) / 12.0, 1e-6)) / f
    small = cv2.GaussianBlur(small, (0, 0), sigmaX=s_eff, sigmaY=s_eff,
                             borderType=cv2.BORDER_REPLICATE)
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)


def _half(img: np.ndarray) -> np.ndarray:
    """Nearest-neighbour 2x subsampling to ``(cols // 2, rows // 2)`` as in VOCUS2."""
    h, w = img.shape[:2]
    return np.ascontiguousarray(img[0:2 * (h // 2):2, 0:2 * (w // 2):2])


def _center_pyramid(planes: np.ndarray, cfg: Vocus2Config) -> list[list[np.ndarray]]:
    """Centre scale space (VOCUS2 ``build_multiscale_pyr``, Lowe 2004 style).

    Returns ``pyr[o][s]`` for the used octaves ``o`` and scales ``s < n_scales``
    (plus the extra scale ``s = n_scales`` used to seed the next octave). Octave ``o``
    (counted from ``start_layer``) is sampled at ``1 / 2**o`` of the (start-layer) input,
    except that with ``fast`` octave 0 is sampled at 1/2 (it is smoothed by
    ``sigma >= center_sigma`` pixels, so a half-rate grid represents it well); sigmas are
    converted to the grid's pixels.
    """
    sigma = float(cfg.center_sigma)
    n = cfg.n_scales
    h, w = planes.shape[:2]
    max_oct = min(int(math.log2(max(1, min(h, w)))), cfg.stop_layer) + 1
    tmp = planes
    for _ in range(cfg.start_layer):
        tmp = _half(_blur(tmp, 2.0 * sigma, cfg.fast))
    pre_var = 0.0  # variance already applied to tmp, in pixels of the octave-0 grid
    if cfg.fast and min(tmp.shape[:2]) >= 16:
        tmp = cv2.pyrDown(tmp)  # 5-tap binomial: variance 1 px^2 at input resolution
        grid = 2.0
        pre_var = 1.0
    else:
        grid = 1.0
    pyr: list[list[np.ndarray]] = []
    for o in range(max(0, max_oct - cfg.start_layer)):
        # k: octave pixels per grid pixel (1 except for the decimated octave 0)
        k = grid if o == 0 else 1.0
        layer: list[np.ndarray] = []
        sig_prev = 0.0
        for s in range(n + 1):
            sig_total = (2.0 ** (s / n)) * sigma
            if o == 0 and s == 0:
                sd = math.sqrt(max(sig_total * sig_total - pre_var, 0.0)) / k
                layer.append(_blur(tmp, sd, cfg.fast))
                sig_prev = sig_total
            elif s == 0:
                prev = pyr[o - 1][n]
                layer.append(prev if (o == 1 and grid == 2.0) else _half(prev))
                sig_prev = sigma
            else:
                sig_diff = math.sqrt(sig_total * sig_total - sig_prev * sig_prev)
                layer.append(_blur(layer[s - 1], sig_diff / k, cfg.fast))
                sig_prev = sig_total
        pyr.append(layer)
    return pyr


def _center_surround(bgr: np.ndarray,
                     cfg: Vocus2Config) -> list[tuple[np.ndarray, np.ndarray]]:
    """Centre and surround layers ``(c, s)``, each (h_l, w_l, 3) float32, ``o * n + s`` order."""
    planes = opponent_planes(bgr)
    pyr = _center_pyramid(planes, cfg)
    h0 = planes.shape[0] >> cfg.start_layer
    adapted = math.sqrt(cfg.surround_sigma ** 2 - cfg.center_sigma ** 2)
    out: list[tuple[np.ndarray, np.ndarray]] = []
    for o, layer in enumerate(pyr):
        k = (h0 >> o) / layer[0].shape[0] if o == 0 else 1.0
        for s in range(cfg.n_scales):
            c = layer[s]
            sur = _blur(c, adapted * (2.0 ** (s / cfg.n_scales)) / k, cfg.fast)
            out.append((c, sur))
    return out


def _normalise(sal: np.ndarray) -> np.ndarray:
    mi = float(sal.min())
    ma = float(sal.max())
    if ma - mi <= 1e-6:  # no contrast (float round-off only)
        return np.zeros_like(sal, dtype=np.float32)
    return ((sal - mi) * np.float32(1.0 / (ma - mi))).astype(np.float32)


def vocus2_saliency(bgr: np.ndarray, cfg: Vocus2Config | None = None) -> np.ndarray:
    """VOCUS2 saliency map ``sal(x, y)`` (paper Sec. III-A).

    Parameters
    ----------
    bgr : (H, W, 3) uint8
        Colour image, BGR.
    cfg : Vocus2Config, optional
        Parameters; library defaults when omitted.

    Returns
    -------
    (H, W) float32
        Saliency in [0, 1] (min-max normalised; all zeros for a constant image), at input size.
    """
    cfg = cfg or Vocus2Config()
    h, w = bgr.shape[:2]
    layers = _center_surround(bgr, cfg)
    if not layers:
        return np.zeros((h, w), np.float32)
    h0, w0 = layers[0][0].shape[:2]
    ones = np.ones((1, 3), np.float32)
    # on-off + off-on summed over the 3 channels = sum_c |c - s|; accumulate coarse to fine
    acc: np.ndarray | None = None
    for c, sur in reversed(layers):
        m = cv2.transform(cv2.absdiff(c, sur), ones)
        if acc is None:
            acc = m
        else:
            if acc.shape != m.shape:
                acc = cv2.resize(acc, (m.shape[1], m.shape[0]), interpolation=cv2.INTER_CUBIC)
            acc += m
    assert acc is not None
    if acc.shape != (h0, w0):
        acc = cv2.resize(acc, (w0, h0), interpolation=cv2.INTER_CUBIC)
    acc *= np.float32(1.0 / (6.0 * len(layers)))
    sal = _normalise(acc)
    if sal.shape != (h, w):
        sal = cv2.resize(sal, (w, h), interpolation=cv2.INTER_CUBIC)
        sal = np.clip(sal, 0.0, 1.0)
    return sal


def vocus2_saliency_reference(bgr: np.ndarray, cfg: Vocus2Config | None = None) -> np.ndarray:
    """Literal VOCUS2 fusion tree (slow reference for tests; same pyramids).

    On-off / off-on maps per channel and layer -> 6 feature maps (mean over layers, resized
    to the finest layer, cubic) -> 3 conspicuity maps (mean of on-off and off-on) ->
    saliency (mean) -> min-max normalisation -> resize to input (cubic).
    """
    cfg = cfg or Vocus2Config()
    h, w = bgr.shape[:2]
    layers = [c - sur for c, sur in _center_surround(bgr, cfg)]
    h0, w0 = layers[0].shape[:2]

    def fuse(maps: list[np.ndarray]) -> np.ndarray:
        acc = np.zeros((h0, w0), np.float32)
        for m in maps:
            if m.shape != acc.shape:
                m = cv2.resize(m, (w0, h0), interpolation=cv2.INTER_CUBIC)
            acc = acc + m
        return acc / np.float32(len(maps))

    consp = []
    for ch in range(3):
        on_off = [np.maximum(d[..., ch], 0.0) for d in layers]
        off_on = [np.maximum(-d[..., ch], 0.0) for d in layers]
        consp.append(fuse([fuse(on_off), fuse(off_on)]))
    sal = _normalise(fuse(consp))
    if sal.shape != (h, w):
        sal = np.clip(cv2.resize(sal, (w, h), interpolation=cv2.INTER_CUBIC), 0.0, 1.0)
    return sal
