# python: the `posewatch` Python module (pybind11), a thin layer over the C++ modules.
#
#   build/python/posewatch/__init__.py + _posewatch.<abi>.so     importable with PYTHONPATH=build/python
#   cmake --install build --prefix /usr        -> /usr/lib/python3/dist-packages/posewatch/
#   cmake --install build --prefix /usr/local  -> /usr/local/lib/python3.<minor>/dist-packages/posewatch/
#
# Targets Debian's interpreter, /usr/bin/python3 (the one with python3-numpy / python3-torch), unless
# Python3_EXECUTABLE says otherwise. Needs the Debian packages pybind11-dev, python3-dev (build) and
# python3-numpy (run); python3-pytest for the tests. Missing packages skip the module with a warning.

if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python interpreter the bindings are built for")
endif()
find_package(Python3 COMPONENTS Interpreter Development.Module)
if(NOT Python3_FOUND)
  message(WARNING "posewatch: Python bindings skipped: no Python 3 development files (Debian: python3-dev)")
  return()
endif()
find_package(pybind11 2.6 CONFIG QUIET)
if(NOT pybind11_FOUND)
  message(WARNING "posewatch: Python bindings skipped: pybind11 not found (Debian: pybind11-dev)")
  return()
endif()
# numpy is needed only at run time, but a module that cannot be imported is no use (and its tests would fail).
execute_process(COMMAND ${Python3_EXECUTABLE} -c "import numpy"
                RESULT_VARIABLE _pw_numpy_ok OUTPUT_QUIET ERROR_QUIET)
if(NOT _pw_numpy_ok EQUAL 0)
  message(WARNING "posewatch: Python bindings skipped: ${Python3_EXECUTABLE} cannot import numpy "
                  "(Debian: python3-numpy)")
  return()
endif()
foreach(dep posewatch::body posewatch::render posewatch::data posewatch::monitors posewatch::eval
            posewatch::pipeline)
  if(NOT TARGET ${dep})
    message(WARNING "posewatch: Python bindings skipped: they need ${dep}, which is not built")
    return()
  endif()
endforeach()

pybind11_add_module(posewatch_python MODULE NO_EXTRAS
  src/module.cc
  src/common.cc
  src/body.cc
  src/render.cc
  src/data.cc
  src/monitors.cc
  src/eval.cc)
target_link_libraries(posewatch_python PRIVATE
  posewatch::body posewatch::render posewatch::metrics posewatch::data posewatch::monitors posewatch::eval
  posewatch::pipeline posewatch::io nlohmann_json::nlohmann_json opencv_core)
if(TARGET posewatch::learn)
  # ATOM and the model-based segmenters register their factories at import (MonitorSuite(atom=...)).
  # ... and HmrEstimator (learn.cc).
  target_sources(posewatch_python PRIVATE src/learn.cc)
  target_link_libraries(posewatch_python PRIVATE posewatch::learn)
  target_compile_definitions(posewatch_python PRIVATE POSEWATCH_PYTHON_WITH_LEARN=1)
endif()
target_include_directories(posewatch_python PRIVATE ${PROJECT_SOURCE_DIR}/src ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_options(posewatch_python PRIVATE -Wall -Wextra -Wno-unused-parameter)
set_target_properties(posewatch_python PROPERTIES
  OUTPUT_NAME _posewatch
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python/posewatch)

# The pure-Python part of the package next to the extension, so that build/python is importable as it is.
set(POSEWATCH_PY_FILES posewatch/__init__.py)
# A file rule, not a post-build step of the module: an edit of __init__.py alone reaches build/python too.
set(_pw_py_outputs "")
foreach(f IN LISTS POSEWATCH_PY_FILES)
  add_custom_command(OUTPUT ${CMAKE_BINARY_DIR}/python/${f}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${CMAKE_CURRENT_SOURCE_DIR}/${f} ${CMAKE_BINARY_DIR}/python/${f}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${f})
  list(APPEND _pw_py_outputs ${CMAKE_BINARY_DIR}/python/${f})
endforeach()
add_custom_target(posewatch_python_files ALL DEPENDS ${_pw_py_outputs})
add_dependencies(posewatch_python posewatch_python_files)

# Debian's layout: prefix /usr -> lib/python3/dist-packages, any other prefix -> lib/python3.X/dist-packages (both
# on Debian's sys.path for /usr/bin/python3 with /usr and /usr/local). Decided when installing, from the prefix
# `cmake --install --prefix` gives, not the configure-time CMAKE_INSTALL_PREFIX; POSEWATCH_PYTHON_INSTALL_DIR
# (relative to the prefix) overrides it.
set(POSEWATCH_PYTHON_INSTALL_DIR "" CACHE STRING
    "Where `cmake --install` puts the posewatch Python package, relative to the prefix ('' = Debian's layout)")
set(_pw_py_minor_dir lib/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/dist-packages)
set(_pw_py_sources "")
foreach(f IN LISTS POSEWATCH_PY_FILES)
  list(APPEND _pw_py_sources ${CMAKE_CURRENT_SOURCE_DIR}/${f})
endforeach()
install(CODE "
  set(_pw_dir \"${POSEWATCH_PYTHON_INSTALL_DIR}\")
  if(_pw_dir STREQUAL \"\")
    if(CMAKE_INSTALL_PREFIX STREQUAL \"/usr\")
      set(_pw_dir lib/python3/dist-packages)
    else()
      set(_pw_dir ${_pw_py_minor_dir})
    endif()
  endif()
  message(STATUS \"Installing the posewatch Python package into \${CMAKE_INSTALL_PREFIX}/\${_pw_dir}\")
  file(INSTALL DESTINATION \"\${CMAKE_INSTALL_PREFIX}/\${_pw_dir}/posewatch\" TYPE MODULE
       FILES \"$<TARGET_FILE:posewatch_python>\")
  file(INSTALL DESTINATION \"\${CMAKE_INSTALL_PREFIX}/\${_pw_dir}/posewatch\" TYPE FILE FILES ${_pw_py_sources})
  # `cmake --install --strip` and CPack (CPACK_STRIP_FILES) strip what install(TARGETS) installs; this module is
  # installed by hand, so it is stripped by hand.
  if(CMAKE_INSTALL_DO_STRIP)
    execute_process(COMMAND \"${CMAKE_STRIP}\" --strip-unneeded
                    \"\$ENV{DESTDIR}\${CMAKE_INSTALL_PREFIX}/\${_pw_dir}/posewatch/$<TARGET_FILE_NAME:posewatch_python>\")
  endif()
" COMPONENT python)

set(POSEWATCH_PYTHON_BUILT TRUE PARENT_SCOPE)
set(POSEWATCH_PYTHON_EXECUTABLE ${Python3_EXECUTABLE} PARENT_SCOPE)
set(POSEWATCH_PYTHON_VERSION_MAJOR ${Python3_VERSION_MAJOR} PARENT_SCOPE)
set(POSEWATCH_PYTHON_VERSION_MINOR ${Python3_VERSION_MINOR} PARENT_SCOPE)
