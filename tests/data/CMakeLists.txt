# Tests of the data module (dataset readers, true losses, the `losses` command). Fixtures: tests/data/real/,
# made by tests/data/real/make_real_fixtures.py (numpy). The other folders under tests/data/ belong to other
# modules' tests.
posewatch_add_test(data
  SOURCES dataset_test.cc true_losses_test.cc losses_cli_test.cc pipeline_e2e_test.cc
  DEPS posewatch::data posewatch::io posewatch::body posewatch::base nlohmann_json::nlohmann_json)
if(TARGET data_test AND TARGET posewatch_cli)
  add_dependencies(data_test posewatch_cli)
endif()
