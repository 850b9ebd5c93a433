posewatch_add_test(pipeline SOURCES pipeline_test.cc
  DEPS posewatch::pipeline posewatch::synth posewatch::monitors posewatch::data posewatch::io opencv_imgcodecs)
