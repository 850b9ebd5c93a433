# Tests of the data module (dataset readers, true losses, the `losses` command; batched inference over a dataset
# with an ImageEstimator test double and, in a LibTorch build, a tiny untrained posewatch-hmr; the predictions file
# contract, and in a LibTorch build the `estimate` and `synth --estimator` commands). Fixtures: tests/fixtures/data/,
# made by tests/fixtures/data/make_real_fixtures.py (numpy); the estimation tests generate their splits with synth
# in temporary directories. Every module's fixtures are in tests/fixtures/<module>/.
set(DATA_TEST_SOURCES dataset_test.cc true_losses_test.cc losses_cli_test.cc estimate_dataset_test.cc
    predictions_file_test.cc)
set(DATA_TEST_DEPS posewatch::data posewatch::estimator posewatch::synth posewatch::io posewatch::body
    posewatch::render posewatch::base nlohmann_json::nlohmann_json opencv_imgcodecs)
if(TARGET posewatch_learn)
  list(APPEND DATA_TEST_SOURCES hmr_estimate_test.cc)
  list(APPEND DATA_TEST_DEPS posewatch::learn)
endif()
posewatch_add_test(data SOURCES ${DATA_TEST_SOURCES} DEPS ${DATA_TEST_DEPS})
if(TARGET data_test AND TARGET posewatch_cli)
  add_dependencies(data_test posewatch_cli)
endif()
