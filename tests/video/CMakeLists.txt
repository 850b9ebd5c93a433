# The video tests; watch_test.cc also runs the CLI (build/bin/posewatch, built by `make test` before ctest runs).
set(VIDEO_TEST_SOURCES box_test.cc tracker_test.cc detector_test.cc watch_test.cc annotation_test.cc)
posewatch_add_test(video SOURCES ${VIDEO_TEST_SOURCES}
  DEPS posewatch::video posewatch::body posewatch::io opencv_videoio opencv_imgproc)
# `posewatch watch` needs the learn module (the estimator); without LibTorch its CLI test skips.
if(TARGET video_test AND TARGET posewatch_learn)
  target_compile_definitions(video_test PRIVATE POSEWATCH_CLI_HAS_WATCH=1)
endif()
