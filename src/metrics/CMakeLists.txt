posewatch_add_module(metrics
  SOURCES losses.cc
  DEPS posewatch::geometry Eigen3::Eigen)
