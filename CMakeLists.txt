cmake_minimum_required(VERSION 3.25)
project(posewatch VERSION 0.1.0 LANGUAGES CXX)

# posewatch: online monitoring of neural 3D human pose-and-shape estimators.
# One static library per module (folder = module = namespace = target), dependencies from Debian packages.

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(POSEWATCH_BUILD_TESTS "Build the gtest suites" ON)
option(POSEWATCH_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(POSEWATCH_WITH_TORCH "Build the learning module (ATOM, segmenter) with LibTorch" ON)
option(POSEWATCH_USE_TCMALLOC "Link the CLI against tcmalloc when present (faster training)" ON)
# Reliability builds (README "Reliability"), never the default: `make sanitize` and `make fuzz` set these
# in build folders of their own.
set(POSEWATCH_SANITIZE "" CACHE STRING "Build everything with -fsanitize=<list> (e.g. address,undefined or thread)")
option(POSEWATCH_BUILD_FUZZERS "Build the libFuzzer harnesses in fuzz/ (clang only; implies address,undefined)" OFF)

if(POSEWATCH_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "POSEWATCH_BUILD_FUZZERS needs clang (libFuzzer): configure with CXX=clang++-14")
  endif()
  if(POSEWATCH_SANITIZE STREQUAL "")
    set(POSEWATCH_SANITIZE "address,undefined")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
if(NOT POSEWATCH_SANITIZE STREQUAL "")
  # -O1 -g keeps the reports readable; undefined behaviour aborts (a test or fuzz run fails) instead of printing.
  add_compile_options(-fsanitize=${POSEWATCH_SANITIZE} -fno-omit-frame-pointer -g -O1)
  add_link_options(-fsanitize=${POSEWATCH_SANITIZE})
  if(POSEWATCH_SANITIZE MATCHES "undefined")
    add_compile_options(-fno-sanitize-recover=undefined)
  endif()
  set(POSEWATCH_USE_TCMALLOC OFF CACHE BOOL "" FORCE)  # sanitizers bring their own allocator
endif()
# The Python module (python/, README "Python"): built when its Debian packages are present, skipped with a warning
# naming the missing one otherwise (pybind11-dev, python3-dev, python3-numpy; scripts/install-deps.sh installs them).
option(POSEWATCH_BUILD_PYTHON "Build the posewatch Python module (skipped with a warning without pybind11-dev / python3-dev / python3-numpy)" ON)

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(PosewatchHelpers)
include(GNUInstallDirs)

find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs features2d videoio video objdetect highgui dnn)
# Debian's libzip CMake config references the zipcmp tools it does not ship; use pkg-config.
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET libzip)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
if(POSEWATCH_WITH_TORCH)
  find_package(Torch REQUIRED)
  # The ONNX export (module deploy) writes graphs with Debian's libonnx-dev, whose config needs Protobuf first.
  find_package(Protobuf REQUIRED)
  find_package(ONNX REQUIRED)
endif()

configure_file(cmake/version.h.in ${CMAKE_BINARY_DIR}/generated/posewatch/base/version.h @ONLY)

