"""SDP border band: the sensor's invalid strip is no object, an object reaching the border is
kept whole (issue 25 point 2)."""
from __future__ import annotations

import numpy as np

from sdp_ros.algorithms.sdp import run_sdp
from sdp_ros.algorithms.sdp_config import SdpConfig
from sdp_ros.algorithms.sdp_invalid_depth import band_widths

H, W = 480, 640  # Kinect-like VGA: gamma 2
STRIP = 8  # the Kinect's invalid strip along the left border, full-resolution px


def corridor(person_x: int, strip_over_person: bool) -> tuple[np.ndarray, tuple]:
    """Wall at 4 m, a person (1.5 m) from column ``person_x``, NaN strip at the left border;
    ``strip_over_person``: the strip also covers the person's rows (no depth there either)."""
    d = np.full((H, W), 4.0, np.float32)
    person = (person_x, 60, 120, 400)
    x, y, w, h = person
    d[y:y + h, x:x + w] = 1.5
    d[:, :STRIP] = np.nan
    if not strip_over_person:
        d[y:y + h, x:STRIP] = 1.5
    return d, person


def inside(roi: tuple, box: tuple) -> bool:
    return (roi[0] <= box[0] and roi[1] <= box[1] and roi[0] + roi[2] >= box[0] + box[2]
            and roi[1] + roi[3] >= box[1] + box[3])


def test_band_widths_per_row_and_side():
    band = np.zeros((3, 10), bool)
    band[0, :4] = True
    band[1, 7:] = True
    band[2, :] = True
    left, right = band_widths(band)
    assert left.tolist() == [4, 0, 10] and right.tolist() == [0, 3, 10]


def test_person_in_the_sensor_strip_reaches_the_border():
    d, person = corridor(0, strip_over_person=True)
    dbg = run_sdp(d)
    assert dbg.band is not None and dbg.band[:, 0].all()  # the strip is recognised
    assert len(dbg.rois) == 1 and dbg.rois[0][0] == 0 and inside(dbg.rois[0], person)


def test_person_with_valid_depth_at_the_border_next_to_the_strip():
    d, person = corridor(0, strip_over_person=False)
    assert np.isfinite(d[100, :STRIP]).all() and np.isnan(d[10, :STRIP]).all()
    dbg = run_sdp(d)
    assert len(dbg.rois) == 1 and dbg.rois[0][0] == 0 and inside(dbg.rois[0], person)


def test_strip_next_to_background_stays_out_of_the_roi():
    # The same strip with the person 100 px from it: the band is background, so the ROI
    # does not stretch over it (the person's own left side bounds it).
    d, person = corridor(100, strip_over_person=True)
    dbg = run_sdp(d, SdpConfig(margin_px_per_m=0.0))
    assert len(dbg.rois) == 1 and inside(dbg.rois[0], person)
    assert dbg.rois[0][0] >= 100 - 2 * 2
    # and a right-border strip beside a person touching it extends to the right border
    d = np.full((H, W), 4.0, np.float32)
    d[60:460, W - 120:] = 1.5
    d[:, W - 12:] = np.nan
    rois = run_sdp(d).rois
    assert len(rois) == 1 and rois[0][0] + rois[0][2] == W

