posewatch_add_module(render
  SOURCES rasterizer.cc crop_image.cc
  DEPS posewatch::geometry posewatch::base opencv_core opencv_imgproc)
