posewatch_add_module(geometry
  SOURCES camera.cc procrustes.cc
  DEPS posewatch::base Eigen3::Eigen)
