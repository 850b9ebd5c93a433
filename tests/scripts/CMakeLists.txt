# tests/scripts: pytest suites of the helper scripts in scripts/. Debian's interpreter, which has python3-pytest;
# skipped with a warning where it lacks pytest. monitor-diagnostics.py also needs numpy (python3-numpy); its suite is
# skipped with a warning where that is missing, so that the stdlib scripts are still tested.
set(_pw_script_python /usr/bin/python3)
execute_process(COMMAND ${_pw_script_python} -c "import pytest" RESULT_VARIABLE _pw_script_py_ok OUTPUT_QUIET ERROR_QUIET)
if(NOT _pw_script_py_ok EQUAL 0)
  message(WARNING "posewatch: script tests skipped: ${_pw_script_python} lacks pytest (Debian: python3-pytest)")
  return()
endif()
add_test(NAME scripts.compare_reports
         COMMAND ${_pw_script_python} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/test_compare_reports.py)
set_tests_properties(scripts.compare_reports PROPERTIES LABELS scripts FIXTURES_REQUIRED posewatch_tmp
                     ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1;TMPDIR=${POSEWATCH_TEST_TMPDIR}")
add_test(NAME scripts.longest_functions
         COMMAND ${_pw_script_python} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/test_longest_functions.py)
set_tests_properties(scripts.longest_functions PROPERTIES LABELS scripts FIXTURES_REQUIRED posewatch_tmp
                     ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1;TMPDIR=${POSEWATCH_TEST_TMPDIR}")
add_test(NAME scripts.check_layering
         COMMAND ${_pw_script_python} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/test_check_layering.py)
set_tests_properties(scripts.check_layering PROPERTIES LABELS scripts FIXTURES_REQUIRED posewatch_tmp
                     ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1;TMPDIR=${POSEWATCH_TEST_TMPDIR}")
execute_process(COMMAND ${_pw_script_python} -c "import numpy" RESULT_VARIABLE _pw_script_np_ok OUTPUT_QUIET ERROR_QUIET)
if(NOT _pw_script_np_ok EQUAL 0)
  message(WARNING "posewatch: scripts.monitor_diagnostics skipped: ${_pw_script_python} lacks numpy (Debian: python3-numpy)")
  return()
endif()
add_test(NAME scripts.monitor_diagnostics
         COMMAND ${_pw_script_python} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/test_monitor_diagnostics.py)
set_tests_properties(scripts.monitor_diagnostics PROPERTIES LABELS scripts FIXTURES_REQUIRED posewatch_tmp
                     ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1;TMPDIR=${POSEWATCH_TEST_TMPDIR}")
add_test(NAME scripts.rejection_outcome
         COMMAND ${_pw_script_python} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/test_rejection_outcome.py)
set_tests_properties(scripts.rejection_outcome PROPERTIES LABELS scripts FIXTURES_REQUIRED posewatch_tmp
                     ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1;TMPDIR=${POSEWATCH_TEST_TMPDIR}")
