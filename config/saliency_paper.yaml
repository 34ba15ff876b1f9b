# saliency_node as the paper's literal model (Eqs. 1-8: depth only assists the segmentation,
# the map is constant per region) with the segmentation this package used before it was chosen
# on real data (PRE_TUNING_SEGMENTATION of sdp_ros/algorithms/bd_config.py): BdConfig.paper()
# (a test checks it). Everything not set here keeps the default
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
