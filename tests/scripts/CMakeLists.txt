# tests/scripts: pytest suites of the helper scripts in scripts/. Debian's interpreter, which has python3-pytest;
# skipped with a warning where it lacks pytest. monitor-diagnostics.py also needs numpy (python3-numpy); its suite is
# skipped with a warning where that is missing, so that the stdlib scripts are still tested (so are rejection_outcome
# and compare_estimators).
set(_pw_script_python /usr/bin/python3)
execute_process(COMMAND ${_pw_script_python} -c "import pytest" RESULT_VARIABLE _pw_script_py_ok OUTPUT_QUIET ERROR_QUIET)
if(NOT _pw_script_py_ok EQUAL 0)
  message(WARNING "posewatch: script tests skipped: ${_pw_script_python} lacks pytest (Debian: python3-pytest)")
  return()
endif()
# scripts.<name>: the pytest suite test_<name>.py, in the test temporary folder.
function(pw_add_script_test name)
  add_test(NAME scripts.${name}
           COMMAND ${_pw_script_python} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/test_${name}.py)
  set_tests_properties(scripts.${name} PROPERTIES LABELS scripts FIXTURES_REQUIRED posewatch_tmp
                       ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1;TMPDIR=${POSEWATCH_TEST_TMPDIR}")
endfunction()
pw_add_script_test(compare_reports)
pw_add_script_test(longest_functions)
pw_add_script_test(check_layering)
execute_process(COMMAND ${_pw_script_python} -c "import numpy" RESULT_VARIABLE _pw_script_np_ok OUTPUT_QUIET ERROR_QUIET)
if(NOT _pw_script_np_ok EQUAL 0)
  message(WARNING "posewatch: scripts.monitor_diagnostics skipped: ${_pw_script_python} lacks numpy (Debian: python3-numpy)")
  return()
endif()
pw_add_script_test(monitor_diagnostics)
pw_add_script_test(rejection_outcome)
pw_add_script_test(compare_estimators)
