posewatch_add_test(metrics
  SOURCES losses_test.cc
  DEPS posewatch::metrics)
