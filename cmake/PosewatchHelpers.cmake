# posewatch_add_module(NAME SOURCES a.cc b.cc DEPS posewatch::base Eigen3::Eigen ...)
#   Builds the static library posewatch_<NAME> with the alias posewatch::<NAME>, public headers in include/.
#   Without SOURCES the module is headers only (an interface, like `estimator`): an INTERFACE library of the same
#   names, so that dependants link it like any other module and the layering check sees its DEPS.
# True (in OUT) when every posewatch:: target among the given dependencies exists.
function(posewatch_deps_available out)
  set(ok TRUE)
  foreach(dep IN LISTS ARGN)
    if(dep MATCHES "^posewatch::" AND NOT TARGET ${dep})
      set(ok FALSE)
      set(POSEWATCH_MISSING_DEP ${dep} PARENT_SCOPE)
    endif()
  endforeach()
  set(${out} ${ok} PARENT_SCOPE)
endfunction()

function(posewatch_add_module name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;PRIVATE_DEPS" ${ARGN})
  posewatch_deps_available(deps_ok ${ARG_DEPS} ${ARG_PRIVATE_DEPS})
  if(NOT deps_ok)
    message(WARNING "posewatch: module '${name}' skipped: it needs ${POSEWATCH_MISSING_DEP}, which is not built")
    return()
  endif()
  if(NOT ARG_SOURCES)
    if(ARG_PRIVATE_DEPS)
      message(FATAL_ERROR "posewatch: module '${name}' has no sources, so PRIVATE_DEPS (${ARG_PRIVATE_DEPS}) mean nothing")
    endif()
    add_library(posewatch_${name} INTERFACE)
    add_library(posewatch::${name} ALIAS posewatch_${name})
    target_include_directories(posewatch_${name}
      INTERFACE $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
                $<BUILD_INTERFACE:${CMAKE_BINARY_DIR}/generated>
                $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
    target_link_libraries(posewatch_${name} INTERFACE ${ARG_DEPS})
    set_target_properties(posewatch_${name} PROPERTIES EXPORT_NAME ${name})
    install(TARGETS posewatch_${name} EXPORT posewatchTargets COMPONENT dev)
    return()
  endif()
  add_library(posewatch_${name} STATIC ${ARG_SOURCES})
  add_library(posewatch::${name} ALIAS posewatch_${name})
  target_include_directories(posewatch_${name}
    PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
           $<BUILD_INTERFACE:${CMAKE_BINARY_DIR}/generated>
           $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
    PRIVATE ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(posewatch_${name} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  target_compile_options(posewatch_${name} PRIVATE -Wall -Wextra -Wno-unused-parameter)
  set_target_properties(posewatch_${name} PROPERTIES EXPORT_NAME ${name} OUTPUT_NAME posewatch_${name})
  install(TARGETS posewatch_${name} EXPORT posewatchTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT dev)
endfunction()

# posewatch_add_test(MODULE SOURCES a_test.cc ... DEPS ...)
#   One gtest executable per module (<MODULE>_test), each test case registered with ctest, label = MODULE.
#   Tests run with the source tree's tests/fixtures (one folder per module) as POSEWATCH_TEST_DATA.
function(posewatch_add_test module)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;DEPS" ${ARGN})
  posewatch_deps_available(deps_ok ${ARG_DEPS})
  if(NOT deps_ok)
    message(WARNING "posewatch: tests '${module}' skipped: they need ${POSEWATCH_MISSING_DEP}, which is not built")
    return()
  endif()
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 600)
  endif()
  add_executable(${module}_test ${ARG_SOURCES})
  target_link_libraries(${module}_test PRIVATE ${ARG_DEPS} posewatch_testing GTest::gtest GTest::gtest_main
                        GTest::gmock)
  target_include_directories(${module}_test PRIVATE ${PROJECT_SOURCE_DIR}/src)
  target_compile_definitions(${module}_test PRIVATE
    POSEWATCH_TEST_DATA="${PROJECT_SOURCE_DIR}/tests/fixtures"
    POSEWATCH_CLI_PATH="$<TARGET_FILE:posewatch_cli>")
  set_target_properties(${module}_test PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  gtest_discover_tests(${module}_test
    DISCOVERY_MODE PRE_TEST
    DISCOVERY_TIMEOUT 60  # listing the tests takes seconds on a loaded machine (default 5 s)
    PROPERTIES LABELS ${module} TIMEOUT ${ARG_TIMEOUT}
               ENVIRONMENT TMPDIR=${POSEWATCH_TEST_TMPDIR} FIXTURES_REQUIRED posewatch_tmp
    WORKING_DIRECTORY ${CMAKE_BINARY_DIR})
endfunction()

# posewatch_add_benchmark(NAME SOURCES a.cc DEPS ...) -> build/bin/bench_<NAME>
function(posewatch_add_benchmark name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  posewatch_deps_available(deps_ok ${ARG_DEPS})
  if(NOT deps_ok)
    message(WARNING "posewatch: benchmark '${name}' skipped: it needs ${POSEWATCH_MISSING_DEP}, which is not built")
    return()
  endif()
  add_executable(bench_${name} ${ARG_SOURCES})
  target_link_libraries(bench_${name} PRIVATE ${ARG_DEPS} benchmark::benchmark)
  target_include_directories(bench_${name} PRIVATE ${PROJECT_SOURCE_DIR}/src)
endfunction()

# posewatch_cli_command(commands/foo_command.cc [CORE] DEPS posewatch::foo ...)
#   Adds one CLI subcommand source (and the libraries it needs) when every posewatch:: dependency is built. CORE
#   commands go into both executables (the core `posewatch` and `posewatch-full`); the others only into
#   posewatch-full, which the core starts for them (apps/posewatch/main.cc: kFullCommands — keep in step).
#   Call from apps/posewatch/CMakeLists.txt before the executables are made.
macro(posewatch_cli_command source)
  cmake_parse_arguments(CMD "CORE" "" "DEPS" ${ARGN})
  # The command's name from its file (commands/train_estimator_command.cc -> train-estimator): the core's tables of
  # the commands it hands to posewatch-full, and of those that need LibTorch, are generated from these lists, built
  # or not (a command skipped here still gets its "needs a LibTorch build" answer).
  get_filename_component(cmd_name ${source} NAME_WE)
  string(REGEX REPLACE "_command$" "" cmd_name "${cmd_name}")
  string(REPLACE "_" "-" cmd_name "${cmd_name}")
  if(NOT CMD_CORE)
    list(APPEND POSEWATCH_CLI_FULL_NAMES ${cmd_name})
    if("posewatch::learn" IN_LIST CMD_DEPS)
      list(APPEND POSEWATCH_CLI_LEARN_NAMES ${cmd_name})
    endif()
  endif()
  posewatch_deps_available(cmd_deps_ok ${CMD_DEPS})
  if(cmd_deps_ok)
    if(CMD_CORE)
      list(APPEND POSEWATCH_CLI_CORE_SOURCES ${source})
      list(APPEND POSEWATCH_CLI_CORE_DEPS ${CMD_DEPS})
    else()
      list(APPEND POSEWATCH_CLI_FULL_SOURCES ${source})
      list(APPEND POSEWATCH_CLI_FULL_DEPS ${CMD_DEPS})
    endif()
  else()
    message(WARNING "posewatch: CLI command ${source} skipped: it needs ${POSEWATCH_MISSING_DEP}")
  endif()
endmacro()
