posewatch_add_test(cli SOURCES cli_test.cc DEPS posewatch::base)
add_dependencies(cli_test posewatch_cli)

# The bad-input suite: every command against the inputs users get wrong, each run of the CLI in a
# child process under a 3 GiB address-space limit. Label bad_input.
posewatch_add_test(bad_input SOURCES bad_input_test.cc DEPS posewatch::io opencv_imgcodecs opencv_videoio TIMEOUT 300)
add_dependencies(bad_input_test posewatch_cli)
target_compile_definitions(bad_input_test PRIVATE
  POSEWATCH_BAD_INPUT_FIXTURE="${CMAKE_BINARY_DIR}/tests/bad_input_fixture")
# The network files of the cases for watch, estimate and --seg-model come from a helper with LibTorch (the suite
# itself links only io, so that each of its ~100 processes starts fast); without LibTorch those cases skip.
if(TARGET bad_input_test AND TARGET posewatch_learn)
  add_executable(bad_input_models bad_input_models.cc)
  target_link_libraries(bad_input_models PRIVATE posewatch::learn)
  set_target_properties(bad_input_models PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  add_dependencies(bad_input_test bad_input_models)
  target_compile_definitions(bad_input_test PRIVATE POSEWATCH_BAD_INPUT_MODELS="$<TARGET_FILE:bad_input_models>")
endif()
