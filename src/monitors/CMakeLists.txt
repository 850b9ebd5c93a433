# monitors: the online side — frame preparation, FeatureM, CannyM, TimeM, SegIoU with precomputed masks,
# MonitorSuite (dataset scoring lives in pipeline). OpenCV (imgproc, features2d, imgcodecs); no LibTorch (learned
# monitors plug in from `learn`).
posewatch_add_module(monitors
  SOURCES
    monitor_util.cc
    frame_prep.cc
    edges.cc
    monitor.cc
    canny_monitor.cc
    feature_monitor.cc
    time_monitor.cc
    segmentation.cc
    seg_monitor.cc
    suite.cc
    suite_spec.cc
    registry.cc
    estimate_frame.cc
    reject_rules.cc
    temporal_monitor.cc
    motion_monitor.cc
  DEPS posewatch::base posewatch::io posewatch::body posewatch::geometry posewatch::render posewatch::estimator
       opencv_core opencv_imgproc opencv_features2d opencv_imgcodecs nlohmann_json::nlohmann_json)
