# tests/python: pytest suites of the posewatch Python module, one ctest test per file, label "python".
# They run Debian's interpreter with the module from the build tree and the CLI next to it (the tests compare the
# bindings' numbers with `posewatch losses` / `score` / `evaluate` on a small split they generate themselves).
execute_process(COMMAND ${POSEWATCH_PYTHON_EXECUTABLE} -c "import pytest"
                RESULT_VARIABLE _pw_py_ok OUTPUT_QUIET ERROR_QUIET)
if(NOT _pw_py_ok EQUAL 0)
  message(WARNING "posewatch: Python tests skipped: ${POSEWATCH_PYTHON_EXECUTABLE} cannot import pytest "
                  "(Debian: python3-pytest)")
  return()
endif()
foreach(name body render data monitors eval threads learn)
  add_test(NAME python.${name}
           COMMAND ${POSEWATCH_PYTHON_EXECUTABLE} -m pytest -q -p no:cacheprovider
                   ${CMAKE_CURRENT_SOURCE_DIR}/test_${name}.py
           WORKING_DIRECTORY ${CMAKE_BINARY_DIR})
  set_tests_properties(python.${name} PROPERTIES
    LABELS python
    TIMEOUT 900
    FIXTURES_REQUIRED posewatch_tmp
    ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;POSEWATCH_CLI=$<TARGET_FILE:posewatch_cli>;PYTHONDONTWRITEBYTECODE=1;TMPDIR=${POSEWATCH_TEST_TMPDIR}")
endforeach()
