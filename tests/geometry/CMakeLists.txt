posewatch_add_test(geometry
  SOURCES camera_test.cc procrustes_test.cc
  DEPS posewatch::geometry)