if(POSEWATCH_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()
if(POSEWATCH_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
endif()

# Modules in dependency order (a module may depend only on modules before it). A module folder that does not
# exist yet, or whose posewatch:: dependencies are not built, is skipped with a warning.
set(POSEWATCH_MODULES base io geometry body render metrics estimator data synth monitors eval learn deploy report pipeline video)
foreach(module IN LISTS POSEWATCH_MODULES)
  if((module STREQUAL "learn" OR module STREQUAL "deploy") AND NOT POSEWATCH_WITH_TORCH)
    continue()
  endif()
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/src/${module}/CMakeLists.txt)
    add_subdirectory(src/${module})
  endif()
endforeach()

add_subdirectory(apps/posewatch)
add_subdirectory(examples)
if(POSEWATCH_BUILD_PYTHON)
  add_subdirectory(python)
endif()

if(POSEWATCH_BUILD_TESTS)
  # Every test runs with TMPDIR set to one folder of the build tree, made by a setup test and removed by a
  # cleanup test after the last test that needs it (ctest fixtures), so a ctest run leaves no temporary file
  # behind even when a test fails or forgets its own cleanup.
  set(POSEWATCH_TEST_TMPDIR ${CMAKE_BINARY_DIR}/test-tmp)
  add_test(NAME posewatch.tmpdir.setup COMMAND ${CMAKE_COMMAND} -E make_directory ${POSEWATCH_TEST_TMPDIR})
  add_test(NAME posewatch.tmpdir.cleanup COMMAND ${CMAKE_COMMAND} -E rm -rf ${POSEWATCH_TEST_TMPDIR})
  set_tests_properties(posewatch.tmpdir.setup PROPERTIES FIXTURES_SETUP posewatch_tmp LABELS tmpdir)
  set_tests_properties(posewatch.tmpdir.cleanup PROPERTIES FIXTURES_CLEANUP posewatch_tmp LABELS tmpdir)
  # The documents stay true to the tree: every path docs/ names exists.
  if(EXISTS /usr/bin/python3)
    add_test(NAME docs.paths_exist
             COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/scripts/check-doc-paths.py
                     ${CMAKE_CURRENT_SOURCE_DIR}/docs/ARCHITECTURE.md ${CMAKE_CURRENT_SOURCE_DIR}/docs/STYLE.md
                     ${CMAKE_CURRENT_SOURCE_DIR}/docs/HISTORY.md)
    set_tests_properties(docs.paths_exist PROPERTIES LABELS docs)
    # No function in src/ or apps/ over 80 lines without a reason in a comment above it (the script's
    # allow-list may name a function only while it is being split); scripts.longest_functions tests the check.
    # No source cites an issue number where a reason belongs.
    add_test(NAME style.comments_give_reasons
             COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/scripts/check-comment-reasons.py
                     ${CMAKE_CURRENT_SOURCE_DIR})
    set_tests_properties(style.comments_give_reasons PROPERTIES LABELS style ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1")
    add_test(NAME style.function_length
             COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/scripts/longest-functions.py --check
                     ${CMAKE_CURRENT_SOURCE_DIR})
    set_tests_properties(style.function_length PROPERTIES LABELS style ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1")
    # The layering stays as docs/ARCHITECTURE.md says: no module includes or links one above it, and monitors
    # (the online API) links neither data nor pipeline.
    add_test(NAME layering.modules_use_only_lower_layers
             COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/scripts/check-layering.py)
    set_tests_properties(layering.modules_use_only_lower_layers PROPERTIES LABELS docs)
  endif()
  # The header-only helpers every test program may use (tests/testing/: the CLI runner, temporary folders).
  add_library(posewatch_testing INTERFACE)
  target_include_directories(posewatch_testing INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  target_link_libraries(posewatch_testing INTERFACE GTest::gtest)
  foreach(module IN LISTS POSEWATCH_MODULES ITEMS cli)
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/tests/${module}/CMakeLists.txt AND (TARGET posewatch_${module} OR module STREQUAL "cli"))
      add_subdirectory(tests/${module})
    endif()
  endforeach()
  if(POSEWATCH_PYTHON_BUILT)
    add_subdirectory(tests/python)
  endif()
  add_subdirectory(tests/scripts)
  add_subdirectory(tests/packaging)
endif()
if(POSEWATCH_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()
if(POSEWATCH_BUILD_BENCHMARKS AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()

# Installation: `cmake --install build --prefix P` gives a package that find_package(posewatch) consumes. Three
# components, one Debian package each (cmake/PosewatchPackaging.cmake, `make package`): runtime = the two
# executables, dev = headers, static libraries and the CMake package config, python = the module.
install(DIRECTORY include/posewatch DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT dev)
install(FILES ${CMAKE_BINARY_DIR}/generated/posewatch/base/version.h
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/posewatch/base COMPONENT dev)
install(EXPORT posewatchTargets NAMESPACE posewatch:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/posewatch COMPONENT dev)
include(CMakePackageConfigHelpers)
configure_package_config_file(cmake/posewatchConfig.cmake.in ${CMAKE_BINARY_DIR}/posewatchConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/posewatch)
write_basic_package_version_file(${CMAKE_BINARY_DIR}/posewatchConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/posewatchConfig.cmake ${CMAKE_BINARY_DIR}/posewatchConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/posewatch COMPONENT dev)
include(PosewatchPackaging)
