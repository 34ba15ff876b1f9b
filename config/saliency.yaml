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
    # model (PLOS ONE 2017, Eqs. 1-8, plus the measured departures of the 'rgbd' model)
    model: rgbd                  # rgbd | paper (Eqs. 1-8 only; fg_* and refine_* ignored)
    variant: full                # full | rs_only | bd_only
    n_bins: 8                    # N, levels per RGB channel of the colour delegation (paper)
    phi: 0.75                    # area fraction covered by the delegated colours (paper)
    alpha: 3.0                   # spatial distance strength, Eq. 3 (paper)
    beta: 1.5                    # roundness strength, Eq. 4 (paper)
    gamma: 2.5                   # background distribution range, Eq. 8 (paper)
    # graph-based segmentation (working resolution)
    seg_k: 100.0                 # Felzenszwalb k; chosen of 100/150/250 (best J with 150:
                                 # -0.002, 250: -0.015)
    seg_sigma: 0.5               # pre-smoothing, px (not searched)
    seg_min_size: 40             # minimum segment size, px; chosen of 20/40 (20: -0.003;
                                 # 40 is the design limit)
    depth_weight: 0.0            # depth in the segmentation graph; chosen of 0/1 (the paper's
                                 # 1.0: -0.029; 8-bit and Kinect depth cut floors and tables
                                 # into bands)
    depth_sigma: 0.0             # extra depth smoothing of the segmentation, px (0 = off)
    work_width: 160              # working width, px; chosen of 120/160 (120: -0.021); not
                                 # searched wider: the 50 ms budget (docs/results/benchmark.md)
    # depth foreground (departure; fg_weight 0 and fg_bd_gate 0 turn it off: J -0.155)
    fg_weight: 0.9               # weight w of DF in P = (1 - w c) RS + w c DF; chosen of
                                 # 0.5/0.7/0.9 (0.7: -0.015; 0.9 is the design limit)
    fg_radius_frac: 0.2          # opening radius, fraction of the working height; chosen of
                                 # 0.1/0.15/0.2 (0.15: -0.003)
    fg_tau: 0.015                # relative nearness at which DF saturates; chosen of
                                 # 0.015/0.03/0.06 (0.03: -0.004; 0.015 is the design limit)
    fg_sigma: 1.0                # inverse-depth smoothing, px; chosen of 0.5/1.0 (0.5: -0.002)
    fg_min_valid: 0.25           # share of valid depth for a working pixel (not searched)
    fg_line_factor: 2.0          # horizontal segment (x radius) also bounding the background;
                                 # by design, not searched (dev sets: 0 gives -0.001; on the
                                 # desk bag the table's near part protrudes without it)
    fg_bd_gate: 0.5              # BD (1 - g c DF); chosen of 0/0.25/0.5 (0: -0.002)
    # edge-aware refinement (departure; 0 = constant per region as in the paper)
    refine_radius_frac: 0.0      # guided-filter radius, fraction of the image height; chosen
                                 # of 0/0.005/0.01/0.02 for the stage-1 choice: off (all
                                 # within 0.003 of each other)
    refine_eps: 0.001            # guided-filter regularisation (used when the radius is > 0)
    # attention-shift order
    min_region_area_frac: 0.003  # minimum focus area, fraction of the image
    min_saliency: 0.3            # minimum normalised region saliency of a focus
    max_foci: 10                 # maximum number of foci
    # stable attention (FocusTracker; not tuned on the real sets, which have no sequences:
    # values by design, their effect on the desk bag in docs/results/saliency.md)
    track_foci: true             # stable order + focus ids (false: per-frame order, id 0)
    track_width: 160             # tracker image width, px
    track_iou_min: 0.2           # region IoU associating a focus with a track
    track_center_dist_max: 1.0   # then: centroids within this many region diameters
    track_max_misses: 2          # frames a track survives unseen
    track_score_smoothing: 0.5   # weight of the current score in the smoothed score
    track_switch_margin: 0.2     # smoothed-score lead needed to pass a higher focus
    track_switch_frames: 2       # frames of lead before the first focus changes
    track_motion: true           # compensate the global image shift (phase correlation)
    track_min_response: 0.05     # phase-correlation peak below it = scene change
    track_min_matched: 0.3       # scene change below this share of matched score
    track_max_brightness_ratio: 1.25  # scene change when the mean grey level changes more
    track_settle_frames: 3       # frames without hysteresis after a scene change
    track_max_gap_s: 2.0         # larger stamp gaps (or time going back) restart the tracker
    # input synchronisation (sdp_ros/nodes/rgbd_base.py)
    queue_size: 10               # synchronizer queue per stream, messages
    slop_s: 0.05                 # largest colour/depth stamp difference, s
    exact_sync: false            # pair only identical stamps
    require_same_frame_id: true  # drop pairs with different frame_id
