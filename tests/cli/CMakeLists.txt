posewatch_add_test(cli SOURCES cli_test.cc DEPS posewatch::base)
add_dependencies(cli_test posewatch_cli)

# The bad-input suite (issue 15): every command against the inputs users get wrong, each run of the CLI in a
# child process under a 3 GiB address-space limit. Label bad_input.
posewatch_add_test(bad_input SOURCES bad_input_test.cc DEPS posewatch::io opencv_imgcodecs TIMEOUT 300)
add_dependencies(bad_input_test posewatch_cli)
target_compile_definitions(bad_input_test PRIVATE
  POSEWATCH_BAD_INPUT_FIXTURE="${CMAKE_BINARY_DIR}/tests/bad_input_fixture")
