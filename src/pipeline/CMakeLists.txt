posewatch_add_module(pipeline
  SOURCES score_shard.cc score_table.cc score_dataset.cc merge_scores.cc study.cc report_writer.cc naming.cc calibration.cc calibrate.cc evaluate_request.cc losses_table.cc
  DEPS posewatch::base posewatch::io posewatch::data posewatch::render posewatch::monitors posewatch::eval posewatch::report
       opencv_core opencv_imgproc opencv_imgcodecs
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
