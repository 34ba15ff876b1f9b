# Parameters of saliency_node (sdp_ros/nodes/saliency_node.py); defaults = the code's
# (BdConfig, TrackerConfig). Usage:
#   ros2 run sdp_ros saliency_node --ros-args --params-file config/saliency.yaml \
#     -r color/image:=/camera/left/image_rect_color -p depth_mode:=disparity \
#     -r disparity:=/camera/disparity
# depth_mode ('depth' or 'disparity') is chosen per camera on the command line.
# The paper's literal model with the parameters used before they were chosen on data:
# --params-file config/saliency_paper.yaml (BdConfig.paper()).
#
# Origin of the chosen values ("chosen" = the argmax of J = mean over rgbd_sod_dev, mosd_dev,
# mosd_clutter_dev of adaptive F - MAE, every combination of the grid in
# sdp_ros/evaluation/saliency_tuning.py; "-0.003" = the best J with that value instead, i.e.
# the parameter's profile; held-out (leave-one-set-out) figures: docs/results/saliency.md).
# Command:
#   python -m sdp_ros.evaluation.saliency_tuning --frames ../shared/data/rgbd_sod_dev \
#     ../shared/data/mosd_dev ../shared/data/mosd_clutter_dev --out out/saliency_tuning
# Keyed '/**' (every node name), so that a renamed node (-r __node:=front_saliency) or a
# namespaced one (-r __ns:=/front) still gets these values.
/**:
  ros__parameters:
    # --- saliency_node
    # 'rgbd': the paper's model with the measured departures (depth foreground DF, refinement;
    #   docs/results/saliency.md); 'paper': Eqs. 1-8 only (the fg_* and refine_* parameters are
    #   then ignored) (one of rgbd, paper)
    model: rgbd
    # 'full' (Sal = P exp(-gamma BD'), Eq. 8), 'rs_only' (primary term P: Eqs. 1-3 + DF) or
    #   'bd_only' (exp(-gamma BD), Eqs. 4-7 without the depth gate) (one of full, rs_only,
    #   bd_only)
    variant: full
    # N, quantisation levels per RGB channel of the colour delegation histogram (N^3 bins);
    #   paper: 8 (range [2, 64])
    n_bins: 8
    # area fraction of a region covered by its delegated (most frequent) colours, (0, 1]; paper:
    #   0.75 (range [0, 1])
    phi: 0.75
    # strength of the spatial distance D_s in the primary saliency (Eq. 3), 1 / normalised image
    #   units; paper: 3.0 (range [0, 100])
    alpha: 3.0
    # strength of the region roundness in the background distribution (Eq. 4); paper: 1.5 (range
    #   [0, 100])
    beta: 1.5
    # range of the background distribution in the combination (Eq. 8); paper: 2.5 (range [0,
    #   100])
    gamma: 2.5
    # Felzenszwalb threshold k of the segmentation at the working resolution, 8-bit colour
    #   units, > 0 (range [0, 100000])
    seg_k: 100.0
    # Gaussian pre-smoothing of the segmentation, working-resolution pixels (range [0, 20])
    seg_sigma: 0.5
    # minimum segment size, working-resolution pixels (range [1, 1e+06])
    seg_min_size: 40
    # w_d, weight of the normalised depth relative to colour in the segmentation edge weight (a
    #   full-range depth step equals w_d times the distance black to one-channel white; 0 =
    #   colour only; paper model: 1.0) (range [0, 100])
    depth_weight: 0.0
    # extra Gaussian smoothing of the segmentation's (hole-filled, normalised) depth channel
    #   before seg_sigma, working-resolution pixels (0 = off) (range [0, 50])
    depth_sigma: 0.0
    # width of the working resolution, pixels (height follows the aspect ratio; narrower images
    #   run at full resolution) (range [16, 8192])
    work_width: 160
    # weight w of the depth foreground in the primary term P = (1 - w c) RS + w c DF (c: share
    #   of valid depth of the region; 0 = off), [0, 1] (range [0, 1])
    fg_weight: 0.9
    # radius of the depth foreground's opening, fraction of the working height (about the half-
    #   size of the largest object that still protrudes), > 0 (range [0, 1])
    fg_radius_frac: 0.2
    # relative nearness to the surface behind at which DF saturates (0.015: nearer by 1.5 % of
    #   the distance), > 0 (range [0, 1])
    fg_tau: 0.015
    # Gaussian smoothing of the inverse depth before the opening (removes the steps of quantised
    #   depth), working-resolution pixels (0 = off) (range [0, 20])
    fg_sigma: 1.0
    # share of valid full-resolution depth a working pixel needs to count (else a hole: filled,
    #   confidence 0), [0, 1] (range [0, 1])
    fg_min_valid: 0.25
    # half-length, in opening radii, of a horizontal segment whose opening also bounds the
    #   background: along a table edge that drops to the floor the segment stays on the table,
    #   so the table's near part does not protrude (0 = disc only) (range [0, 20])
    fg_line_factor: 2.0
    # g: BD of a region becomes BD (1 - g c DF), so that an object cut by the image border is
    #   not suppressed as background when depth says it protrudes, [0, 1] (range [0, 1])
    fg_bd_gate: 0.5
    # self-assessed depth trust (bd_depth.depth_trust): in a frame without invalid pixels a
    #   farthest value that is also the most frequent one is a hole fill (invalid), and a frame
    #   whose depth foreground covers more than half of the image has untrusted depth (DF and
    #   the BD gate off: the colour-only map); False: depth always trusted
    fg_trust: true
    # guided-filter (He et al. 2010) refinement radius, fraction of the image height (0 = off:
    #   the map is constant per region, as in the paper) (range [0, 0.5])
    refine_radius_frac: 0.0
    # guided-filter regularisation, squared grey levels in [0, 1] (larger is smoother), > 0
    #   (range [0, 1])
    refine_eps: 0.001
    # minimum region area to enter the attention order, fraction of the image, [0, 1) (range [0,
    #   1])
    min_region_area_frac: 0.003
    # minimum normalised region saliency to enter the attention order, [0, 1] (range [0, 1])
    min_saliency: 0.3
    # maximum number of foci in the attention order (range [0, 1000])
    max_foci: 10
    # track the foci over frames: stable order (hysteresis) and focus ids; off = per-frame
    #   order, id = rank
    track_foci: true
    # width of the tracker's images (labels subsampled, grey image area-averaged), pixels (range
    #   [16, 4096])
    track_width: 160
    # smallest region IoU (after the shift) associating a focus with a track, (0, 1] (range [0,
    #   1])
    track_iou_min: 0.2
    # then, for what the IoU left unmatched: centroids (after the shift) at most this many
    #   equivalent region diameters apart, areas within a factor 2 (0 = off) (range [0, 100])
    track_center_dist_max: 1.0
    # frames a track survives unseen (a focus over its last region takes its id again) (range
    #   [0, 1000])
    track_max_misses: 2
    # a, weight of the current score in the smoothed score s <- (1 - a) s + a score, (0, 1] (1 =
    #   no smoothing) (range [0, 1])
    track_score_smoothing: 0.5
    # smoothed-score lead (scores in [0, 1]) a lower focus needs to pass a higher one (range [0,
    #   1])
    track_switch_margin: 0.2
    # consecutive frames a challenger must lead the first focus by switch_margin before it takes
    #   the first place (range [1, 1000])
    track_switch_frames: 2
    # compensate the global image shift (phase correlation) before associating
    track_motion: true
    # phase-correlation peak below which the frames count as unrelated (scene change), [0, 1]
    #   (range [0, 1])
    track_min_response: 0.05
    # scene change when less than this share of the previous foci's smoothed score is matched
    #   again, [0, 1] (range [0, 1])
    track_min_matched: 0.3
    # scene change when the mean grey level changes by more than this factor (range [1, 100])
    track_max_brightness_ratio: 1.25
    # frames after a scene change (the change frame included) in which the order follows the
    #   restarted smoothed scores without hysteresis (range [1, 1000])
    track_settle_frames: 3
    # a larger stamp gap, or time going back (a bag restarting), restarts the tracker, s (range
    #   [0.001, 3600])
    track_max_gap_s: 2.0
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
