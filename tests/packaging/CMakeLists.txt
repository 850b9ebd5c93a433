# tests/packaging: the Debian packages of `make package` (cmake/PosewatchPackaging.cmake), built, unpacked into a
# scratch root and used from there (check_packages.sh). Needs dpkg-deb and dpkg-shlibdeps (dpkg, dpkg-dev).
find_program(POSEWATCH_DPKG_DEB dpkg-deb)
find_program(POSEWATCH_DPKG_SHLIBDEPS dpkg-shlibdeps)
if(NOT POSEWATCH_DPKG_DEB OR NOT POSEWATCH_DPKG_SHLIBDEPS)
  message(WARNING "posewatch: packaging test skipped: dpkg-deb / dpkg-shlibdeps not found (Debian: dpkg-dev)")
  return()
endif()
add_test(NAME packaging.debs_install_and_work
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_packages.sh ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(packaging.debs_install_and_work PROPERTIES LABELS packaging FIXTURES_REQUIRED posewatch_tmp
                     ENVIRONMENT "TMPDIR=${POSEWATCH_TEST_TMPDIR}" TIMEOUT 900)
