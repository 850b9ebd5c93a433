posewatch_add_test(monitors
  SOURCES
    time_monitor_test.cc
    edge_monitors_test.cc
    seg_monitor_test.cc
    frame_prep_test.cc
    suite_test.cc
    score_test.cc
  DEPS posewatch::monitors posewatch::data posewatch::io opencv_imgproc opencv_imgcodecs)
