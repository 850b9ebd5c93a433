posewatch_add_test(io
  SOURCES npy_header_test.cc npy_test.cc npz_test.cc csv_test.cc image_header_test.cc
  DEPS posewatch::io)

# Writes the C++ reference archives that tests/fixtures/io/make_fixtures.py --cpp-tool verifies with numpy.
add_executable(io_make_reference make_reference.cc)
target_link_libraries(io_make_reference PRIVATE posewatch::io)
target_include_directories(io_make_reference PRIVATE ${PROJECT_SOURCE_DIR}/tests)
set_target_properties(io_make_reference PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
