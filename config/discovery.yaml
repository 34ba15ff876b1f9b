# Parameters of discovery_node (sdp_ros/nodes/discovery_node.py); defaults = the code's
# (DiscoveryConfig: the ICRA 2015 paper's values where they measured best on the real mOSD
# frames, docs/results/discovery.md; top_n 20 instead of 50). Usage:
#   ros2 run sdp_ros discovery_node --ros-args --params-file config/discovery.yaml \
#     -r color/image:=/camera/left/image_rect_color -p depth_mode:=disparity \
#     -r color/camera_info:=/camera/left/camera_info -r disparity:=/camera/disparity
# depth_mode ('depth' or 'disparity') is chosen per camera on the command line.
# Keyed '/**' (every node name), so that a renamed node (-r __node:=front_discovery) or a
# namespaced one (-r __ns:=/front) still gets these values.
/**:
  ros__parameters:
    # --- discovery_node
    # segmentation (Sec. III-B): 'M1' colour (Felzenszwalb-Huttenlocher), 'M2' depth (planar
    #   surface patches), 'M3' RGB-D supervoxels (early fusion), 'M4' late fusion of M1 and M2
    #   (one of M1, M2, M3, M4)
    method: M4
    # ranking (Sec. III-D): 'R1' mean saliency x sqrt(area), 'R2' 3D convexity (Eqs. 1-2), 'R3'
    #   SVM object probability (the paper's best; needs svm_model_path) (one of R1, R2, R3)
    ranking: R3
    # ranked candidates returned per frame (best first) (range [1, 1000])
    top_n: 20
    # comma-separated region-growing fractions t of the seed saliency (Sec. III-A: sal(l) >=
    #   sal(p) >= t sal(l)), each in (0, 1) (paper: 0.6,0.7)
    thresholds: '0.6,0.7'
    # minimum fraction o of a segment inside a salient region for it to join the candidate (Sec.
    #   III-C), (0, 1] (paper: 0.3) (range [0, 1])
    overlap: 0.3
    # M1 Felzenszwalb-Huttenlocher threshold k, > 0 (paper: 200) (range [0, 1e+06])
    felz_k: 200.0
    # M1 Gaussian pre-smoothing, pixels of the segmentation resolution (the authors' reference
    #   value) (range [0, 20])
    felz_sigma: 0.5
    # M1 minimum segment size, pixels of the segmentation resolution (range [1, 1e+06])
    felz_min_size: 20
    # M1 segmentation resolution relative to the working frame, (0, 1] (labels up-sampled by
    #   nearest neighbour) (range [0, 1])
    felz_scale: 0.25
    # resolution of salient blobs and candidate masks relative to the working frame, (0, 1]
    #   (output masks are up-sampled, nearest) (range [0, 1])
    work_scale: 0.25
    # frames wider than this many pixels are processed at this width (aspect kept) and the masks
    #   mapped back to the input size (range [16, 8192])
    work_width: 640
    # ranking of the candidates: 'lead' = the fusion_lead source's own ranking, then the other
    #   source's candidates that duplicate none of its candidates (default), 'nms' = by score, a
    #   candidate whose box IoU with a better-ranked kept one exceeds nms_iou is a duplicate,
    #   ranked after all distinct ones, 'pool' = the paper's merged pool sorted by score (one of
    #   lead, nms, pool)
    fusion: lead
    # fusion 'lead': the source whose ranking M4 keeps whole, 'M2' depth or 'M1' colour (for
    #   depth much worse than the colour, e.g. noisy stereo) (one of M2, M1)
    fusion_lead: M2
    # box IoU above which a candidate duplicates a better one (fusion 'lead' and 'nms'), (0, 1]
    #   (range [0, 1])
    nms_iou: 0.5
    # R3 with fusion 'lead' or 'nms': distinct candidates whose object probability is below this
    #   rank among the duplicates, by score, [0, 1] (range [0, 1])
    min_score: 0.1
    # fusion 'pool': a candidate whose mask IoU with a better one exceeds this is dropped, (0,
    #   1] (1 = keep all) (range [0, 1])
    dedup_iou: 0.9
    # M2 / M3 also use the convex groups of their segments (object hypotheses): glued with the
    #   salient regions and each a candidate (false = the paper's segments only)
    segment_candidates: true
    # minimum saliency of a local maximum to seed a region, [0, 1) (range [0, 1])
    min_seed_saliency: 0.05
    # at most this many (most salient) maxima are grown (range [1, 100000])
    max_seeds: 150
    # minimum candidate area, fraction of the image area, [0, 1) (range [0, 1])
    min_candidate_frac: 0.0002
    # VOCUS2 centre smoothing: base sigma of the centre pyramid, pixels of each octave (Frintrop
    #   et al. CVPR 2015; cluttered-indoor preset: 2) (range [0, 100])
    vocus2_center_sigma: 2.0
    # VOCUS2 surround smoothing: total sigma of the surround pyramid, pixels, > the centre sigma
    #   (cluttered-indoor preset: 6) (range [0, 1000])
    vocus2_surround_sigma: 6.0
    # M2 (Sec. III-B.2): max angle between a point normal and its patch plane normal, degrees,
    #   (0, 90) (range [0, 90])
    surface_max_angle_deg: 20.0
    # M2 max point-to-plane distance a + b Z^2 (depth-dependent noise): constant a, metres, > 0
    #   (range [0, 1])
    surface_dist_a_m: 0.004
    # M2 point-to-plane distance a + b Z^2: quadratic coefficient b, 1/metres, >= 0 (range [0,
    #   1])
    surface_dist_b_per_m: 0.006
    # R3 model JSON; '' = <share>/sdp_ros/config/discovery_svm.json of the installed package
    #   (ament index), else the source tree's config/discovery_svm.json
    svm_model_path: ''
    # without CameraInfo / disparity f: fx = fy = factor * image width, pixels (range [0.05,
    #   10])
    fallback_focal_factor: 0.8
    # candidates drawn on ~/debug/overlay (range [0, 1000])
    overlay_max_candidates: 10
    # threads of the BLAS library (the R3 SVM kernel product) in this process; 0 = the library
    #   default (one per core); one thread: a second one waiting for a busy core made the
    #   product 100x slower (range [0, 256])
    blas_threads: 1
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
