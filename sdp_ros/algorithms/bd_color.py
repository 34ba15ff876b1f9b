"""Colour delegation and primary saliency RS of the saliency model (Eqs. 1-3).

A region is salient when its colours differ from those of large, nearby regions. Each region
is represented by its delegated colours (the most frequent bins of its N^3-bin RGB histogram
covering a fraction phi of its area, each with its mean colour and frequency); the colour
distance D_c of two regions (Eq. 2) weights the pairwise distances of their delegated colours
by their frequencies, and RS (Eqs. 1, 3) sums D_c weighted by area and spatial proximity.
Colours are RGB in [0, 1]. Pure: no rclpy, no message types.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.distance import cdist

__all__ = ['ColorDelegation', 'color_delegation', 'color_distance_matrix', 'primary_saliency']


@dataclass
class ColorDelegation:
    """Delegated colours of all regions, flattened and grouped by region.

    Attributes
    ----------
    region : (K,) int
        Region of each delegated colour (non-decreasing).
    color : (K, 3) float64
        Mean RGB (in [0, 1]) of the region's pixels in the bin.
    freq : (K,) float64
        Occurrence frequency f of the bin in its region (count / region area).
    bin : (K,) int
        Histogram bin index ``(r * N + g) * N + b``.
    """

    region: np.ndarray
    color: np.ndarray
    freq: np.ndarray
    bin: np.ndarray


def color_delegation(rgb01: np.ndarray, labels: np.ndarray, n_bins: int, phi: float,
                     n_regions: int | None = None) -> ColorDelegation:
    """Colour delegation of every region (paper, 'Primary saliency measure').

    Each RGB channel is quantised to ``n_bins`` levels; per region the N^3-bin histogram is
    sorted in non-increasing order and the shortest prefix of bins whose counts cover at least
    ``phi`` of the region's area is kept; each kept bin is represented by the mean colour of the
    region's pixels falling in it, with its occurrence frequency in the region.

    Parameters
    ----------
    rgb01 : (H, W, 3) float
        RGB in [0, 1].
    labels : (H, W) int
        Region ids 0..R-1.
    n_bins : int
        N.
    phi : float
        Coverage fraction.
    n_regions : int, optional
        R.

    Returns
    -------
    ColorDelegation
    """
    lab = np.asarray(labels).ravel()
    r = int(lab.max()) + 1 if n_regions is None else int(n_regions)
    px = np.asarray(rgb01, np.float64).reshape(-1, 3)
    q = np.minimum((px * n_bins).astype(np.int64), n_bins - 1)
    nb3 = n_bins ** 3
    b = (q[:, 0] * n_bins + q[:, 1]) * n_bins + q[:, 2]
    key = lab.astype(np.int64) * nb3 + b
    cnt = np.bincount(key, minlength=r * nb3).reshape(r, nb3)
    order = np.argsort(-cnt, axis=1, kind='stable')
    sc = np.take_along_axis(cnt, order, axis=1)
    before = np.cumsum(sc, axis=1) - sc
    area = cnt.sum(axis=1)
    keep = (before < phi * area[:, None] - 1e-9) & (sc > 0)
    reg, pos = np.nonzero(keep)
    bins = order[reg, pos]
    k_cnt = sc[reg, pos].astype(np.float64)
    # Mean colour of the pixels of each (region, bin) pair.
    keys = reg.astype(np.int64) * nb3 + bins
    sums = np.stack([np.bincount(key, weights=px[:, ch], minlength=r * nb3)[keys]
                     for ch in range(3)], axis=1)
    color = sums / k_cnt[:, None]
    freq = k_cnt / np.maximum(area[reg], 1)
    return ColorDelegation(region=reg, color=color, freq=freq, bin=bins)


def color_distance_matrix(deleg: ColorDelegation, n_regions: int) -> np.ndarray:
    """Region colour distance D_c(i, j) of Eq. (2) for all region pairs.

    ``D_c(i, j) = sum_p sum_q f(c_i^p) f(c_j^q) ||c_i^p - c_j^q||`` (Euclidean RGB in [0, 1]).

    Returns
    -------
    (R, R) float64
        Symmetric, zero diagonal not enforced (the diagonal is unused by Eq. 1).
    """
    c, f, reg = deleg.color, deleg.freq, deleg.region
    out = np.zeros((n_regions, n_regions), np.float64)
    if len(reg) == 0:
        return out
    new = np.r_[True, reg[1:] != reg[:-1]]
    starts = np.flatnonzero(new)
    group = np.cumsum(new) - 1  # region group of each delegated colour
    part = np.zeros((len(starts), len(starts)), np.float64)
    # Rows in chunks: memory O(chunk * K) instead of the (K, K, 3) difference array (K = all
    # delegated colours; a textured 160x120 frame has K ~ 11000, i.e. 3 GB and 40 s).
    chunk = 512
    for a in range(0, len(c), chunk):
        b = min(len(c), a + chunk)
        wd = cdist(c[a:b], c) * f[a:b, None] * f[None, :]
        np.add.at(part, group[a:b], np.add.reduceat(wd, starts, axis=1))
    out[np.ix_(reg[starts], reg[starts])] = part
    return out


def primary_saliency(dc: np.ndarray, area_ratio: np.ndarray, centroid: np.ndarray,
                     alpha: float) -> np.ndarray:
    """Primary saliency RS of every region (Eqs. 1 and 3), not normalised.

    ``RS(r_i) = sum_{j != i} AR(r_j) exp(-alpha D_s(r_i, r_j)) D_c(i, j)``.

    Parameters
    ----------
    dc : (R, R) float
        D_c from :func:`color_distance_matrix`.
    area_ratio : (R,) float
        AR(r_j), region area / image area.
    centroid : (R, 2) float
        Centroids in normalised coordinates (x/W, y/H); D_s is their Euclidean distance.
    alpha : float

    Returns
    -------
    (R,) float64
    """
    d = centroid[:, None, :] - centroid[None, :, :]
    ds = np.sqrt((d ** 2).sum(axis=2))
    w = area_ratio[None, :] * np.exp(-alpha * ds)
    np.fill_diagonal(w, 0.0)
    return (w * dc).sum(axis=1)
