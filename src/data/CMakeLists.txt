# data: datasets in the GraphCMR/SPIN layout (reading them, the true losses), and what turns an estimator's
# outputs into a dataset's predictions: batched inference over a dataset and the predictions .npz writer beside
# the reader that reads it back.
posewatch_add_module(data
  SOURCES dataset.cc true_losses.cc estimate_dataset.cc predictions_file.cc
  DEPS posewatch::base posewatch::io posewatch::body posewatch::geometry posewatch::render posewatch::metrics
       posewatch::estimator opencv_core opencv_imgcodecs
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
