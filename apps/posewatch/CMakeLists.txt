# The CLI: build/bin/posewatch. Each subcommand is one file in commands/ that registers itself.
# Add a command with posewatch_cli_command(commands/<name>_command.cc DEPS posewatch::<module> ...): it is built
# only when the modules it needs are (e.g. the learn commands need LibTorch).
set(POSEWATCH_CLI_SOURCES main.cc)
set(POSEWATCH_CLI_DEPS posewatch::base CLI11::CLI11)

posewatch_cli_command(commands/demo_command.cc DEPS posewatch::base)
posewatch_cli_command(commands/losses_command.cc DEPS posewatch::data posewatch::io)
posewatch_cli_command(commands/score_command.cc DEPS posewatch::monitors posewatch::data)
# synth --estimator FILE.pt loads the learned estimator when the learn module (LibTorch) is built.
if(TARGET posewatch::learn)
  posewatch_cli_command(commands/synth_command.cc DEPS posewatch::synth posewatch::learn)
  set_source_files_properties(commands/synth_command.cc PROPERTIES COMPILE_DEFINITIONS POSEWATCH_CLI_HAS_LEARN=1)
else()
  posewatch_cli_command(commands/synth_command.cc DEPS posewatch::synth)
endif()
posewatch_cli_command(commands/body_command.cc DEPS posewatch::body posewatch::io posewatch::render opencv_imgcodecs)
posewatch_cli_command(commands/calibrate_command.cc DEPS posewatch::pipeline posewatch::monitors posewatch::eval
                      nlohmann_json::nlohmann_json)
posewatch_cli_command(commands/evaluate_command.cc DEPS posewatch::pipeline posewatch::eval posewatch::io
                      nlohmann_json::nlohmann_json)
posewatch_cli_command(commands/train_command.cc DEPS posewatch::learn posewatch::data)
posewatch_cli_command(commands/estimate_command.cc DEPS posewatch::learn posewatch::estimator posewatch::data)
posewatch_cli_command(commands/train_segmenter_command.cc DEPS posewatch::learn posewatch::synth posewatch::data)
posewatch_cli_command(commands/train_estimator_command.cc DEPS posewatch::learn posewatch::data)
posewatch_cli_command(commands/watch_command.cc DEPS posewatch::video posewatch::learn posewatch::monitors)

list(REMOVE_DUPLICATES POSEWATCH_CLI_DEPS)
add_executable(posewatch_cli ${POSEWATCH_CLI_SOURCES})
set_target_properties(posewatch_cli PROPERTIES OUTPUT_NAME posewatch)
target_link_libraries(posewatch_cli PRIVATE ${POSEWATCH_CLI_DEPS})
target_compile_options(posewatch_cli PRIVATE -Wall -Wextra -Wno-unused-parameter)
if(POSEWATCH_USE_TCMALLOC)
  find_library(POSEWATCH_TCMALLOC NAMES tcmalloc_minimal libtcmalloc_minimal.so.4)
  if(POSEWATCH_TCMALLOC)
    target_link_libraries(posewatch_cli PRIVATE ${POSEWATCH_TCMALLOC})
  endif()
endif()
install(TARGETS posewatch_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
