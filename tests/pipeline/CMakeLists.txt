posewatch_add_test(pipeline SOURCES pipeline_test.cc pipeline_e2e_test.cc score_dataset_test.cc score_shard_test.cc
                             studio_correlation_test.cc losses_table_test.cc evaluate_request_test.cc
  DEPS posewatch::pipeline posewatch::synth posewatch::monitors posewatch::data posewatch::io opencv_imgcodecs
       nlohmann_json::nlohmann_json)
# The calibrate / score --reject tests run the CLI on the fixture.
add_dependencies(pipeline_test posewatch_cli)
