# Parameters of sdp_node (sdp_ros/nodes/sdp_node.py); defaults = the code's (SdpConfig: the
# paper's values where it has one - Chan, Taylor & Riek, IROS 2017 - else what measured best on
# the real dev sets, docs/results/sdp.md). The paper's literal algorithm: roi_mode: paper,
# eq1_shifted_grid: false, border_band_frac: 0.0, far_hole_size: 5. Usage (ZED):
#   ros2 run sdp_ros sdp_node --ros-args --params-file config/sdp.yaml \
#     -r color/image:=/zed/zed_node/rgb/color/rect/image \
#     -r color/camera_info:=/zed/zed_node/rgb/color/rect/camera_info \
#     -r depth/image:=/zed/zed_node/depth/depth_registered
# depth_mode ('depth' or 'disparity') is chosen per camera on the command line.
# Keyed '/**' (every node name), so that a renamed node (-r __node:=front_sdp) or a
# namespaced one (-r __ns:=/front) still gets these values.
/**:
  ros__parameters:
    # --- sdp_node
    # downscale factor gamma of the depth map (Sec. III-A); 0 = auto: round(width / 320), i.e. 4
    #   at 1280x720 (the paper), 2 at 640x480 (range [0, 64])
    gamma: 0
    # depth step per downscaled pixel that is an edge at 1 m range, metres (scaled with depth by
    #   edge_mode; Sec. III-A, not given in the paper), > 0 (range [1e-06, 100])
    edge_threshold_m: 0.01
    # edge measure (Sec. III-A): 'inverse' (Sobel on 1/Z, threshold grows ~Z^2 like stereo
    #   noise), 'log' (on ln Z, ~Z) or 'metric' (on Z, constant) (one of inverse, log, metric)
    edge_mode: inverse
    # side of the Eq. 1 patches, downscaled pixels (paper: 5) (range [1, 64])
    patch_size: 5
    # Eq. 1 edge sensitivity: patches with <= rho edge pixels are erased; must be < patch_size^2
    #   (paper: 5, the setting without accuracy loss) (range [0, 4095])
    rho: 5
    # detector's minimum object height T, full-resolution pixels (paper: 128, HOG's 64x128
    #   window): Algorithm 1 row gap (T / gamma) and minimum ROI height (range [1, 100000])
    min_height_px: 128
    # detector's minimum object width, full-resolution pixels (paper: 64): Algorithm 1 column
    #   gap and minimum ROI width (range [1, 100000])
    min_width_px: 64
    # context added around each partition inside its cell, full-resolution pixels (ROIs still
    #   never overlap; the minimum-size test applies after it; paper: 0) (range [0, 100000])
    margin_px: 0
    # far limit, metres: beyond it (and +inf) depth is 'far'; must be > min_depth_m (a range of
    #   interest shorter than the sensor's removes the edges of everything farther) (range
    #   [0.001, 1e+06])
    max_depth_m: 20.0
    # near limit, metres: below it (and -inf) depth is 'near', > 0 (range [1e-06, 1e+06])
    min_depth_m: 0.3
    # unknown depth (NaN / <= 0; not in the paper): 'hybrid' (large holes far, small holes
    #   inpainted), 'inpaint' (all inpainted) or 'far' (all far) (one of hybrid, inpaint, far)
    nan_policy: hybrid
    # 'hybrid': side (downscaled px) of the square an unknown region must contain to count as
    #   far (paper preset: 5) (range [1, 1000])
    far_hole_size: 32
    # Algorithm 1 as a recursive XY-cut: alternate column/row sweeps until stable (true) or one
    #   column + one row sweep, as in the paper (false)
    recursive_split: true
    # not in the paper: also run Eq. 1 on a half-patch-shifted grid (keeps straight edges lying
    #   on a patch border)
    eq1_shifted_grid: true
    # 'support' (not in the paper: partitions extended down to the support their objects stand
    #   on, padded by the sampling step) or 'paper' (Algorithm 1 partitions as printed) (one of
    #   support, paper)
    roi_mode: support
    # widest invalid band along the left/right border recognised as the stereo / RGB-D blind
    #   band, share of the image width (0 = off; not in the paper) (range [0, 0.5])
    border_band_frac: 0.2
    # 'support': context growing with the partition's depth Z (the median of its edges' near
    #   side), added to margin_px: this x Z / 1 m x width / 320 full-resolution pixels (8 px at
    #   1 m, 48 px at 6 m for 1280 wide; not in the paper): an outline too weak for the edge
    #   test hides in a stretch that widens with range (range [0, 1000])
    margin_px_per_m: 2.0
    # 'support': how far beside a partition its object's outline is searched for with half the
    #   edge threshold (steps of at least edge_threshold_m), full-resolution pixels (0 = off;
    #   not in the paper) (range [0, 100000])
    side_search_px: 32
    # 'support': how far below a partition its object's base is searched for, full-resolution
    #   pixels (range [0, 100000])
    support_search_px: 64
    # also publish ~/crops/depth (32FC1 metres) for every ROI
    publish_depth_crops: false
    # tint the Eq. 1-filtered edge map in ~/debug/overlay
    debug_overlay_edges: true
    # --- common RGB-D inputs and diagnostics (docs/nodes/common.md)
    # synchronizer queue length per stream, messages (range [1, 1000]; read-only)
    queue_size: 10
    # largest stamp difference of a colour/depth pair, s (range [0, 10])
    slop_s: 0.05
    # pair only messages with identical stamps (read-only)
    exact_sync: false
    # lower bound on the stamp step of consecutive colour (and of depth) messages, s: > 0 lets a
    #   colour/depth pair with different stamps be formed as soon as it is provably the best one
    #   instead of one message later (message_filters' inter-message lower bound; e.g. 0.03 for
    #   a 30 Hz camera); 0 assumes nothing (range [0, 10]; read-only)
    sync_min_period_s: 0.0
    # drop pairs whose colour and depth header.frame_id differ
    require_same_frame_id: true
    # period of the /diagnostics status, s (range [0.1, 60]; read-only)
    diagnostics_period_s: 1.0
    # the /diagnostics status reports the drops, rates and latency percentiles of the last this
    #   many seconds (a counted drop makes it WARN for this long), s (range [0.1, 3600])
    diagnostics_window_s: 10.0
