"""Ground truth of the ZED frames: person and clutter objects, HOG windows to person boxes.

People are listed (category ``'person'``) while at 2-20 m and visible, with the full-extent
(amodal) box of the silhouette clipped to the image; clutter items as ``'clutter'`` with the box
of their visible pixels. ``visible_fraction`` is visible pixels over the full projected area
(including any part outside the image).
"""
from __future__ import annotations

import numpy as np
from scipy import ndimage  # type: ignore[import-untyped]

from sdp_ros.data.synth_common import SynthObject
from sdp_ros.data.synth_zed.people import _Person
from sdp_ros.data.synth_zed.world import _World


def hog_window_to_person_box(rect) -> tuple[float, float, float, float]:
    """Person box inside an OpenCV HOG people-detector window.

    ``cv2.HOGDescriptor`` returns its 64x128 detection *window*, in which the (INRIA-style)
    person is ~96 px tall with 16 px margins above and below and ~38 px wide. Ground-truth boxes
    here are tight labeller boxes, so compare detections after removing the margins:
    ``(x + 0.2 w, y + 0.125 h, 0.6 w, 0.75 h)`` (fitted medians on these renders: 0.21, 0.13,
    0.56, 0.75).

    Parameters
    ----------
    rect : sequence of 4 numbers
        ``(x, y, w, h)`` window from ``detectMultiScale``, pixels.

    Returns
    -------
    tuple of float
        ``(x, y, w, h)`` of the person inside the window, pixels.
    """
    x, y, w, h = (float(v) for v in rect)
    return (x + 0.2 * w, y + 0.125 * h, 0.6 * w, 0.75 * h)


def _frame_objects(people: list[_Person], world: _World, first_clutter: int, inst: np.ndarray,
                   zbuf: np.ndarray, total: dict[int, int],
                   bboxes: dict[int, tuple[int, int, int, int]],
                   dists: dict[int, float]) -> list[SynthObject]:
    """Ground-truth objects of a frame from the outputs of ``_Renderer.render`` (instance mask,
    z-buffer, full projected areas ``total``, people's boxes and distances), as described in the
    module docstring; people first, then clutter."""
    counts = np.bincount(inst.ravel(), minlength=first_clutter + len(world.clutter_ids) + 1)
    objects: list[SynthObject] = []
    for p in people:
        if p.inst not in bboxes:
            continue
        dz = dists[p.inst]
        vis = int(counts[p.inst])
        if vis == 0 or not 2.0 <= dz <= 20.0:
            continue
        objects.append(SynthObject(p.inst, 'person', bboxes[p.inst], dz,
                                   min(1.0, vis / max(1, total[p.inst]))))
    if any(counts[first_clutter:] > 0):
        objects += _clutter_objects(inst, counts, world, zbuf, total)
    return objects


def _clutter_objects(inst: np.ndarray, counts: np.ndarray, world: _World, zbuf: np.ndarray,
                     total: dict[int, int]) -> list[SynthObject]:
    out: list[SynthObject] = []
    slices = ndimage.find_objects(inst)
    for c in world.clutter_ids:
        if c > len(slices) or counts[c] == 0 or slices[c - 1] is None:
            continue
        sy, sx = slices[c - 1]
        m = inst[sy, sx] == c
        zmed = float(np.median(zbuf[sy, sx][m]))
        out.append(SynthObject(c, 'clutter', (int(sx.start), int(sy.start),
                                              int(sx.stop - sx.start), int(sy.stop - sy.start)),
                               zmed, min(1.0, float(counts[c]) / total.get(c, 1))))
    return out
