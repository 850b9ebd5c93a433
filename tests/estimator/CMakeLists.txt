# estimator tests: batched inference over a dataset (with an ImageEstimator test double and, in a LibTorch build,
# a tiny untrained posewatch-hmr), the predictions file contract, and in a LibTorch build the `estimate` and
# `synth --estimator` commands. Splits are generated with synth in temporary directories.
set(ESTIMATOR_TEST_SOURCES estimate_dataset_test.cc predictions_file_test.cc)
set(ESTIMATOR_TEST_DEPS posewatch::estimator posewatch::synth posewatch::data posewatch::io posewatch::body
    posewatch::render opencv_imgcodecs)
if(TARGET posewatch_learn)
  list(APPEND ESTIMATOR_TEST_SOURCES hmr_estimate_test.cc)
  list(APPEND ESTIMATOR_TEST_DEPS posewatch::learn nlohmann_json::nlohmann_json)
endif()
posewatch_add_test(estimator SOURCES ${ESTIMATOR_TEST_SOURCES} DEPS ${ESTIMATOR_TEST_DEPS})
if(TARGET estimator_test AND TARGET posewatch_learn AND TARGET posewatch_cli)
  add_dependencies(estimator_test posewatch_cli)
endif()
