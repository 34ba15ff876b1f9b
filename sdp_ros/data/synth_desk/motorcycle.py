"""Real stereo: OpenCV StereoSGBM on scikit-image's copy of the Middlebury 2014 Motorcycle pair.

Lets the nodes be fed real stereo in the same
:class:`~sdp_ros.data.synth_common.SynthFrame` convention as the synthetic desk scenes
(disparity ``d`` with ``Z = fx * T / d``, 0 = hole).
"""
from __future__ import annotations

from collections.abc import Iterator
import functools

import cv2
import numpy as np

from sdp_ros.data.synth_common import SynthCamera, SynthFrame
from sdp_ros.data.synth_desk.scene import BUMBLEBEE_CAMERA

# Middlebury calib.txt of Motorcycle (full size 2964 x 2000): cam0 fx = 3979.911 px,
# cx0 = 1244.772, cy = 1019.507, cam1 cx1 = 1369.115, doffs = cx1 - cx0 = 124.343 px,
# baseline = 193.001 mm. skimage.data.stereo_motorcycle() returns 741 x 500 images, i.e. the
# full-size images down-sampled by exactly 4 (2964 / 4 = 741, 2000 / 4 = 500) with
# downscale_local_mean; its docstring already quotes the quarter-size values. Pixel quantities
# scale by 1/4, the baseline (metres) does not:
MOTORCYCLE_FX_PX = 3979.911 / 4.0          # = 994.978 px
MOTORCYCLE_CX_PX = 1244.772 / 4.0          # = 311.193 px
MOTORCYCLE_CY_PX = 1019.507 / 4.0          # = 254.877 px
MOTORCYCLE_DOFFS_PX = 124.343 / 4.0        # = 31.086 px (principal point offset cx1 - cx0)
MOTORCYCLE_BASELINE_M = 0.193001
# Middlebury depth: Z = f * T / (d_img + doffs) where d_img = x_left - x_right is the image
# offset the GT map (and SGBM) measure. The frames carry d = d_img + doffs so that the
# stereo_msgs / SynthCamera convention Z = fx * T / d holds.


@functools.lru_cache(maxsize=4)
def _motorcycle_arrays(num_disparities: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    from skimage import data

    left, right, gt = data.stereo_motorcycle()
    left_bgr = np.ascontiguousarray(left[..., ::-1])
    right_bgr = np.ascontiguousarray(right[..., ::-1])
    block = 5
    sgbm = cv2.StereoSGBM_create(  # type: ignore[attr-defined]
        minDisparity=0, numDisparities=num_disparities, blockSize=block,
        P1=8 * 3 * block * block, P2=32 * 3 * block * block, disp12MaxDiff=1,
        uniquenessRatio=10, speckleWindowSize=100, speckleRange=2, preFilterCap=63,
        mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY)
    raw = sgbm.compute(left_bgr, right_bgr)                 # int16, 1/16 px, invalid < 0
    d_img = raw.astype(np.float32) / 16.0
    valid = raw > 0
    disp = np.where(valid, d_img + np.float32(MOTORCYCLE_DOFFS_PX), 0.0).astype(np.float32)
    gt = np.asarray(gt, dtype=np.float32)
    gt = np.where(np.isfinite(gt), gt + np.float32(MOTORCYCLE_DOFFS_PX), np.nan)
    for a in (left_bgr, disp, gt):
        a.setflags(write=False)
    return left_bgr, disp, gt.astype(np.float32)


def motorcycle_camera() -> SynthCamera:
    """Left camera of the quarter-size Middlebury 2014 Motorcycle pair."""
    return SynthCamera(width=741, height=500, fx=MOTORCYCLE_FX_PX, fy=MOTORCYCLE_FX_PX,
                       cx=MOTORCYCLE_CX_PX, cy=MOTORCYCLE_CY_PX,
                       frame_id=BUMBLEBEE_CAMERA.frame_id, baseline_m=MOTORCYCLE_BASELINE_M)


def motorcycle_ground_truth_disparity() -> np.ndarray:
    """Middlebury GT disparity of the Motorcycle pair in the frames' convention.

    Returns
    -------
    ndarray, shape (500, 741), float32
        ``d_gt + doffs`` pixels (so ``Z = fx * T / d``), NaN where Middlebury has no GT.
    """
    return _motorcycle_arrays(64)[2].copy()


def motorcycle(n_frames: int = 3, fps: float = 10.0, start_ns: int = 1_700_000_000_000_000_000,
               num_disparities: int = 64) -> tuple[SynthCamera, Iterator[SynthFrame]]:
    """Real stereo: StereoSGBM on the Middlebury 2014 Motorcycle pair (static camera).

    Parameters
    ----------
    n_frames : int
        The same pair is repeated with stamps ``start_ns + i / fps``.
    fps : float
        Frame rate, Hz.
    start_ns : int
        Stamp of frame 0, nanoseconds.
    num_disparities : int
        SGBM search range (multiple of 16; GT image offsets span 7.2-59.9 px).

    Returns
    -------
    camera : SynthCamera
        741 x 500, fx = fy = 994.978 px, T = 0.193001 m.
    frames : iterator of SynthFrame
        ``color_bgr`` = left image; ``disparity_px`` = SGBM disparity + doffs (0 = SGBM
        failure); ``depth_m = fx * T / disparity`` (NaN at holes); ``instance_mask`` zeros,
        ``salient_mask`` None, ``objects`` empty, ``meta = {'sequence': 'motorcycle'}``.
    """
    if n_frames < 1:
        raise ValueError('n_frames must be >= 1')
    if not fps > 0:
        raise ValueError('fps must be > 0')
    if num_disparities < 16 or num_disparities % 16:
        raise ValueError('num_disparities must be a positive multiple of 16')
    cam = motorcycle_camera()
    left_bgr, disp, _gt = _motorcycle_arrays(int(num_disparities))
    fT = cam.fx * cam.baseline_m
    with np.errstate(divide='ignore'):
        depth = np.where(disp > 0, fT / disp.astype(np.float64), np.nan).astype(np.float32)

    def frames() -> Iterator[SynthFrame]:
        for i in range(n_frames):
            yield SynthFrame(
                stamp_ns=int(start_ns + round(i * 1e9 / fps)), color_bgr=left_bgr.copy(),
                depth_m=depth.copy(), disparity_px=disp.copy(),
                instance_mask=np.zeros(disp.shape, np.uint16), salient_mask=None, objects=[],
                meta={'sequence': 'motorcycle'})

    return cam, frames()
