# Tests of the data module (dataset readers, true losses, the `losses` command). Fixtures: tests/fixtures/data/,
# made by tests/fixtures/data/make_real_fixtures.py (numpy). Every module's fixtures are in tests/fixtures/<module>/.
posewatch_add_test(data
  SOURCES dataset_test.cc true_losses_test.cc losses_cli_test.cc
  DEPS posewatch::data posewatch::io posewatch::body posewatch::base nlohmann_json::nlohmann_json)
if(TARGET data_test AND TARGET posewatch_cli)
  add_dependencies(data_test posewatch_cli)
endif()
