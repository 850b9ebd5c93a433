# The CLI: build/bin/posewatch (the core) and build/bin/posewatch-full. Each subcommand is one file in commands/
# that registers itself. Add a command with posewatch_cli_command(commands/<name>_command.cc [CORE] DEPS ...):
# it is built only when the modules it needs are. CORE commands need neither LibTorch nor OpenCV's video I/O and
# are in both executables; the others are in posewatch-full only, which the core execs for them (main.cc), so
# `posewatch --version`, `score`, `evaluate`, ... do not load LibTorch's libraries at start-up.
set(POSEWATCH_CLI_CORE_SOURCES)
set(POSEWATCH_CLI_CORE_DEPS posewatch::base CLI11::CLI11)
set(POSEWATCH_CLI_FULL_SOURCES)
set(POSEWATCH_CLI_FULL_DEPS posewatch::base CLI11::CLI11)

posewatch_cli_command(commands/demo_command.cc CORE DEPS posewatch::base)
posewatch_cli_command(commands/losses_command.cc CORE DEPS posewatch::data posewatch::io)
posewatch_cli_command(commands/score_command.cc CORE DEPS posewatch::pipeline posewatch::monitors posewatch::data
                      nlohmann_json::nlohmann_json)
posewatch_cli_command(commands/merge_scores_command.cc CORE DEPS posewatch::pipeline posewatch::io)
posewatch_cli_command(commands/body_command.cc CORE DEPS posewatch::body posewatch::io posewatch::render
                      opencv_imgcodecs)
posewatch_cli_command(commands/calibrate_command.cc CORE DEPS posewatch::pipeline posewatch::monitors
                      posewatch::eval nlohmann_json::nlohmann_json)
posewatch_cli_command(commands/launch_command.cc CORE DEPS posewatch::base)
posewatch_cli_command(commands/evaluate_command.cc CORE DEPS posewatch::pipeline posewatch::eval posewatch::io
                      nlohmann_json::nlohmann_json)
# synth --estimator FILE.pt loads the learned estimator when the learn module (LibTorch) is built.
if(TARGET posewatch::learn)
  posewatch_cli_command(commands/synth_command.cc DEPS posewatch::synth posewatch::learn)
  set_source_files_properties(commands/synth_command.cc PROPERTIES COMPILE_DEFINITIONS POSEWATCH_CLI_HAS_LEARN=1)
else()
  posewatch_cli_command(commands/synth_command.cc DEPS posewatch::synth)
endif()
posewatch_cli_command(commands/train_command.cc DEPS posewatch::learn posewatch::data)
posewatch_cli_command(commands/estimate_command.cc DEPS posewatch::learn posewatch::estimator posewatch::data)
posewatch_cli_command(commands/train_segmenter_command.cc DEPS posewatch::learn posewatch::synth posewatch::data)
posewatch_cli_command(commands/train_estimator_command.cc DEPS posewatch::learn posewatch::data)
posewatch_cli_command(commands/watch_command.cc DEPS posewatch::video posewatch::learn posewatch::monitors)
posewatch_cli_command(commands/export_command.cc DEPS posewatch::deploy posewatch::learn)

list(REMOVE_DUPLICATES POSEWATCH_CLI_CORE_DEPS)
list(REMOVE_DUPLICATES POSEWATCH_CLI_FULL_DEPS)
# The core commands are compiled once and linked into both executables (an object library keeps every object,
# so their self-registrations survive linking).
add_library(posewatch_cli_core_commands OBJECT ${POSEWATCH_CLI_CORE_SOURCES})
target_link_libraries(posewatch_cli_core_commands PRIVATE ${POSEWATCH_CLI_CORE_DEPS})
target_compile_options(posewatch_cli_core_commands PRIVATE -Wall -Wextra -Wno-unused-parameter)

add_executable(posewatch_full main.cc $<TARGET_OBJECTS:posewatch_cli_core_commands> ${POSEWATCH_CLI_FULL_SOURCES})
set_target_properties(posewatch_full PROPERTIES OUTPUT_NAME posewatch-full)
target_compile_definitions(posewatch_full PRIVATE POSEWATCH_CLI_FULL=1)
target_link_libraries(posewatch_full PRIVATE ${POSEWATCH_CLI_CORE_DEPS} ${POSEWATCH_CLI_FULL_DEPS})

add_executable(posewatch_cli main.cc $<TARGET_OBJECTS:posewatch_cli_core_commands>)
set_target_properties(posewatch_cli PROPERTIES OUTPUT_NAME posewatch)
target_link_libraries(posewatch_cli PRIVATE ${POSEWATCH_CLI_CORE_DEPS})
# Building the CLI builds both: the core hands commands to posewatch-full.
add_dependencies(posewatch_cli posewatch_full)
if(TARGET posewatch::learn)
  target_compile_definitions(posewatch_full PRIVATE POSEWATCH_CLI_HAS_LEARN=1)
  target_link_libraries(posewatch_full PRIVATE posewatch::learn)
  target_compile_definitions(posewatch_cli PRIVATE POSEWATCH_FULL_HAS_LEARN=1)
endif()

foreach(cli posewatch_cli posewatch_full)
  target_compile_options(${cli} PRIVATE -Wall -Wextra -Wno-unused-parameter)
  if(POSEWATCH_USE_TCMALLOC)
    find_library(POSEWATCH_TCMALLOC NAMES tcmalloc_minimal libtcmalloc_minimal.so.4)
    if(POSEWATCH_TCMALLOC)
      target_link_libraries(${cli} PRIVATE ${POSEWATCH_TCMALLOC})
    endif()
  endif()
endforeach()
install(TARGETS posewatch_cli posewatch_full RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)
