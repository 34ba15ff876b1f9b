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

from sdp_ros.algorithms.discovery import DiscoveryConfig
from sdp_ros.algorithms.salient_regions import _Region
from sdp_ros.algorithms.segment_selection import (
    _candidates_multi,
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


def test_defaults_are_the_papers_thirty_percent_and_one_pixel() -> None:
    labels, region = _segments_with_inside([29, 30, 31])
    sel = select_segments(labels, region)
    assert sel.shape == (4,) and _as_set(sel) == {2, 3}
    one = np.zeros((3, 3), np.int32)
    one[1, 1] = 1  # a 1-px segment fully inside: a 1-px candidate, kept by default
    (cand,) = candidates_from_regions(one, [one == 1])
    np.testing.assert_array_equal(cand, one == 1)
    (cand,) = candidates_from_regions(labels, [region])
    np.testing.assert_array_equal(cand, (labels == 2) | (labels == 3))


def test_absent_label_ids_are_never_selected_and_not_counted() -> None:
    # Labels 0, 1, 3 (2 and 4 absent, e.g. after a working-resolution resize): an absent id
    # has no pixel inside, so it is not selected, and a candidate counts only real segments.
    labels = np.zeros((10, 20), np.int32)
    labels[:, 5:10] = 1
    labels[:, 10:] = 3
    region = np.zeros(labels.shape, bool)
    region[:, 4:12] = True
    sel = select_segments(labels, region, 0.3)
    assert sel.shape == (4,) and _as_set(sel) == {1}
    sel = select_segments(labels, region, 0.3, seg_area=np.bincount(labels.ravel()))
    assert _as_set(sel) == {1}
    (masks,), (counts,) = _candidates_multi([labels], [_Region(0, 0, region)], 0.3, 1)
    assert counts == [1] and np.array_equal(masks[0], labels == 1)


def test_candidate_rule_one_pixel_overlap_and_min_area_boundary() -> None:
    labels, region = _segments_with_inside([0, 1, 0])
    # overlap -> 0: a single pixel inside selects its segment (100 px)
    (cand,) = candidates_from_regions(labels, [region], 1e-9)
    np.testing.assert_array_equal(cand, labels == 2)
    # min_area_px at the candidate's area keeps it, one more drops it
    assert len(candidates_from_regions(labels, [region], 1e-9, min_area_px=100)) == 1
    assert candidates_from_regions(labels, [region], 1e-9, min_area_px=101) == []
    assert ref_candidates(labels, [region], 1e-9, 101) == []


def test_candidates_of_several_segmentations_and_many_labels() -> None:
    # 257 segments (ids up to 256: more than a uint8 lookup table holds), one segmentation
    # without any candidate before one with candidates, a 1-pixel image, no segmentation.
    h, w = 16, 20
    many = np.arange(1, h * w + 1, dtype=np.int32).reshape(h, w)
    many[many > 256] = 256
    assert int(many.max()) == 256
    rng = np.random.default_rng(1)
    yy, xx = np.mgrid[0:h, 0:w]
    regions = [(yy - rng.uniform(0, h)) ** 2 + (xx - rng.uniform(0, w)) ** 2 <= 9.0
               for _ in range(4)]
    regions.append(yy >= 13)  # 60 of the 65 px of segment 256: selects it
    got = candidates_from_regions(many, regions, 0.3)
    want = ref_candidates(many, regions, 0.3, 1)
    assert len(got) == len(want) == 5
    assert want[-1][15, 19] and not want[-1][12, 0]
    for a, b in zip(got, want, strict=True):
        np.testing.assert_array_equal(a, b)
    none = np.zeros((h, w), np.int32)  # only label 0: nothing to select
    regs = [_Region(0, 0, r) for r in regions]
    outs, counts = _candidates_multi([none, many], regs, 0.3, 1)
    assert outs[0] == [] and counts[0] == []
    assert len(outs[1]) == 5
    for a, b in zip(outs[1], want, strict=True):
        np.testing.assert_array_equal(a, b)
    (tiny,) = candidates_from_regions(np.ones((1, 1), np.int32), [np.ones((1, 1), bool)])
    assert tiny.shape == (1, 1) and tiny[0, 0]
    assert _candidates_multi([], regs, 0.3, 1) == ([], [])
    # an empty image with an (empty) region: no candidate, no error
    assert candidates_from_regions(np.zeros((0, 4), np.int32), [np.zeros((0, 4), bool)]) == []
