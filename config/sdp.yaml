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
    # Sec. III-A: downscale and depth edges
    gamma: 0                     # downscale factor; 0 = auto round(width / 320) (4 at 720p)
    edge_threshold_m: 0.01       # depth step per downscaled px at 1 m range, m
    edge_mode: inverse           # inverse (1/Z, ~Z^2) | log (ln Z, ~Z) | metric (Z)
    nan_policy: hybrid           # unknown depth: hybrid | inpaint | far
    far_hole_size: 32            # hybrid: unknown square side (downscaled px) that is 'far'
                                 #   (paper preset 5; 32 inpaints speckle and textureless
                                 #   holes: Bumblebee desk 0.70 -> 0.50 of the pixels kept)
    border_band_frac: 0.2        # widest left/right blind band (share of the width), 0 = off
    max_depth_m: 20.0            # far limit, m
    min_depth_m: 0.3             # near limit, m
    # Sec. III-B: Eq. 1 patch filter
    patch_size: 5                # patch side, downscaled px
    rho: 5                       # patches with <= rho edge pixels are erased (< patch_size^2)
    eq1_shifted_grid: true       # not in the paper: also a half-patch-shifted grid (keeps
                                 #   straight edges on a patch border; docs/results/sdp.md)
    # Sec. III-C: Eq. 2 ROI, Algorithm 1 subpartitioning
    min_height_px: 128           # detector's minimum height T, full-res px (HOG 64x128)
    min_width_px: 64             # detector's minimum width, full-res px
    margin_px: 0                 # context around each partition, full-res px
    recursive_split: true        # alternate column/row sweeps until stable
    roi_mode: support            # support (extend partitions to the support) | paper
    support_search_px: 64        # support: base searched this far below a partition, px
    # outputs
    publish_depth_crops: false   # also publish ~/crops/depth (32FC1 m)
    debug_overlay_edges: true    # tint the filtered edge map in ~/debug/overlay
    # input synchronisation (sdp_ros/nodes/rgbd_base.py)
    queue_size: 10               # synchronizer queue per stream, messages
    slop_s: 0.05                 # largest colour/depth stamp difference, s
    exact_sync: false            # pair only identical stamps
    require_same_frame_id: true  # drop pairs whose colour/depth frame_id differ
    diagnostics_period_s: 1.0    # /diagnostics period, s
    diagnostics_window_s: 10.0   # /diagnostics reports (and WARNs on drops in) this window, s
