# body tests: known-answer tests of the forward pass on a tiny model built in code, the loader's errors, the
# rotations, mesh topology checks, the built-in model, and the `posewatch body` command.
set(POSEWATCH_BODY_TEST_SOURCES
  rotation_test.cc
  body_model_test.cc
  body_model_io_test.cc
  mesh_topology_test.cc
  builtin_model_test.cc
  body_cli_test.cc)
set(POSEWATCH_BODY_TEST_DEPS posewatch::body posewatch::io)
# The silhouette checks of the built-in model need the rasterizer.
if(TARGET posewatch::render)
  list(APPEND POSEWATCH_BODY_TEST_SOURCES silhouette_test.cc)
  list(APPEND POSEWATCH_BODY_TEST_DEPS posewatch::render opencv_imgproc)
endif()
posewatch_add_test(body SOURCES ${POSEWATCH_BODY_TEST_SOURCES} DEPS ${POSEWATCH_BODY_TEST_DEPS})
if(TARGET body_test)
  add_dependencies(body_test posewatch_cli)
endif()
