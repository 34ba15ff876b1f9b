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
    # pipeline (paper Sec. III)
    method: M4                    # M1 colour | M2 depth | M3 RGB-D | M4 late fusion M1+M2
    ranking: R3                   # R1 saliency*sqrt(area) | R2 3D convexity | R3 SVM
    top_n: 20                     # candidates per frame (best first)
    thresholds: '0.6,0.7'         # region-growing fractions t of the seed saliency
    overlap: 0.3                  # min fraction of a segment inside the salient region
    # M1 Felzenszwalb-Huttenlocher
    felz_k: 200.0                 # threshold k
    felz_sigma: 0.5               # pre-smoothing, px (segmentation resolution)
    felz_min_size: 20             # min segment size, px (segmentation resolution)
    felz_scale: 0.25              # segmentation resolution / input
    # working resolution, salient blobs and candidates
    work_width: 640               # wider frames are processed at this width, px
    work_scale: 0.25              # blob / mask resolution / working frame
    segment_candidates: true      # M2/M3 convex groups (object hypotheses) as candidates
    # late fusion (docs/results/discovery.md): nms = duplicates (box IoU > nms_iou with a
    # better one) after the distinct candidates; pool = the paper's merged pool
    fusion: nms
    nms_iou: 0.5                  # box IoU of a duplicate
    min_score: 0.1                # R3: distinct candidates below this rank among duplicates
    dedup_iou: 0.9                # fusion pool: drop a candidate with mask IoU > this
    min_seed_saliency: 0.05       # min saliency of a seed maximum
    max_seeds: 150                # most salient maxima grown
    min_candidate_frac: 0.0002    # min candidate area / image area
    # VOCUS2 saliency (cluttered-indoor preset)
    vocus2_center_sigma: 2.0      # px
    vocus2_surround_sigma: 6.0    # px
    # M2 surface patches
    surface_max_angle_deg: 20.0   # normal vs patch plane, degrees
    surface_dist_a_m: 0.004       # plane distance tolerance a + b Z^2: a, m
    surface_dist_b_per_m: 0.006   # b, 1/m
    # R3 model; '' = <share>/sdp_ros/config/discovery_svm.json, else the source tree's
    svm_model_path: ''
    # intrinsics fallback without CameraInfo / disparity f: fx = fy = factor * width
    fallback_focal_factor: 0.8
    # debug overlay
    overlay_max_candidates: 10    # candidates drawn on ~/debug/overlay
    # BLAS threads of the process (R3 SVM); 0 = library default (one per core)
    blas_threads: 1
    # input synchronisation (sdp_ros/nodes/rgbd_base.py)
    queue_size: 10                # synchronizer queue per stream, messages
    slop_s: 0.05                  # largest colour/depth stamp difference, s
    exact_sync: false             # pair only identical stamps
    require_same_frame_id: true   # drop pairs with different frame_id
