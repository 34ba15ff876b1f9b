# saliency_node as the paper's literal model (Eqs. 1-8: depth only assists the segmentation,
# the map is constant per region) with the parameters this package used before they were chosen
# on real data: BdConfig.paper() (a test checks it). Everything not set here keeps the default
# of config/saliency.yaml / the code. Usage:
#   ros2 run sdp_ros saliency_node --ros-args --params-file config/saliency_paper.yaml ...
/**:
  ros__parameters:
    model: paper
    seg_k: 150.0
    seg_min_size: 20
    depth_weight: 1.0
    depth_sigma: 0.0
    work_width: 160
