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
    # --- people_detector
    # detector: 'hog' (Dalal & Triggs HOG + linear SVM, OpenCV's default people detector, 64 x
    #   128 window: the paper's HOG and SVM, Sec. IV) or 'haar' (Viola-Jones full-body cascade
    #   haarcascade_fullbody.xml, 14 x 28 window) (one of hog, haar)
    detector: hog
    # 'full' (subscribe image), 'rois' (image + a Detection2DArray of regions on rois, paired by
    #   identical stamp) or 'crops' (sdp_node's rois, crops/image, crops/camera_info,
    #   reassembled per stamp); see docs/nodes/people_detector.md#input-modes (one of full,
    #   rois, crops; read-only)
    input_mode: full
    # full and rois modes' colour input: 'raw' (sensor_msgs/Image on image) or 'compressed'
    #   (sensor_msgs/CompressedImage, JPEG/PNG, on <image>/compressed) (one of raw, compressed;
    #   read-only)
    color_transport: raw
    # metric height check's depth input: 'depth' (sensor_msgs/Image on depth/image) or
    #   'disparity' (stereo_msgs/DisparityImage on disparity);
    #   docs/nodes/people_detector.md#metric-height-check (one of depth, disparity; read-only)
    depth_mode: depth
    # depth_mode 'depth': 'raw' (sensor_msgs/Image on depth/image) or 'compressedDepth'
    #   (sensor_msgs/CompressedImage, PNG or RVL, on <depth/image>/compressedDepth) (one of raw,
    #   compressedDepth; read-only)
    depth_transport: raw
    # metric height check: largest stamp difference between a frame and the depth it is checked
    #   with (the nearest is used; drivers that stamp registered depth apart from colour), s
    #   (range [0, 1])
    depth_slop_s: 0.05
    # HOG sliding-window step, px (a multiple of 8, the HOG block stride) (range [8, 64])
    hog_win_stride_px: 8
    # HOG detectMultiScale padding around the image, px (range [0, 64])
    hog_padding_px: 8
    # HOG pyramid scale step (1.2 is ~3x faster and finds fewer people) (range [1.01, 2])
    hog_scale: 1.05
    # HOG SVM decision threshold of a raw window hit (range [-10, 10])
    hog_hit_threshold: 0.0
    # rois / crops modes: true = HOG on the full frame's pyramid restricted to the regions
    #   (every window sees the pixels it sees on the full frame; one core), false =
    #   detectMultiScale on each region (default: 2.0x the full-frame rate at the same ACC
    #   behind sdp_node margin_px 64, docs/results/benchmark.md)
    hog_aligned_crops: false
    # HOG rectangle-grouping threshold (OpenCV groupThreshold: raw hits a person needs; 0 = no
    #   grouping) (range [0, 20])
    hog_group_threshold: 2
    # Haar pyramid scale step (range [1.01, 2])
    haar_scale_factor: 1.1
    # Haar neighbouring raw detections required to keep one (range [0, 50])
    haar_min_neighbors: 3
    # Haar smallest object width searched, px (range [1, 4096])
    haar_min_width_px: 32
    # Haar smallest object height searched, px (range [1, 4096])
    haar_min_height_px: 64
    # Haar: histogram-equalise the grey image first (off: a crop and the full frame see the same
    #   pixels)
    haar_equalize_hist: false
    # IoU above which NMS suppresses the lower-scored box (all modes; merges duplicates across
    #   crops in rois / crops) (range [0, 1])
    nms_iou: 0.45
    # drop detections scoring below this (HOG SVM margin, Haar final-stage weight: not a
    #   probability) (range [-100, 100])
    min_score: 0.0
    # 'person' (the person box inside the detector window, PERSON_IN_WINDOW of
    #   sdp_ros.algorithms.region_detection) or 'window' (raw detector window) (one of person,
    #   window)
    box_mode: person
    # reject a detection whose person box is shorter than this at its torso depth (h_px * Z /
    #   fy; needs registered depth and camera_info, sdp_ros.algorithms.person_height; boxes
    #   touching the top / bottom border and boxes without valid depth are kept), m; 0 = off
    #   (range [0, 10])
    min_person_height_m: 0.8
    # reject a detection whose person box is taller than this at its torso depth (boxes without
    #   valid depth are kept), m; 0 = off (range [0, 10])
    max_person_height_m: 2.5
    # frames waiting for the detector (FIFO; 1 = always the newest frame, older unprocessed ones
    #   are dropped as dropped_stale; raise it to process every frame of a replayed bag) (range
    #   [1, 1000]; read-only)
    queue_size: 1
    # crops mode: drop a frame still incomplete this long after its first message
    #   (dropped_incomplete_timeout), s (range [0.01, 60])
    crops_timeout_s: 1.0
    # crops mode: incomplete frames buffered at most (the oldest is dropped beyond:
    #   dropped_incomplete_overflow) (range [1, 1000]; read-only)
    max_pending_frames: 8
    # --- diagnostics
    # period of the /diagnostics status, s (range [0.1, 60]; read-only)
    diagnostics_period_s: 1.0
    # the /diagnostics status reports the drops, rates and latency percentiles of the last this
    #   many seconds (a counted drop makes it WARN for this long), s (range [0.1, 3600])
    diagnostics_window_s: 10.0
