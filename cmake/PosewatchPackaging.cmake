# cmake/PosewatchPackaging.cmake — Debian packages of posewatch itself (`make package`, CPack's DEB generator).
#
#   make package                       # -> build/packages/{posewatch,libposewatch-dev,python3-posewatch}_*.deb
#   sudo apt install ./build/packages/*.deb
#
# One package per install component (CMakeLists.txt): `posewatch` (runtime: both executables), `libposewatch-dev`
# (dev: headers, the static libraries, the CMake package config that find_package(posewatch) reads) and
# `python3-posewatch` (python: the module, in Debian's dist-packages layout for /usr/bin/python3). Shared-library
# dependencies come from dpkg-shlibdeps; what the headers and the module need beyond that is written here. Each
# package carries the copyright file and a Debian changelog (packaging/).
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME posewatch)
set(CPACK_PACKAGE_VENDOR "The posewatch developers")
set(CPACK_PACKAGE_CONTACT "posewatch developers <dev@posewatch.invalid>")
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_PACKAGE_DIRECTORY ${CMAKE_BINARY_DIR}/packages)
set(CPACK_STRIP_FILES ON)
set(CPACK_DEB_COMPONENT_INSTALL ON)
set(CPACK_COMPONENTS_ALL runtime dev)
if(POSEWATCH_PYTHON_BUILT)
  list(APPEND CPACK_COMPONENTS_ALL python)
endif()
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_RELEASE 1)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
set(CPACK_DEBIAN_PACKAGE_HOMEPAGE "https://posewatch.invalid/")

set(CPACK_DEBIAN_RUNTIME_PACKAGE_NAME posewatch)
set(CPACK_DEBIAN_RUNTIME_PACKAGE_SECTION science)
set(CPACK_DEBIAN_RUNTIME_PACKAGE_SHLIBDEPS ON)
set(CPACK_COMPONENT_RUNTIME_DESCRIPTION
    "online monitor of neural 3D human pose-and-shape estimators\n"
    "posewatch watches a 3D human mesh estimator while it runs and says, frame by\n"
    "frame, how wrong its output probably is (Gupta & Carlone, ITSC 2020): the\n"
    "paper's monitors, learned monitors, calibrated rejection, a real-video loop.")

set(CPACK_DEBIAN_DEV_PACKAGE_NAME libposewatch-dev)
set(CPACK_DEBIAN_DEV_PACKAGE_SECTION libdevel)
# The static libraries' own dependencies, as the package config finds them (posewatchConfig.cmake.in).
set(_pw_dev_depends "libeigen3-dev, libopencv-dev, nlohmann-json3-dev, libzip-dev, zlib1g-dev, pkg-config")
if(POSEWATCH_WITH_TORCH)
  string(APPEND _pw_dev_depends ", libtorch-dev, libprotobuf-dev, libonnx-dev")
endif()
set(CPACK_DEBIAN_DEV_PACKAGE_DEPENDS "${_pw_dev_depends}")
set(CPACK_COMPONENT_DEV_DESCRIPTION
    "online monitor of 3D human mesh estimators (development files)\n"
    "The headers, static libraries and CMake package configuration of posewatch:\n"
    "find_package(posewatch) and target_link_libraries(app posewatch::monitors).")

set(CPACK_DEBIAN_PYTHON_PACKAGE_NAME python3-posewatch)
set(CPACK_DEBIAN_PYTHON_PACKAGE_SECTION python)
set(CPACK_DEBIAN_PYTHON_PACKAGE_SHLIBDEPS ON)
if(POSEWATCH_PYTHON_BUILT)
  # The module is built for one minor version of Debian's python3 (its extension suffix names it).
  set(_pw_py "${POSEWATCH_PYTHON_VERSION_MAJOR}.${POSEWATCH_PYTHON_VERSION_MINOR}")
  math(EXPR _pw_py_next "${POSEWATCH_PYTHON_VERSION_MINOR} + 1")
  set(CPACK_DEBIAN_PYTHON_PACKAGE_DEPENDS
      "python3 (>= ${_pw_py}), python3 (<< ${POSEWATCH_PYTHON_VERSION_MAJOR}.${_pw_py_next}), python3-numpy")
endif()
set(CPACK_COMPONENT_PYTHON_DESCRIPTION
    "online monitor of 3D human mesh estimators (Python 3 module)\n"
    "import posewatch: the body model, datasets, the monitor suite, scoring,\n"
    "evaluation and the posewatch-hmr estimator from Debian's python3.")

# copyright and changelog.Debian.gz in every package's doc folder (Debian policy 12.5 and 12.7).
set(_pw_changelog_gz ${CMAKE_BINARY_DIR}/packaging/changelog.Debian.gz)
file(MAKE_DIRECTORY ${CMAKE_BINARY_DIR}/packaging)
execute_process(COMMAND gzip -9 -n -c ${CMAKE_CURRENT_SOURCE_DIR}/packaging/changelog
                OUTPUT_FILE ${_pw_changelog_gz} RESULT_VARIABLE _pw_gzip)
if(NOT _pw_gzip EQUAL 0)
  message(FATAL_ERROR "gzip of packaging/changelog failed (${_pw_gzip})")
endif()
# The manual page of both executables (posewatch-full's is a .so link to posewatch's), compressed as policy asks.
foreach(_pw_page posewatch.1 posewatch-full.1)
  execute_process(COMMAND gzip -9 -n -c ${CMAKE_CURRENT_SOURCE_DIR}/packaging/${_pw_page}
                  OUTPUT_FILE ${CMAKE_BINARY_DIR}/packaging/${_pw_page}.gz RESULT_VARIABLE _pw_gzip)
  if(NOT _pw_gzip EQUAL 0)
    message(FATAL_ERROR "gzip of packaging/${_pw_page} failed (${_pw_gzip})")
  endif()
  install(FILES ${CMAKE_BINARY_DIR}/packaging/${_pw_page}.gz DESTINATION ${CMAKE_INSTALL_MANDIR}/man1 COMPONENT runtime)
endforeach()
foreach(_pw_comp runtime dev python)
  string(TOUPPER ${_pw_comp} _pw_up)
  set(_pw_pkg ${CPACK_DEBIAN_${_pw_up}_PACKAGE_NAME})
  install(FILES ${CMAKE_CURRENT_SOURCE_DIR}/packaging/copyright ${_pw_changelog_gz}
          DESTINATION ${CMAKE_INSTALL_DATADIR}/doc/${_pw_pkg} COMPONENT ${_pw_comp})
endforeach()

include(CPack)
