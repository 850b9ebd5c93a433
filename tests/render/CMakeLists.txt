posewatch_add_test(render
  SOURCES rasterizer_test.cc crop_image_test.cc
  DEPS posewatch::render opencv_imgproc)
