posewatch_add_test(cli SOURCES cli_test.cc DEPS posewatch::base)
add_dependencies(cli_test posewatch_cli)
