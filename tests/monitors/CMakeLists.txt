set(MONITORS_TEST_SOURCES
  time_monitor_test.cc
  edge_monitors_test.cc
  seg_monitor_test.cc
  frame_prep_test.cc
  suite_test.cc
  suite_spec_test.cc
  estimate_frame_test.cc
  reject_rules_test.cc
  temporal_monitor_test.cc
  motion_monitor_test.cc)
set(MONITORS_TEST_DEPS posewatch::monitors posewatch::data posewatch::io opencv_imgproc opencv_imgcodecs
    nlohmann_json::nlohmann_json)
posewatch_add_test(monitors SOURCES ${MONITORS_TEST_SOURCES} DEPS ${MONITORS_TEST_DEPS})
