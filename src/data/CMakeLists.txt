posewatch_add_module(data
  SOURCES dataset.cc true_losses.cc
  DEPS posewatch::base posewatch::io posewatch::body posewatch::geometry posewatch::render posewatch::metrics
       opencv_core opencv_imgcodecs
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
