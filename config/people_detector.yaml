# Parameters of people_detector (sdp_ros/nodes/people_detector.py); defaults = the code's.
# Full frames (ZED):
#   ros2 run sdp_ros people_detector --ros-args --params-file config/people_detector.yaml \
#     -r image:=/zed/zed_node/rgb/color/rect/image
# Behind sdp_node (input_mode is read-only: set it on the command line):
#   ros2 run sdp_ros people_detector --ros-args --params-file config/people_detector.yaml \
#     -p input_mode:=crops -r rois:=/sdp_node/rois -r crops/image:=/sdp_node/crops/image \
#     -r crops/camera_info:=/sdp_node/crops/camera_info
# Keyed '/**' (every node name), so that a renamed node (-r __node:=front_people) or a
# namespaced one (-r __ns:=/front) still gets these values.
/**:
  ros__parameters:
    detector: hog                # hog (HOG + linear SVM) | haar (full-body cascade)
    input_mode: full             # full (subscribe image) | crops (sdp_node's rois + crops)
    color_transport: raw         # full mode: raw (image) | compressed (image/compressed)
    # HOG (OpenCV default people detector, 64 x 128 window)
    hog_win_stride_px: 8         # sliding-window step, px (multiple of 8)
    hog_padding_px: 8            # detectMultiScale padding, px
    hog_scale: 1.05              # pyramid scale step
    hog_hit_threshold: 0.0       # SVM decision threshold
    hog_aligned_crops: false     # rois/crops: detectMultiScale per region (both cores); true =
                                 #   the full frame's pyramid restricted to the regions (one
                                 #   core); measured: docs/results/benchmark.md#final-run
    hog_group_threshold: 2       # rectangle grouping (0 = none)
    # Haar full-body cascade
    haar_scale_factor: 1.1       # pyramid scale step
    haar_min_neighbors: 3        # neighbouring raw detections required
    haar_min_width_px: 32        # smallest object, px
    haar_min_height_px: 64
    haar_equalize_hist: false    # histogram-equalise the grey image first
    # merging and output
    nms_iou: 0.45                # NMS IoU (across crops in crops mode)
    min_score: 0.0               # drop detections scoring below this
    box_mode: person             # person (box inside the detector window) | window (raw)
    # processing
    queue_size: 1                # frames waiting for the detector (1 = newest only)
    crops_timeout_s: 1.0         # crops mode: drop a frame incomplete for this long, s
    max_pending_frames: 8        # crops mode: incomplete frames buffered at most
    diagnostics_period_s: 1.0    # /diagnostics period, s
    diagnostics_window_s: 10.0   # /diagnostics reports (and WARNs on drops in) this window, s
