"""Region geometry and the background distribution BD of the saliency model (Eqs. 4-7).

A region is likely background when it touches the image border over a long stretch, lies far
from the image centre and is not compact; BD combines the boundary connectivity (Eq. 7), the
distance to the centre (Eq. 6) and the roundness (Eq. 5), with the contour length from a
4-direction Cauchy-Crofton estimator (vectorised over all regions; a digital disc has roundness
close to 1) and centroids in normalised image coordinates (x / W, y / H). Pure: no rclpy, no
message types.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ['RegionStats', 'background_distribution', 'boundary_connectivity',
           'center_distance', 'region_perimeters', 'region_stats', 'roundness']


@dataclass
class RegionStats:
    """Geometry of the regions of a label image (working resolution).

    Attributes
    ----------
    area : (R,) float64
        A(r_i), pixels.
    centroid : (R, 2) float64
        Centroid (x / W, y / H), normalised image coordinates.
    perimeter : (R,) float64
        L_c(r_i), contour length in pixels (Crofton estimator, :func:`region_perimeters`).
    boundary_px : (R,) float64
        L_b(r_i), number of region pixels on the image boundary.
    """

    area: np.ndarray
    centroid: np.ndarray
    perimeter: np.ndarray
    boundary_px: np.ndarray


def region_perimeters(labels: np.ndarray, n_regions: int | None = None) -> np.ndarray:
    """Contour length L_c of every region (Eq. 5), vectorised over the label image.

    Cauchy-Crofton estimator with 4 directions: ``L = (pi / 8) * sum_theta d_theta * N_theta``,
    where ``N_theta`` counts the region's boundary crossings along the pixel lines of direction
    theta (0, 45, 90, 135 degrees; i.e. pairs of adjacent pixels with exactly one in the
    region) and ``d_theta`` is the line spacing (1 for the axes, 1/sqrt(2) for the diagonals).
    The outside of the image counts as background, so the image border is part of the
    contour. Asymptotically exact for discs (and unbiased over orientations), so a digital
    disc has roundness close to 1.

    Parameters
    ----------
    labels : (H, W) int
        Region ids 0..R-1.
    n_regions : int, optional
        R (defaults to ``labels.max() + 1``).

    Returns
    -------
    (R,) float64
        Perimeter in pixels.
    """
    lab = np.asarray(labels)
    r = int(lab.max()) + 1 if n_regions is None else int(n_regions)
    p = np.pad(lab, 1, mode='constant', constant_values=-1).astype(np.int64)
    total = np.zeros(r + 1, np.float64)
    inv_sqrt2 = 1.0 / np.sqrt(2.0)
    pairs = (
        (p[:, :-1], p[:, 1:], 1.0),  # horizontal lines
        (p[:-1, :], p[1:, :], 1.0),  # vertical lines
        (p[:-1, :-1], p[1:, 1:], inv_sqrt2),  # 45-degree lines
        (p[:-1, 1:], p[1:, :-1], inv_sqrt2),  # 135-degree lines
    )
    for a, b, spacing in pairs:
        diff = a != b
        cross = np.concatenate([a[diff], b[diff]]) + 1  # -1 (outside) -> bin 0
        total += spacing * np.bincount(cross, minlength=r + 1)[:r + 1]
    return (np.pi / 8.0) * total[1:]


def region_stats(labels: np.ndarray, n_regions: int | None = None) -> RegionStats:
    """Area, normalised centroid, perimeter and boundary pixel count of every region.

    Parameters
    ----------
    labels : (H, W) int
        Region ids 0..R-1.
    n_regions : int, optional
        R (defaults to ``labels.max() + 1``).

    Returns
    -------
    RegionStats
    """
    lab = np.asarray(labels)
    h, w = lab.shape
    r = int(lab.max()) + 1 if n_regions is None else int(n_regions)
    flat = lab.ravel()
    area = np.bincount(flat, minlength=r).astype(np.float64)
    ys, xs = np.divmod(np.arange(h * w), w)
    sa = np.maximum(area, 1.0)
    cx = np.bincount(flat, weights=(xs + 0.5) / w, minlength=r) / sa
    cy = np.bincount(flat, weights=(ys + 0.5) / h, minlength=r) / sa
    edge = np.zeros((h, w), bool)
    edge[0, :] = edge[-1, :] = edge[:, 0] = edge[:, -1] = True
    lb = np.bincount(lab[edge], minlength=r).astype(np.float64)
    return RegionStats(area=area, centroid=np.stack([cx, cy], axis=1),
                       perimeter=region_perimeters(lab, r), boundary_px=lb)


def roundness(area: np.ndarray, perimeter: np.ndarray) -> np.ndarray:
    """Region roundness rd = 4 pi A / L_c^2 (Eq. 5), clipped to [0, 1] (1 if L_c == 0)."""
    a = np.asarray(area, np.float64)
    per = np.asarray(perimeter, np.float64)
    rd = np.ones_like(a)
    ok = per > 0
    rd[ok] = 4.0 * np.pi * a[ok] / per[ok] ** 2
    return np.clip(rd, 0.0, 1.0)


def boundary_connectivity(boundary_px: np.ndarray, area: np.ndarray) -> np.ndarray:
    """Boundary connectivity BC = L_b / sqrt(A) (Eq. 7), L_b in boundary pixels."""
    return np.asarray(boundary_px, np.float64) / np.sqrt(np.maximum(area, 1.0))


def center_distance(centroid: np.ndarray) -> np.ndarray:
    """DC, distance of normalised centroids (x/W, y/H) to the image centre (0.5, 0.5)."""
    return np.hypot(centroid[:, 0] - 0.5, centroid[:, 1] - 0.5)


def background_distribution(stats: RegionStats, beta: float) -> np.ndarray:
    """Background distribution BD of every region (Eqs. 4-7), not normalised.

    ``omega_BD = 1 - exp(-(BC / delta_BC + DC / delta_DC))`` (Eq. 6) with delta_BC, delta_DC
    set to the maxima of BC and DC over the image's regions (1 if the maximum is 0), and
    ``BD = omega_BD * exp(-beta * rd)`` (Eq. 4).

    Parameters
    ----------
    stats : RegionStats
    beta : float

    Returns
    -------
    (R,) float64
    """
    bc = boundary_connectivity(stats.boundary_px, stats.area)
    dc = center_distance(stats.centroid)
    d_bc = float(bc.max()) if bc.size and bc.max() > 0 else 1.0
    d_dc = float(dc.max()) if dc.size and dc.max() > 0 else 1.0
    w_bd = 1.0 - np.exp(-(bc / d_bc + dc / d_dc))
    return w_bd * np.exp(-beta * roundness(stats.area, stats.perimeter))
