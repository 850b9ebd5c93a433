# The video tests; watch_test.cc also runs the CLI (build/bin/posewatch, built by `make test` before ctest runs).
set(VIDEO_TEST_SOURCES box_test.cc tracker_test.cc detector_test.cc watch_test.cc)
posewatch_add_test(video SOURCES ${VIDEO_TEST_SOURCES}
  DEPS posewatch::video posewatch::body posewatch::io opencv_videoio opencv_imgproc)
