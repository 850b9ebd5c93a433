set(MONITORS_TEST_SOURCES
  time_monitor_test.cc
  edge_monitors_test.cc
  seg_monitor_test.cc
  frame_prep_test.cc
  suite_test.cc
  score_test.cc
  estimate_frame_test.cc
  reject_rules_test.cc)
set(MONITORS_TEST_DEPS posewatch::monitors posewatch::data posewatch::io opencv_imgproc opencv_imgcodecs
    nlohmann_json::nlohmann_json)
# The rank-correlation check on a generated studio split needs the synthetic benchmark generator.
if(TARGET posewatch_synth)
  list(APPEND MONITORS_TEST_SOURCES studio_correlation_test.cc)
  list(APPEND MONITORS_TEST_DEPS posewatch::synth)
endif()
posewatch_add_test(monitors SOURCES ${MONITORS_TEST_SOURCES} DEPS ${MONITORS_TEST_DEPS})
