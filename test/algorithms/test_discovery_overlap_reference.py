"""The Sec. III-C candidate rule of the late-fusion discovery paper against a slow reference.

Rule (ICRA 2015, Sec. III-C): the candidate of a salient region ``s`` is the union of the
segments that overlap ``s`` by at least ``o = 30 %`` of the *segment's* area; label 0 (no
segment) is never selected; identical candidates are merged and candidates smaller than
``min_area_px`` dropped (``sdp_ros.algorithms.discovery``). The reference below counts pixels
in Python loops and compares with exact fractions, so "at least 30 %" means exactly that; the
boundary tests put a segment at exactly 30 %, one pixel below and one pixel above. Fast.
"""
from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from sdp_ros.algorithms.discovery import (
    DiscoveryConfig,
    candidates_from_regions,
    select_segments,
)


def ref_select(labels: np.ndarray, region: np.ndarray, overlap: float) -> set[int]:
    """Labels (>= 1) with inside / area >= overlap, inside > 0; exact arithmetic."""
    o = Fraction(str(overlap))
    area: dict[int, int] = {}
    inside: dict[int, int] = {}
    for y in range(labels.shape[0]):
        for x in range(labels.shape[1]):
            k = int(labels[y, x])
            area[k] = area.get(k, 0) + 1
            if region[y, x]:
                inside[k] = inside.get(k, 0) + 1
    return {k for k in area if k != 0 and inside.get(k, 0) > 0
            and Fraction(inside.get(k, 0), area[k]) >= o}


def ref_candidates(labels: np.ndarray, regions: list[np.ndarray], overlap: float,
                   min_area_px: int) -> list[np.ndarray]:
    out, seen = [], set()
    for region in regions:
        sel = ref_select(labels, region, overlap)
        mask = np.isin(labels, sorted(sel))
        if int(mask.sum()) < max(1, min_area_px) or frozenset(sel) in seen:
            continue
        seen.add(frozenset(sel))
        out.append(mask)
    return out


def _as_set(sel: np.ndarray) -> set[int]:
    return {int(k) for k in np.flatnonzero(sel)}


def _segments_with_inside(counts: list[int], area: int = 100) -> tuple[np.ndarray, np.ndarray]:
    """Segments 1..n of ``area`` px each (rows of a 10-px-high strip) and a region holding
    ``counts[k]`` pixels of segment k + 1."""
    n = len(counts)
    width = area // 10
    labels = np.repeat(np.arange(1, n + 1, dtype=np.int32), width)[None, :].repeat(10, axis=0)
    region = np.zeros(labels.shape, bool)
    for k, c in enumerate(counts):
        idx = np.flatnonzero(labels.ravel() == k + 1)[:c]
        region.ravel()[idx] = True
    return labels, region


def test_overlap_boundary_exactly_thirty_percent_is_selected() -> None:
    # 29, 30 and 31 of 100 px inside: below, at and above o = 30 %.
    labels, region = _segments_with_inside([29, 30, 31])
    assert _as_set(select_segments(labels, region, 0.3)) == {2, 3}
    assert ref_select(labels, region, 0.3) == {2, 3}
    # Same with 3 of 10 px (a small segment) and 30 % of 1000 px.
    for area, at in ((10, 3), (1000, 300)):
        labels, region = _segments_with_inside([at - 1, at, at + 1], area=area)
        assert _as_set(select_segments(labels, region, 0.3)) == {2, 3}, area
    # Through the candidate builder: the segment at exactly 30 % is part of the candidate.
    labels, region = _segments_with_inside([30, 0])
    (cand,) = candidates_from_regions(labels, [region], 0.3)
    np.testing.assert_array_equal(cand, labels == 1)


@pytest.mark.parametrize('overlap, counts, want', [
    (1.0, [100, 99], {1}),          # o = 100 %: only fully inside segments
    (0.5, [49, 50, 51], {2, 3}),
    (1e-9, [0, 1], {2}),            # any overlap at all, but never an untouched segment
])
def test_overlap_boundary_other_values(overlap: float, counts: list[int],
                                       want: set[int]) -> None:
    labels, region = _segments_with_inside(counts)
    assert _as_set(select_segments(labels, region, overlap)) == want
    assert ref_select(labels, region, overlap) == want


def test_overlap_is_relative_to_the_segment_not_the_region() -> None:
    # A big region swallowing 30 % of a big segment selects it; a small segment fully inside
    # a region that is mostly elsewhere is selected too (the region's area plays no part).
    labels = np.zeros((10, 60), np.int32)
    labels[:, :50] = 1   # 500 px
    labels[:, 50:52] = 2  # 20 px
    region = np.zeros_like(labels, bool)
    region[:, 35:52] = True  # 150 px of segment 1 (30 %), all of segment 2
    assert _as_set(select_segments(labels, region, 0.3)) == {1, 2}
    region[0, 35] = False  # 149 px: 29.8 %
    assert _as_set(select_segments(labels, region, 0.3)) == {2}


def test_label_zero_is_never_selected() -> None:
    labels = np.zeros((6, 6), np.int32)
    labels[:3] = 1
    region = np.ones((6, 6), bool)
    assert _as_set(select_segments(labels, region, 0.3)) == {1}
    assert _as_set(select_segments(np.zeros((4, 4), np.int32), region[:4, :4], 1e-9)) == set()


@pytest.mark.parametrize('seed', range(6))
def test_select_and_candidates_match_reference_on_random_inputs(seed: int) -> None:
    rng = np.random.default_rng(seed)
    h, w = 20, 28
    coarse = rng.integers(0, 9, (h // 4 + 1, w // 4 + 1))
    labels = np.kron(coarse, np.ones((4, 4), np.int64))[:h, :w].astype(np.int32)
    labels[rng.random((h, w)) < 0.05] = int(rng.integers(0, 9))  # ragged segments
    yy, xx = np.mgrid[0:h, 0:w]
    regions = []
    for _ in range(8):
        cy, cx, r = rng.uniform(0, h), rng.uniform(0, w), rng.uniform(2, 9)
        regions.append((yy - cy) ** 2 + (xx - cx) ** 2 <= r ** 2)
    regions.append(regions[0].copy())  # a duplicate region gives a duplicate candidate
    for overlap in (0.3, 0.5, 0.8):
        for region in regions:
            got = _as_set(select_segments(labels, region, overlap))
            assert got == ref_select(labels, region, overlap), (seed, overlap)
        for min_area in (1, 40):
            got_c = candidates_from_regions(labels, regions, overlap, min_area)
            want_c = ref_candidates(labels, regions, overlap, min_area)
            assert len(got_c) == len(want_c), (seed, overlap, min_area)
            for a, b in zip(got_c, want_c, strict=True):
                np.testing.assert_array_equal(a, b)


def test_config_overlap_range_boundaries() -> None:
    assert DiscoveryConfig().overlap == 0.3  # the paper's o
    DiscoveryConfig(overlap=1.0)
    DiscoveryConfig(overlap=1e-9)
    for bad in (0.0, -0.1, 1.0 + 1e-9):
        with pytest.raises(ValueError, match=r'overlap must be in \(0, 1\]'):
            DiscoveryConfig(overlap=bad)
