# Parameters of saliency_node (sdp_ros/nodes/saliency_node.py); defaults = the code's
# (BdConfig = the paper's values). Usage:
#   ros2 run sdp_ros saliency_node --ros-args --params-file config/saliency.yaml \
#     -r color/image:=/camera/left/image_rect_color -p depth_mode:=disparity \
#     -r disparity:=/camera/disparity
# depth_mode ('depth' or 'disparity') is chosen per camera on the command line.
# Keyed '/**' (every node name), so that a renamed node (-r __node:=front_saliency) or a
# namespaced one (-r __ns:=/front) still gets these values.
/**:
  ros__parameters:
    # model (PLOS ONE 2017, Eqs. 1-8)
    variant: full                # full | rs_only | bd_only
    n_bins: 8                    # N, levels per RGB channel of the colour delegation
    phi: 0.75                    # area fraction covered by the delegated colours, (0, 1]
    alpha: 3.0                   # spatial distance strength, Eq. 3
    beta: 1.5                    # roundness strength, Eq. 4
    gamma: 2.5                   # background distribution range, Eq. 8
    # graph-based RGB-D segmentation (working resolution)
    seg_k: 150.0                 # Felzenszwalb k, 8-bit colour units
    seg_sigma: 0.5               # pre-smoothing, px
    seg_min_size: 20             # minimum segment size, px
    depth_weight: 1.0            # weight of normalised depth vs colour in the edge weight
    depth_sigma: 0.0             # extra depth smoothing, px (0 = off)
    work_width: 160              # working width, px
    # attention-shift order
    min_region_area_frac: 0.003  # minimum focus area, fraction of the image
    min_saliency: 0.3            # minimum normalised region saliency of a focus
    max_foci: 10                 # maximum number of foci
    # input synchronisation (sdp_ros/nodes/rgbd_base.py)
    queue_size: 10               # synchronizer queue per stream, messages
    slop_s: 0.05                 # largest colour/depth stamp difference, s
    exact_sync: false            # pair only identical stamps
    require_same_frame_id: true  # drop pairs with different frame_id
